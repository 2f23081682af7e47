"""Batched physical evaluation: the same transfer tasks one by one and spread over worker processes, in one run,
with the speed-up and a check that every configuration gives the same episode records.

`mujoco.batch` is not in MuJoCo 4.0.1 and the wheel controller is per-world Python, so the batch is processes
(`agv_mujoco.transfer.compare_tasks`).  Each row times the whole comparison (grid and physical episode per task);
the physical episodes are ~99 % of it.

    python scripts/transfer_speedup.py --policy policies/bper-paper10.pt [--map paper-10] [--tasks 200] [--seed 0]
        [--workers 1 2] [--max-steps 300]
"""

from __future__ import annotations

import argparse
import os
from dataclasses import replace
from pathlib import Path

from agv_mujoco.agents import load_policy
from agv_mujoco.transfer import make_tasks, transfer


def comparable(episodes: list[dict]) -> list[dict]:
    """Episode records without their wall-clock figures, which differ from run to run."""
    return [{**e, "mujoco": {k: v for k, v in e["mujoco"].items() if not k.startswith("wall")}} for e in episodes]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--policy", type=Path, default=Path("policies/bper-paper10.pt"))
    parser.add_argument("--map", default="paper-10")
    parser.add_argument("--tasks", type=int, default=200)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    parser.add_argument("--max-steps", type=int, help="episode cap (default: the policy's MDP cap)")
    args = parser.parse_args()
    policy = load_policy(args.policy)
    if args.max_steps is not None:
        policy = replace(policy, mdp={**policy.mdp, "max_steps": args.max_steps})
    make_tasks(args.map, 1, args.seed)  # fail on a bad map before any timing
    print(f"{args.tasks} tasks on {args.map} with {args.policy}, greedy; {os.cpu_count()} CPUs visible")
    print("| workers | wall (s) | physical episodes/s | physical moves | speed-up | same records |")
    print("| --- | --- | --- | --- | --- | --- |")
    baseline_wall, baseline_records = None, None
    for workers in args.workers:
        report = transfer(policy, args.map, tasks=args.tasks, seed=args.seed, workers=workers)
        wall, records = report["summary"]["wall_s"], comparable(report["episodes"])
        moves = sum(e["mujoco"]["steps"] - e["mujoco"]["blocked"] for e in report["episodes"])
        if baseline_wall is None:
            baseline_wall, baseline_records = wall, records
        print(f"| {workers} | {wall:.1f} | {args.tasks / wall:.2f} | {moves} | {baseline_wall / wall:.2f}x | "
              f"{'yes' if records == baseline_records else 'NO'} |", flush=True)


if __name__ == "__main__":
    main()
