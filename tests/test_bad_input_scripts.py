"""The bad-input suite, part four: every script in scripts/ checks its arguments as the `agv` commands do.

Each script parses with the CLI's `OneLineParser` and runs through `agv_mujoco.cli.run_script`, so a bad option is
one line on stderr and exit 2, and its own errors, a full disk and SIGINT/SIGTERM end as a command's do.  Each is
run here as ``python SCRIPT --no-such-option`` would run it (in this process, with that argv).
"""

from __future__ import annotations

import runpy
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SCRIPTS = sorted(p for p in (ROOT / "scripts").rglob("*.py") if p.name != "__init__.py"
                 and "def main" in p.read_text())


@pytest.mark.parametrize("script", SCRIPTS, ids=[str(p.relative_to(ROOT / "scripts")) for p in SCRIPTS])
def test_a_script_refuses_an_unknown_option_in_one_line(script, monkeypatch, capsys):
    text = script.read_text()
    assert "argparse.ArgumentParser(" not in text and "run_script(main)" in text, \
        f"{script.name} parses its arguments without the CLI's checks"
    monkeypatch.setattr(sys, "argv", [str(script), "--no-such-option"])
    monkeypatch.syspath_prepend(str(script.parent))
    with pytest.raises(SystemExit) as caught:
        runpy.run_path(str(script), run_name="__main__")
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert caught.value.code == 2 and len(lines) == 1 and "Traceback" not in err, err
    named = "--no-such-option" in lines[0] or "arguments are required" in lines[0]  # its own required ones first
    assert named and lines[0].startswith(f"{script.name}: "), lines[0]
