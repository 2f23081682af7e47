"""The user docs: the site builds with no warning, and README and docs hold no lab notebook.

Docs are for users (what the project does, how to use it, current figures with their commands). How a result was
reached (dates, runs tried, who worked when) belongs in commit messages and CHANGELOG.md, and the docs never point
to a file outside the repository. `history_findings` is the grep CI runs for that; the API reference is checked too,
since it is built from the docstrings.
"""

from __future__ import annotations

import html
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

# What a user doc must not contain, each with the reason a reader gets when it is found.
FORBIDDEN = {
    "a date (history belongs in CHANGELOG.md)": re.compile(r"\b20\d\d-[01]\d-[0-3]\d\b"),
    "a clock time of a measurement": re.compile(r"\b[0-2]\d:[0-5]\d(?::[0-5]\d)? UTC\b"),
    "a work session": re.compile(r"\bsessions?\b", re.IGNORECASE),
    "an issue number of the tracker": re.compile(r"\bissues? \d+\b", re.IGNORECASE),
    "a run-ledger name": re.compile(
        r"(?<![\w./-])(?:[pmxvrkoc][1-9](?:t\d*|s\d+t?)|p[2-5]|m[1-6]|x[1-5]|v[1-4]|k[1-3]|o[1-3]|c[12]|w1)"
        r"(?:\s*[–-]\s*[pmxvrkoc][1-9])?(?![\w.-]*\w)"),
    "a commit hash": re.compile(r"\b(?=[0-9a-f]*[0-9])(?=[0-9a-f]*[a-f])[0-9a-f]{7,40}\b"),
    "a file outside the repository": re.compile(
        r"DESIGN\.md|\.\./shared\b|(?<![\w.~])/(?:work|home|root|opt|mnt|srv|Users|shared)/"),
}
PROSE_ONLY = {"a work session", "an issue number of the tracker"}
"""Words that code may use for other things (an onnxruntime session): checked outside code blocks and spans."""
CODE = re.compile(r"```.*?```|`[^`\n]*`", re.DOTALL)


def history_findings(text: str) -> list[tuple[int, str, str]]:
    """(line number, what was found, the matched text) for every forbidden thing in `text`."""
    prose = CODE.sub(lambda code: re.sub(r"[^\n]", " ", code.group(0)), text)  # same lines, code blanked
    found = []
    for number, (line, prose_line) in enumerate(zip(text.splitlines(), prose.splitlines(), strict=True), 1):
        for reason, pattern in FORBIDDEN.items():
            where = prose_line if reason in PROSE_ONLY else line
            found.extend((number, reason, match.group(0)) for match in pattern.finditer(where))
    return found


def user_doc_files() -> list[Path]:
    return [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]


def test_readme_and_docs_hold_no_history_or_outside_references() -> None:
    problems = [f"{path.relative_to(ROOT)}:{line}: {reason}: {text!r}"
                for path in user_doc_files() for line, reason, text in history_findings(path.read_text())]
    assert not problems, "\n".join(problems)


SCRIPT = re.compile(r"\bpython3? (scripts/[\w/.-]+\.py)\b")


def test_every_script_a_doc_runs_exists() -> None:
    """A figure's command a user cannot run is no command: a script moved to another folder leaves its docs behind
    otherwise (nothing runs the commands written in the docs)."""
    missing = [f"{path.relative_to(ROOT)}: {script}" for path in user_doc_files()
               for script in SCRIPT.findall(path.read_text()) if not (ROOT / script).is_file()]
    assert not missing, "\n".join(missing)


@pytest.mark.parametrize("planted", [
    "A fresh clone on 2026-12-23 printed 0.967.",
    "Measured at 08:33 UTC on a quiet machine.",
    "In the eighth session the ratio was 6.7x.",
    "The sweep of issue 10 took 52 minutes.",
    "Runs m1-m6 did not stop the loops; v1t was shipped.",
    "x1-x5 raised the maze success.",
    "the tree of 1affa30 rendered 44 frames/s",
    "See DESIGN.md for the conventions.",
    "Read /work/shared/paper/b-per-dqn.txt first.",
])
def test_the_check_finds_a_planted_line(planted: str) -> None:
    assert history_findings(planted)


@pytest.mark.parametrize("clean", [
    "```python\nsession = ort.InferenceSession(path)\n```",
    "agv train --algo bper --map paper-10 --episodes 500 --seed 0 --out runs/p10",
    "protobuf descriptors, foxglove.sdk.v1, ~/.ray/auth_token, Eq. 13, 0.995 ± 0.008, 1.5× the optimum",
    "layouts drawn from numpy.random.default_rng([20261115, family, size, i])",
])
def test_the_check_passes_ordinary_text(clean: str) -> None:
    assert not history_findings(clean)


@pytest.fixture(scope="module")
def built_site(tmp_path_factory: pytest.TempPathFactory) -> tuple[subprocess.CompletedProcess, Path]:
    site = tmp_path_factory.mktemp("site")
    env = {**os.environ, "NO_MKDOCS_2_WARNING": "1", "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    done = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir", str(site)],
                          cwd=ROOT, env=env, capture_output=True, text=True, timeout=600)
    return done, site


@pytest.mark.slow
def test_the_site_builds_strict_with_no_warning(built_site) -> None:
    done, site = built_site
    assert done.returncode == 0, done.stdout + done.stderr
    assert "WARNING" not in done.stderr, done.stderr
    assert (site / "index.html").is_file() and (site / "reference" / "cli" / "index.html").is_file()


@pytest.mark.slow
def test_the_api_reference_holds_no_history_either(built_site) -> None:
    """The API pages are the docstrings, rendered: they face users like any other page."""
    done, site = built_site
    assert done.returncode == 0, done.stderr
    problems = []
    for page in sorted((site / "reference" / "api").rglob("*.html")):
        markup = re.sub(r"(?s)<(script|style)\b.*?</\1>", " ", page.read_text())
        text = html.unescape(re.sub(r"<[^>]+>", " ", markup))
        problems += [f"{page.relative_to(site)}: {reason}: {found!r}" for _, reason, found in history_findings(text)]
    assert not problems, "\n".join(problems)
