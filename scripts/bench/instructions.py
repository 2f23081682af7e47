"""Instructions counted by callgrind, for the benchmarks' own work: where CPU time on a shared machine cannot resolve
a change of a few per cent, instruction counts are deterministic (repeats agree to ~0.02 %) and unaffected by load.

A benchmark's child process does its warm-ups, calls `mark()`, then calls `mark()` after each counted run;
`count` runs that child under ``valgrind --tool=callgrind --dump-before=getppid`` (`mark` is an `os.getppid()`
call, which nothing else in these runs makes), so each dump after the first holds exactly one run.  Valgrind runs
the child ~50x slower: count short runs.  Instructions are not time: MuJoCo's stepping and Python's interpreter run
at different instructions per cycle, so a share of instructions is only a guide to a share of time.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path


def mark() -> None:
    """End of a counted run (or of the warm-ups), for `count`."""
    os.getppid()


def count(child: list[str], runs: int) -> list[int]:
    """Instructions of each of the `runs` runs that the Python command line `child` (arguments after the
    interpreter) marks; a `CLIError` when valgrind is missing."""
    from agv_mujoco.cli.common import CLIError

    valgrind = shutil.which("valgrind")
    if valgrind is None:
        raise CLIError("valgrind: not found on PATH (instruction counts need callgrind)")
    with tempfile.TemporaryDirectory() as folder:
        out = Path(folder) / "callgrind.out"
        done = subprocess.run([valgrind, "--tool=callgrind", "--dump-before=getppid", f"--callgrind-out-file={out}",
                               sys.executable, *child], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        if done.returncode != 0:
            raise CLIError(f"valgrind: the counted run failed ({_failure(done)})")
        # callgrind.out.1 ends at the warm-ups' mark; .2, .3, ... are the runs in order.
        return [_total(Path(f"{out}.{i}")) for i in range(2, 2 + runs)]


def _failure(done: subprocess.CompletedProcess) -> str:
    """Why a run under valgrind failed, in one line: an instruction valgrind cannot decode is named with the native
    function it is in (valgrind 3.19 cannot decode one in MuJoCo 4.2's ``mj_collision``, which some physical runs
    reach: count fewer episodes, or use a newer valgrind)."""
    where = re.search(r"Unrecognised instruction at address \S+\s+==\d+==\s+at \S+: (\S+) \(in (\S+)\)", done.stderr)
    if where is not None:
        return f"valgrind cannot decode an instruction in {where.group(1)} of {Path(where.group(2)).name}"
    return f"exit status {done.returncode}"


def _total(dump: Path) -> int:
    match = re.search(r"^(?:summary|totals):\s*(\d+)", dump.read_text(errors="replace"), re.MULTILINE)
    if match is None:
        raise ValueError(f"{dump}: no instruction total")
    return int(match.group(1))
