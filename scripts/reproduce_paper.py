"""Reproduce the paper's experiments over seeds: train, evaluate, then draw Figures 6-10 and Tables 2-4.

Default sweep: 5 algorithms x {paper-10, paper-30} x 5 seeds x 500 episodes, each run evaluated on 500 tasks with
greedy and softmax acting, plus the generalisation runs (trained on random:10x10, evaluated on unseen random:10x10
and warehouse:20x30 layouts).  Runs go to local processes (--workers, default the CPU count) or to a Ray cluster
(--ray ADDRESS, needs the optional extra agv-mujoco[ray]).  Locally, runs of one map whose learners share a network
shape train as one batched learner per process (up to --max-batch runs: `agv_mujoco.experiments.sweeps.batches`).
Why 20 by default: a member-step costs less the more members share a tick (`python scripts/bench/bench_sweep.py --map
paper-30 --seeds K --episodes 3`, load ~2.4: 2 876 summed env steps/s at K = 10, 3 792 at K = 20, i.e. 0.35 and
0.26 ms per member-step), and one K = 20 paper-30 batch on one worker takes about as long as all the other batches
on the other (docs/results/paper-sweep.md).  A member's results do not depend on its batch-mates, so this moves time,
not figures.
Finished runs are skipped on a re-run; interrupted ones resume from their last checkpoint.  Figures and
tables/markdown go to --docs.

    python scripts/reproduce_paper.py                       # the default sweep
    python scripts/reproduce_paper.py --quick --workers 2   # tiny budgets: checks the whole pipeline in seconds
    python scripts/reproduce_paper.py --maps paper-10 --seeds 3 --no-general
"""

from __future__ import annotations

import argparse
import os
import shlex
import sys
import time
from pathlib import Path

from tqdm import tqdm

from agv_mujoco.cli import run_script
from agv_mujoco.cli.common import OneLineParser, positive_int
from agv_mujoco.core.ray_address import ray_address_problem
from agv_mujoco.experiments.report import write_report
from agv_mujoco.experiments.sweeps import ALGOS, PAPER_MAPS, is_done, plan, run_local, run_ray

QUICK = {"episodes": 5, "tasks": 3, "seeds": 1}
"""--quick budgets: enough to run every stage (train, both evaluations, every figure) in seconds."""


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    parser = OneLineParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--algos", nargs="+", default=list(ALGOS), choices=ALGOS)
    parser.add_argument("--maps", nargs="+", default=list(PAPER_MAPS), help="fixed maps of the paper group")
    parser.add_argument("--seeds", type=positive_int, help="seeds per algorithm and map (default 5)")
    parser.add_argument("--episodes", type=positive_int, help="training episodes per run (default 500)")
    parser.add_argument("--tasks", type=positive_int, help="evaluation tasks per run and mode (default 500)")
    parser.add_argument("--seeds-for", nargs="+", default=[], metavar="MAP=N",
                        help="another seed count for some training maps, e.g. paper-30=2 random:10x10=3")
    parser.add_argument("--no-general", action="store_true", help="skip the generalisation runs (random layouts)")
    parser.add_argument("--quick", action="store_true", help=f"tiny budgets {QUICK} unless given explicitly")
    parser.add_argument("--workers", type=positive_int, default=os.cpu_count() or 1, help="local processes")
    parser.add_argument("--max-batch", type=positive_int, default=20, metavar="K",
                        help="at most K runs (seeds, and algorithms sharing a network shape) train as one batched "
                             "learner in one local process (default 20: a map's four non-dueling presets x 5 seeds)")
    parser.add_argument("--ray", metavar="ADDRESS", help="run on the Ray cluster at ADDRESS instead")
    parser.add_argument("--out", type=Path, default=Path("runs/reproduce"), help="sweep root (run directories)")
    parser.add_argument("--docs", type=Path, default=Path("docs/results"), help="where figures and tables go")
    parser.add_argument("--no-report", action="store_true", help="run the sweep only")
    parser.add_argument("--no-progress", action="store_true",
                        help="no progress bar (there is none either when stderr is not a terminal)")
    args = parser.parse_args(argv)
    defaults = QUICK if args.quick else {"episodes": 500, "tasks": 500, "seeds": 5}
    for key, value in defaults.items():
        if getattr(args, key) is None:
            setattr(args, key, value)
    try:
        args.seeds_for = {m: int(n) for m, n in (item.rsplit("=", 1) for item in args.seeds_for)}
    except ValueError:
        parser.error("--seeds-for takes MAP=N items, e.g. paper-30=2")
    if args.ray is not None and (problem := ray_address_problem(args.ray)):
        parser.error(f"--ray {args.ray}: {problem}")
    return args


def main(argv: list[str] | None = None) -> None:
    args = parse_args(argv)
    specs = plan(args.algos, args.maps, args.seeds, args.episodes, args.tasks, general=not args.no_general,
                 seeds_for=args.seeds_for)
    todo = [s for s in specs if not is_done(s, args.out)]
    print(f"{len(specs)} runs, {len(specs) - len(todo)} finished already, {len(todo)} to run")
    start = time.perf_counter()

    bar = tqdm(total=len(todo), unit="run", desc="sweep", dynamic_ncols=True,
               disable=args.no_progress or not sys.stderr.isatty())

    def report(summary: dict) -> None:
        spec = summary["spec"]
        bar.write(f"done {spec['map']} {spec['algo']} seed {spec['seed']} in {summary['wall_s']:.0f} s "
                  f"({time.perf_counter() - start:.0f} s into the sweep)")
        bar.update(1)

    with bar:
        if args.ray:
            run_ray(todo, args.out, args.ray, report)
        else:
            run_local(todo, args.out, args.workers, report, max_members=args.max_batch)
    print(f"sweep wall time {time.perf_counter() - start:.0f} s for {len(todo)} runs")
    if not args.no_report:
        command = "python scripts/reproduce_paper.py " + shlex.join(sys.argv[1:] if argv is None else argv)
        for path in write_report(specs, args.out, args.docs, command.strip()):
            print(f"wrote {path}")


if __name__ == "__main__":
    raise SystemExit(run_script(main))
