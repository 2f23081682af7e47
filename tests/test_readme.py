"""The README's two quick-start commands are the ones CI runs and the ones a newcomer copies."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def quick_start() -> list[str]:
    text = (ROOT / "README.md").read_text()
    block = text.split("```bash\n", 1)[1].split("```", 1)[0]
    return [line for line in block.splitlines() if line.strip()]


def test_readme_starts_with_two_commands_and_ci_runs_the_test_one() -> None:
    setup_and_demo, tests = quick_start()
    assert setup_and_demo.endswith("agv demo") and "pytest" in tests
    assert tests in (ROOT / ".ci" / "run").read_text().splitlines()


def test_readme_is_short() -> None:
    assert len((ROOT / "README.md").read_text().splitlines()) <= 120


def test_readme_links_reach_files_of_the_repository() -> None:
    text = (ROOT / "README.md").read_text()
    targets = [t.split("#")[0] for t in re.findall(r"\]\(([^)]+)\)", text) if "://" not in t]
    assert targets and all((ROOT / t).exists() for t in targets), [t for t in targets if not (ROOT / t).exists()]


@pytest.mark.slow
def test_the_python_example_prints_what_the_readme_says(tmp_path) -> None:
    text = (ROOT / "README.md").read_text()
    code = text.split("```python\n", 1)[1].split("```", 1)[0]
    claimed = re.search(r"prints `([^`]+)`", text).group(1)
    done = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == claimed


def test_the_docs_home_page_shows_the_readme_s_demo_command() -> None:
    home = (ROOT / "docs" / "index.md").read_text()
    assert quick_start()[0] in home.split("```bash\n", 1)[1].split("```", 1)[0].splitlines()
