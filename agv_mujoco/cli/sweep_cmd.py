"""`agv sweep`: the paper's experiments over seeds (train, evaluate, Figures 6-10 and Tables 2-4), locally or on Ray.

Default sweep: 5 algorithms x {paper-10, paper-30} x 5 seeds x 500 episodes, each run evaluated on 500 tasks with
greedy and softmax acting, plus the generalisation runs (trained on random:10x10, evaluated on unseen random:10x10
and warehouse:20x30 layouts).  Runs go to local processes (--workers) or to a Ray cluster (--ray ADDRESS, the
optional extra agv-mujoco[ray]); locally, runs of one map whose learners share a network shape train as one batched
learner per process (up to --max-batch runs, `agv_mujoco.experiments.sweeps.batches`).  A member's results do not
depend on its batch-mates, so --workers, --max-batch and --ray move time, not figures.  Finished runs are skipped on
a re-run; interrupted ones resume from their last checkpoint.
"""

from __future__ import annotations

import argparse
import os
import shlex
import sys
import time
from pathlib import Path

from agv_mujoco.cli.common import (
    CLIError,
    add_progress_argument,
    check_output_dir,
    examples,
    positive_int,
    show_progress,
    user_errors,
)

QUICK = {"episodes": 5, "tasks": 3, "seeds": 1}
"""--quick budgets: enough to run every stage (train, both evaluations, every figure) in seconds."""
FULL = {"episodes": 500, "tasks": 500, "seeds": 5}


def register(sub: argparse._SubParsersAction) -> None:
    from agv_mujoco.experiments.sweeps import ALGOS, PAPER_MAPS

    parser = sub.add_parser(
        "sweep", help="the paper's experiments over seeds: train, evaluate, draw Figures 6-10 and Tables 2-4",
        description=__doc__.split("\n\n", 1)[1].strip(),
        epilog=examples("agv sweep --quick --workers 2", "agv sweep --maps paper-10 --seeds 3 --no-general",
                        "agv sweep --ray auto --out runs/reproduce"))
    parser.add_argument("--algos", nargs="+", default=list(ALGOS), choices=ALGOS, metavar="ALGO",
                        help=f"learner presets to compare, of {', '.join(ALGOS)}")
    parser.add_argument("--maps", nargs="+", default=list(PAPER_MAPS), metavar="MAP",
                        help="shipped fixed maps of the paper group, each trained and evaluated on its own start and "
                             "goal (runs travel to Ray workers by map name)")
    parser.add_argument("--seeds", type=positive_int, help=f"seeds per algorithm and map (default {FULL['seeds']})")
    parser.add_argument("--episodes", type=positive_int,
                        help=f"training episodes per run (default {FULL['episodes']})")
    parser.add_argument("--tasks", type=positive_int,
                        help=f"evaluation tasks per run and mode (default {FULL['tasks']})")
    parser.add_argument("--seeds-for", nargs="+", default=[], type=_seeds_for, metavar="MAP=N",
                        help="another seed count for some training maps, e.g. paper-30=2 random:10x10=3")
    parser.add_argument("--no-general", action="store_true", help="skip the generalisation runs (random layouts)")
    parser.add_argument("--quick", action="store_true", help=f"tiny budgets {QUICK} unless given explicitly")
    parser.add_argument("--workers", type=positive_int, default=os.cpu_count() or 1, help="local processes")
    parser.add_argument("--max-batch", type=positive_int, default=20, metavar="K",
                        help="at most K runs (seeds, and algorithms sharing a network shape) train as one batched "
                             "learner in one local process (20: a map's four non-dueling presets x 5 seeds)")
    parser.add_argument("--ray", metavar="ADDRESS",
                        help="run on the Ray cluster at ADDRESS (auto, HOST:PORT or ray://HOST:PORT) instead")
    parser.add_argument("--out", type=Path, default=Path("runs/reproduce"), help="sweep root (run directories)")
    parser.add_argument("--docs", type=Path, default=Path("docs/results"),
                        help="where the figures and tables.md go")
    parser.add_argument("--no-report", action="store_true", help="run the sweep only")
    add_progress_argument(parser)
    parser.set_defaults(func=run)


