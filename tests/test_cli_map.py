"""`agv map`: generate, show, check; every bad input is one line on stderr and exit 2."""

from __future__ import annotations

import subprocess
import sys

import pytest
from cli_helpers import agv as run

from agv_mujoco.maps.layout import Layout


def test_generate_show_check(tmp_path, capsys) -> None:
    out = tmp_path / "m.txt"
    code, text, _ = run(capsys, "map", "generate", "--kind", "random", "--size", "30x30", "--density", "0.2",
                        "--seed", "3", "--out", str(out))
    assert code == 0 and "wrote" in text
    layout = Layout.load(out)
    assert layout.shape == (30, 30) and abs(layout.density - 0.2) < 0.03
    code, text, _ = run(capsys, "map", "show", str(out), "--png", str(tmp_path / "m.png"))
    assert code == 0 and "optimal length 58" in text and (tmp_path / "m.png").stat().st_size > 0
    assert run(capsys, "map", "check", str(out))[0] == 0
    code, text, _ = run(capsys, "map", "generate", "--kind", "warehouse", "--size", "12x20", "--seed", "1")
    assert code == 0 and Layout.from_text(text).shape == (12, 20)


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["map", "check", "BAD"], "line 2, column 2: unknown character"),
        (["map", "check", "MISSING"], "no such map file"),
        (["map", "show", "nowhere-map"], "not a shipped map"),
        (["map", "generate", "--size", "3"], "ROWSxCOLS"),
        (["map", "generate", "--size", "2000x5"], "outside the supported"),
        (["map", "generate", "--density", "high"], "invalid number"),
        (["map", "generate", "--density", "0.95"], "density"),
        (["map", "generate", "--kind", "hexagons"], "invalid choice"),
        (["map", "frobnicate"], "invalid choice"),
        (["map", "generate", "--kind", "warehouse", "--size", "4x10", "--docks", "2"], "dock rows"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(tmp_path, capsys, argv, needle) -> None:
    (tmp_path / "bad.txt").write_text("S..\n.x.\n..G\n")
    argv = [a.replace("BAD", str(tmp_path / "bad.txt")).replace("MISSING", str(tmp_path / "no.txt")) for a in argv]
    code, _, err = run(capsys, *argv)
    assert code == 2
    assert len(err.strip().splitlines()) == 1 and needle in err and "Traceback" not in err


def test_every_command_has_help(capsys) -> None:
    for argv in (["--help"], ["map", "--help"], ["map", "generate", "--help"], ["map", "show", "--help"],
                 ["map", "check", "--help"]):
        code, out, _ = run(capsys, *argv)
        assert code == 0 and "usage:" in out


def test_console_script_runs() -> None:
    done = subprocess.run([sys.executable, "-m", "agv_mujoco", "map", "show", "paper-10"], capture_output=True,
                          text=True, check=False)
    assert done.returncode == 0 and "optimal length 18" in done.stdout


def test_import_and_export_convert_between_formats_without_touching_the_input(tmp_path, capsys) -> None:
    code, text, _ = run(capsys, "map", "export", "warehouse-10-20-10-2-1", "--out", str(tmp_path / "w.map"))
    assert code == 0 and "5699 free cells" in text
    assert (tmp_path / "w.map").read_text().startswith("type octile\nheight 63\nwidth 161\nmap\n")
    code, text, _ = run(capsys, "map", "import", str(tmp_path / "w.map"), "--out", str(tmp_path / "w.txt"))
    assert code == 0 and Layout.load(tmp_path / "w.txt").shape == (63, 161)
    code, _, _ = run(capsys, "map", "export", "wfi_warehouse", "--format", "pogema", "--out", str(tmp_path / "f.x"))
    assert code == 0 and (tmp_path / "f.x").read_text().count("\n") == 33
    before = (tmp_path / "w.map").read_bytes()
    for argv, needle in ((["import", str(tmp_path / "w.map"), "--out", str(tmp_path / "w.map")], "also the FILE"),
                         (["export", "paper-10", "--out", str(tmp_path / "p.png")], "no map format reads"),
                         (["import", str(tmp_path / "w.txt"), "--format", "movingai", "--out",
                           str(tmp_path / "z.txt")], "type octile")):
        code, _, err = run(capsys, "map", *argv)
        assert code == 2 and needle in err and len(err.strip().splitlines()) == 1
    assert (tmp_path / "w.map").read_bytes() == before
