"""`agv fleet`: N AGVs with lifelong tasks on one map, driven by a named planner or a policy file on every AGV."""

from __future__ import annotations

import argparse
import json
import os
import tempfile
from pathlib import Path

from agv_mujoco.cli.common import CLIError, user_errors

WORLDS = ("grid",)


def register(sub: argparse._SubParsersAction) -> None:
    from agv_mujoco.fleet import PLANNERS, TASK_KINDS

    parser = sub.add_parser("fleet", help="a fleet of AGVs with lifelong tasks: throughput, conflicts, deadlocks")
    parser.add_argument("--map", default="warehouse-20x30", help="map spec (a generator spec draws one layout)")
    parser.add_argument("--agvs", type=int, default=8, help="number of AGVs")
    how = parser.add_mutually_exclusive_group()
    how.add_argument("--planner", choices=tuple(PLANNERS), help="a classical planner (default: prioritised)")
    how.add_argument("--policy", type=Path, help="a single-AGV policy.pt run on every AGV (decentralised)")
    parser.add_argument("--steps", type=int, default=1000, help="fleet steps (every AGV moves or waits once)")
    parser.add_argument("--world", choices=WORLDS, default="grid")
    parser.add_argument("--tasks", choices=TASK_KINDS, default="shelves",
                        help="shelves: shelf face -> dock -> shelf face ...; uniform: any free cell")
    parser.add_argument("--seed", type=int, default=0, help="seeds the starts, every task stream and tie-breaks")
    parser.add_argument("--json", type=Path, help="write the report here (atomically)")
    parser.set_defaults(func=run)


def _validate(args: argparse.Namespace) -> None:
    if args.agvs < 1:
        raise CLIError(f"--agvs must be at least 1, got {args.agvs}")
    if args.steps < 1:
        raise CLIError(f"--steps must be at least 1, got {args.steps}")
    if args.policy is not None and not args.policy.is_file():
        raise CLIError(f"--policy: no such policy file: {args.policy}")
    if args.json is not None:
        if args.json.is_dir():
            raise CLIError(f"--json: {args.json} is a directory")
        inputs = [Path(args.map)] + ([args.policy] if args.policy is not None else [])
        if any(p.exists() and p.resolve() == args.json.resolve() for p in inputs):
            raise CLIError(f"--json {args.json} would overwrite an input")


def write_json_atomic(path: Path, payload: dict) -> None:
    """Write to a temporary file beside `path`, then rename: a crash never leaves half a report."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
    try:
        with os.fdopen(fd, "w") as f:
            f.write(json.dumps(payload, indent=1) + "\n")
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def summary_lines(report: dict) -> list[str]:
    collisions = report["collisions"]
    ratio = report["mean_task_time_ratio"]
    return [
        f"{report['planner']} on {report['map']}: {report['agvs']} AGVs, {report['steps']} steps, "
        f"seed {report['seed']}",
        f"tasks completed {report['tasks_completed']}: {report['throughput_per_100_steps']:.2f} per 100 steps, "
        f"{report['throughput_per_hour']:.0f} per hour ({report['step_seconds']} s per step)",
        f"collisions {collisions['total']} (vertex {collisions['vertex']}, swap {collisions['swap']}, rotation "
        f"{collisions['rotation']}), bumps {report['bumps']}, deadlocks {report['deadlocks']} "
        f"(window {report['deadlock_window']} steps)",
        "mean task time " + ("n/a" if ratio is None else f"{report['mean_task_steps']:.1f} steps, {ratio:.3f}x the "
                             "single-AGV shortest path"),
        f"planner time {report['planner_ms_per_step']:.3f} ms per step",
    ]


@user_errors
def run(args: argparse.Namespace) -> int:
    import numpy as np

    from agv_mujoco.fleet import LearnedPlanner, make_planner, run_grid
    from agv_mujoco.maps import resolve

    _validate(args)
    layout = resolve(args.map).sample(np.random.default_rng(args.seed))
    if args.policy is not None:
        from agv_mujoco.agents import load_policy

        planner = LearnedPlanner(load_policy(args.policy))
    else:
        planner = make_planner(args.planner or "prioritised")
    report = run_grid(layout, args.agvs, planner, args.steps, seed=args.seed, tasks=args.tasks).report
    if args.policy is not None:
        report["policy"] = str(args.policy)
    print("\n".join(summary_lines(report)))
    if args.json is not None:
        write_json_atomic(args.json, report)
        print(f"wrote {args.json}")
    return 0