def _seeds_for(text: str) -> tuple[str, int]:
    """argparse type: ``MAP=N`` with N >= 1."""
    name, sep, count = text.rpartition("=")
    if not sep or not name:
        raise argparse.ArgumentTypeError(f"expected MAP=N, e.g. paper-30=2, got {text!r}")
    return name, positive_int(count)


def check_maps(maps: list[str]) -> None:
    """Every --maps entry a shipped map with one fixed layout (its own start and goal), refused in one line naming it
    otherwise: a sweep's runs are named by their map and travel to Ray workers by that name."""
    from agv_mujoco.maps.specs import load_named, shipped_maps

    shipped = shipped_maps()
    for name in maps:
        if name not in shipped:
            why = "a map file" if Path(name).exists() else "not a shipped map"
            raise CLIError(f"--maps {name}: {why}; the paper group trains on shipped maps by name, one of "
                           f"{', '.join(shipped)}")
        layout = load_named(name)
        if layout.start is None or layout.goal is None:
            raise CLIError(f"--maps {name}: the map has no start and goal for the paper group's fixed task")


@user_errors
def run(args: argparse.Namespace) -> int:
    from agv_mujoco.core.ray_address import ray_address_problem
    from agv_mujoco.experiments.sweeps import GENERAL_TRAIN_MAP, is_done, plan

    for key, value in (QUICK if args.quick else FULL).items():
        if getattr(args, key) is None:
            setattr(args, key, value)
    check_maps(args.maps)
    seeds_for = dict(args.seeds_for)
    trained = [*args.maps, *([] if args.no_general else [GENERAL_TRAIN_MAP])]
    for name in seeds_for:
        if name not in trained:
            raise CLIError(f"--seeds-for {name}: not a training map of this sweep ({', '.join(trained)})")
    check_output_dir(args.out, "--out")
    if not args.no_report:
        check_output_dir(args.docs, "--docs")
    if args.ray is not None and (problem := ray_address_problem(args.ray)):
        raise CLIError(f"--ray {args.ray}: {problem}")
    specs = plan(args.algos, args.maps, args.seeds, args.episodes, args.tasks, general=not args.no_general,
                 seeds_for=seeds_for)
    todo = [s for s in specs if not is_done(s, args.out)]
    print(f"{len(specs)} runs, {len(specs) - len(todo)} finished already, {len(todo)} to run")
    wall = _run(todo, args)
    print(f"sweep wall time {wall:.0f} s for {len(todo)} runs")
    if not args.no_report:
        from agv_mujoco.experiments.report import write_report

        for path in write_report(specs, args.out, args.docs, command(args)):
            print(f"wrote {path}")
    return 0


def _run(todo: list, args: argparse.Namespace) -> float:
    """Run the sweep's unfinished runs with a progress bar and one line per finished run; the wall seconds."""
    from tqdm import tqdm

    from agv_mujoco.experiments.sweeps import run_local, run_ray

    start = time.perf_counter()
    bar = tqdm(total=len(todo), unit="run", desc="sweep", dynamic_ncols=True, disable=not show_progress(args),
               file=sys.stderr)

    def report(summary: dict) -> None:
        spec = summary["spec"]
        bar.write(f"done {spec['map']} {spec['algo']} seed {spec['seed']} in {summary['wall_s']:.0f} s "
                  f"({time.perf_counter() - start:.0f} s into the sweep)", file=sys.stdout)
        bar.update(1)

    with bar:
        if args.ray:
            run_ray(todo, args.out, args.ray, report)
        else:
            run_local(todo, args.out, args.workers, report, max_members=args.max_batch)
    return time.perf_counter() - start


def command(args: argparse.Namespace) -> str:
    """The sweep as a command line with every option that decides its figures (how it ran does not: --workers,
    --max-batch, --ray), for the report to name what produced it."""
    parts = ["agv", "sweep", "--algos", *args.algos, "--maps", *args.maps, "--seeds", str(args.seeds),
             "--episodes", str(args.episodes), "--tasks", str(args.tasks)]
    if args.seeds_for:
        parts += ["--seeds-for", *(f"{name}={n}" for name, n in args.seeds_for)]
    if args.no_general:
        parts.append("--no-general")
    return shlex.join(parts)
