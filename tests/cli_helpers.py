"""Calling the `agv` command in-process as a user would, for the CLI tests."""

from __future__ import annotations

from agv_mujoco.cli import main


def run_cli(capsys, argv: list[str]) -> tuple[int, str, str]:
    """(exit status, stdout, stderr) of ``agv ARGV``; argparse's own exits (errors, --help) included."""
    try:
        code = main(argv)
    except SystemExit as exc:
        code = int(exc.code or 0)
    out, err = capsys.readouterr()
    return code, out, err


def agv(capsys, *argv: str) -> tuple[int, str, str]:
    """`run_cli` with the arguments written out, as the command line reads: ``agv(capsys, "map", "check", f)``."""
    return run_cli(capsys, list(argv))


def one_line(err: str) -> str:
    """The single stderr line of a refused command (asserting there is exactly one and no traceback)."""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    return lines[0]
