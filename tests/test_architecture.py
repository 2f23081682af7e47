"""The layers hold: the import-linter contract in pyproject.toml, and a package root with nothing but its face."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_the_declared_import_layers_are_kept() -> None:
    lint = Path(sys.executable).with_name("lint-imports")
    done = subprocess.run([str(lint), "--no-cache"], cwd=ROOT, capture_output=True, text=True)
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-2000:]
    assert "0 broken" in done.stdout


def test_the_package_root_holds_only_its_face() -> None:
    """Every module but the package's face and entry point lives on a floor (a subpackage)."""
    modules = sorted(p.name for p in (ROOT / "agv_mujoco").glob("*.py"))
    assert modules == ["__init__.py", "__main__.py"]
