"""Instructions the MCAP recorder adds to the physical evaluation of `scripts/bench/bench_mcap.py`, counted by
callgrind.

CPU time on a shared machine cannot resolve a change of a few milliseconds in a 0.35 CPU-s run; instruction counts
are deterministic (repeats agree to ~0.02 %).  This runs itself under `valgrind --tool=callgrind` with
`--dump-before=getppid`: in the child, every variant runs once untimed (imports, caches, the first compile), then
each variant of the order given runs once and is closed by an `os.getppid()` call, so each callgrind dump holds one
run's instructions.  Printed: each run's instructions and what recording adds over `off`.  It is an instrument for
the recorder's own work, not the issue's figure: the recorder's Python runs at a lower IPC than MuJoCo's stepping,
so its share of CPU time is about twice its share of instructions (docs/reference/recording.md, *Cost*).

    python scripts/bench/mcap_instructions.py [--episodes 8] [--order off record]      (~5 min: valgrind is ~50x slower)
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

from agv_mujoco.cli import run_script
from agv_mujoco.cli.common import CLIError, OneLineParser, positive_int

SCRIPTS = Path(__file__).resolve().parent
VARIANTS = ("off", "record", "live", "record+live")


def child(order: list[str], episodes: int) -> None:
    sys.path.insert(0, str(SCRIPTS))
    import bench_mcap

    with tempfile.TemporaryDirectory() as folder:
        log = Path(folder) / "physical.mcap"
        for variant in dict.fromkeys(order):
            bench_mcap.shortest_path_episodes(bench_mcap.observers_for(variant, log), episodes)
        os.getppid()
        for variant in order:
            bench_mcap.shortest_path_episodes(bench_mcap.observers_for(variant, log), episodes)
            os.getppid()


def instructions(dump: Path) -> int:
    match = re.search(r"^(?:summary|totals):\s*(\d+)", dump.read_text(errors="replace"), re.MULTILINE)
    if match is None:
        raise ValueError(f"{dump}: no instruction total")
    return int(match.group(1))


def main() -> None:
    parser = OneLineParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=positive_int, default=8,
                        help="physical episodes per run (the bench's default)")
    parser.add_argument("--order", nargs="+", choices=VARIANTS, default=["off", "record"],
                        help="the runs to count, in this order (each variant is warmed up once first)")
    parser.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        child(args.order, args.episodes)
        return
    valgrind = shutil.which("valgrind")
    if valgrind is None:
        raise CLIError("valgrind: not found on PATH (this script counts instructions with callgrind)")
    with tempfile.TemporaryDirectory() as folder:
        out = Path(folder) / "callgrind.out"
        subprocess.run([valgrind, "--tool=callgrind", "--dump-before=getppid", f"--callgrind-out-file={out}",
                        sys.executable, __file__, "--child", "--episodes", str(args.episodes), "--order", *args.order],
                       check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        # callgrind.out.1 ends at the warm-ups' marker; .2, .3, ... are the runs in order.
        runs = [instructions(Path(f"{out}.{i}")) for i in range(2, 2 + len(args.order))]
    print(f"instructions of one physical run of {args.episodes} episodes (callgrind)\n")
    print(f"{'variant':12} {'instructions':>15} {'adds vs off':>15}")
    off = next((n for variant, n in zip(args.order, runs, strict=True) if variant == "off"), None)
    for variant, n in zip(args.order, runs, strict=True):
        added = "" if off is None or variant == "off" else f"{(n - off) / 1e6:,.1f} M ({100 * (n - off) / off:.2f} %)"
        print(f"{variant:12} {n / 1e6:13,.1f} M {added:>15}")


if __name__ == "__main__":
    raise SystemExit(run_script(main))
