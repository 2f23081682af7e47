"""Regenerate constraints.txt: the exact versions that a fresh virtual environment gets for this package with its
``test`` and ``bench`` extras, which the README's two commands and .ci/run install with ``-c constraints.txt``.

    python scripts/freeze_constraints.py             # keep every pin, pin what is new (after adding a dependency)
    python scripts/freeze_constraints.py --upgrade   # re-resolve everything: the newest versions the registry has
    .venv-newest/bin/python scripts/freeze_constraints.py --diff   # how an environment differs from the pins

Either way it builds a new virtual environment in a temporary folder, installs ``torch==<the README's torch>`` and
``-e '.[test,bench]'`` there (with the current constraints unless ``--upgrade``), and writes one ``name==version``
line for every package of the package's declared dependency closure (its requirements, theirs, and so on, with
their extras and environment markers), atomically.  torch stays at the README's version even with ``--upgrade``:
the README names it so that pip takes the local CPU build rather than a multi-gigabyte CUDA one.
tests/test_constraints.py fails when a package of the closure has no pin, so a new dependency cannot land without
one.  Run the suite on the new file before committing it.
"""

from __future__ import annotations

import argparse
import json
import re
import subprocess
import sys
import tempfile
from importlib import metadata
from pathlib import Path

from agv_mujoco.cli import run_script
from agv_mujoco.cli.common import CLIError, OneLineParser
from agv_mujoco.core.atomic import atomic_write_text

ROOT = Path(__file__).resolve().parents[1]
CONSTRAINTS = ROOT / "constraints.txt"
EXTRAS = ("test", "bench")
HEADER = """\
# The exact versions the test suite and CI ran on (Python {python}, Linux x86_64): the README's two commands and
# .ci/run install with '-c constraints.txt'. pyproject.toml keeps ranges for projects that embed the package.
# Regenerate after changing a dependency: python scripts/freeze_constraints.py (docs/how-to/versions.md).
"""


def closure(root: str = "agv-mujoco", extras: tuple[str, ...] = EXTRAS) -> dict[str, str]:
    """{distribution name: installed version} of every package `root` with `extras` depends on, directly or not,
    as declared by the installed distributions' metadata (markers evaluated here, each requirement's extras
    followed); `root` itself excluded.  `metadata.PackageNotFoundError` when a declared dependency is missing."""
    from packaging.requirements import Requirement
    from packaging.utils import canonicalize_name

    found: dict[str, tuple[str, set[str]]] = {}
    todo = [(root, set(extras))]
    while todo:
        name, wanted = todo.pop()
        key = canonicalize_name(name)
        if key in found and wanted <= found[key][1]:
            continue
        dist = metadata.distribution(name)
        found[key] = (dist.metadata["Name"], wanted | (found[key][1] if key in found else set()))
        for line in dist.requires or []:
            requirement = Requirement(line)
            marker = requirement.marker
            if marker is None or any(marker.evaluate({"extra": extra}) for extra in wanted | {""}):
                todo.append((requirement.name, set(requirement.extras)))
    del found[canonicalize_name(root)]
    return {name: metadata.version(name) for name, _ in found.values()}


def pinned() -> dict[str, str]:
    """{canonical name: version} of constraints.txt."""
    from packaging.requirements import Requirement
    from packaging.utils import canonicalize_name

    out = {}
    for line in CONSTRAINTS.read_text(encoding="utf-8").splitlines():
        if line.strip() and not line.startswith("#"):
            requirement = Requirement(line)
            [specifier] = requirement.specifier
            out[canonicalize_name(requirement.name)] = specifier.version
    return out


def differences() -> list[str]:
    """How this interpreter's environment differs from the pins, for the test extra's closure: one line a package."""
    from packaging.utils import canonicalize_name

    pins = pinned()
    lines = []
    for name, version in sorted(closure(extras=("test",)).items(), key=lambda item: item[0].lower()):
        pin = pins.get(canonicalize_name(name))
        if pin is None:
            lines.append(f"{name} {version}: not pinned")
        elif version.split("+")[0] != pin:
            lines.append(f"{name} {version}: pinned {pin}")
    return lines


def readme_torch() -> str:
    """The torch requirement the README's commands install (``torch==X``)."""
    match = re.search(r"torch==[\w.+]+", (ROOT / "README.md").read_text(encoding="utf-8"))
    if match is None:
        raise CLIError("README.md names no torch==VERSION")
    return match.group(0)


def main(argv: list[str] | None = None) -> int:
    parser = OneLineParser(description=__doc__.splitlines()[0])
    parser.add_argument("--upgrade", action="store_true", help="re-resolve every package, not only the new ones")
    parser.add_argument("--python", default=sys.executable, help="the interpreter the environment is built from")
    parser.add_argument("--diff", action="store_true",
                        help="write nothing: list how this interpreter's packages differ from constraints.txt")
    parser.add_argument("--print-closure", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.print_closure:  # inside the new environment
        print(json.dumps(closure()))
        return 0
    if args.diff:
        found = differences()
        print("\n".join(found) if found else "every package of the test extra's closure is at its pinned version")
        return 0
    with tempfile.TemporaryDirectory() as folder:
        venv = Path(folder) / "venv"
        subprocess.run([args.python, "-m", "venv", str(venv)], check=True)
        python = str(venv / "bin" / "python")
        pins = [] if args.upgrade else ["-c", str(CONSTRAINTS)]
        subprocess.run([python, "-m", "pip", "install", "-q", *pins, readme_torch(), "-e",
                        f"{ROOT}[{','.join(EXTRAS)}]"], check=True)
        found = json.loads(subprocess.run([python, __file__, "--print-closure"], check=True, capture_output=True,
                                          text=True).stdout)
        version = subprocess.run([python, "-c", "import platform; print(platform.python_version())"], check=True,
                                 capture_output=True, text=True).stdout.strip()
    # Without local version labels (torch's "+cpu"): "torch==2.13.0" matches the CPU build here and the build a
    # platform without it gets, where "==2.13.0+cpu" would match nothing.
    lines = [f"{name}=={found[name].split('+')[0]}" for name in sorted(found, key=str.lower)]
    atomic_write_text(CONSTRAINTS, HEADER.format(python=version.rsplit(".", 1)[0]) + "\n".join(lines) + "\n")
    print(f"{CONSTRAINTS.name}: {len(lines)} pins ({'re-resolved' if args.upgrade else 'kept, new ones added'})")
    return 0


if __name__ == "__main__":
    raise SystemExit(run_script(main))
