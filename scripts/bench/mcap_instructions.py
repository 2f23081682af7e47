"""Instructions the MCAP recorder adds to the physical evaluation of `scripts/bench/bench_mcap.py`, counted by
callgrind (scripts/bench/instructions.py).

CPU time on a shared machine cannot resolve a change of a few milliseconds in a 0.35 CPU-s run; instruction counts
are deterministic.  In the child, every variant runs once untimed (imports, caches, the first compile), then each
variant of the order given runs once, each run counted on its own.  Printed: each run's instructions and what
recording adds over `off`.  It is an instrument for the recorder's own work, not the issue's figure: the recorder's
Python runs at a lower IPC than MuJoCo's stepping, so its share of CPU time is about twice its share of
instructions (docs/reference/recording.md, *Cost*).

    python scripts/bench/mcap_instructions.py [--episodes 8] [--order off record ros2]    (~5 min: valgrind ~50x slower)

Valgrind 3.19 cannot decode an instruction of MuJoCo 4.2's collision code that some episodes reach (the default 8
do): the command then says so in one line; ``--episodes 1`` runs.
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

from instructions import count, mark

from agv_mujoco.cli import run_script
from agv_mujoco.cli.common import OneLineParser, positive_int

VARIANTS = ("off", "record", "live", "record+live", "ros2")


def child(order: list[str], episodes: int) -> None:
    import bench_mcap

    with tempfile.TemporaryDirectory() as folder:
        log = Path(folder) / "physical.mcap"
        for variant in dict.fromkeys(order):
            bench_mcap.shortest_path_episodes(bench_mcap.observers_for(variant, log), episodes)
        mark()
        for variant in order:
            bench_mcap.shortest_path_episodes(bench_mcap.observers_for(variant, log), episodes)
            mark()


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
    runs = count([__file__, "--child", "--episodes", str(args.episodes), "--order", *args.order], len(args.order))
    print(f"instructions of one physical run of {args.episodes} episodes (callgrind)\n")
    print(f"{'variant':12} {'instructions':>15} {'adds vs off':>15}")
    off = next((n for variant, n in zip(args.order, runs, strict=True) if variant == "off"), None)
    for variant, n in zip(args.order, runs, strict=True):
        added = "" if off is None or variant == "off" else f"{(n - off) / 1e6:,.1f} M ({100 * (n - off) / off:.2f} %)"
        print(f"{variant:12} {n / 1e6:13,.1f} M {added:>15}")


if __name__ == "__main__":
    raise SystemExit(run_script(main))
