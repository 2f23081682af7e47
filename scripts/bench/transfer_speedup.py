"""Batched physical evaluation: the same transfer tasks one by one and spread over worker processes, in one run,
with the speed-up and a check that every configuration gives the same episode records.

`mujoco.batch` is not in MuJoCo 4.0.1 and the wheel controller is per-world Python, so the batch is processes
(`agv_mujoco.runs.transfer.compare_tasks`).  Each row times the whole comparison (grid and physical episode per task);
the physical episodes are ~99 % of it.  On a machine shared with other jobs the cores may be busy, so the last
row runs a pure-Python CPU burn one by one and on the same pool size: the speed-up the machine offers right now.

    python scripts/bench/transfer_speedup.py --policy policies/bper-paper10.pt [--map paper-10] [--tasks 200] [--seed 0]
        [--workers 1 2] [--max-steps 300]
"""

from __future__ import annotations

import os
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from agv_mujoco.cli import run_script
from agv_mujoco.cli.common import OneLineParser, check_paths, load_policy_file, positive_int, seed_value
from agv_mujoco.runs.transfer import make_tasks, transfer


def comparable(episodes: list[dict]) -> list[dict]:
    """Episode records without their wall-clock figures, which differ from run to run."""
    return [{**e, "mujoco": {k: v for k, v in e["mujoco"].items() if not k.startswith("wall")}} for e in episodes]


def _burn(n: int) -> int:
    total = 0
    for i in range(n):
        total += i * i
    return total


def control_speedup(workers: int, jobs: int = 8, n: int = 2_000_000) -> float:
    """Speed-up of `workers` processes over one on `jobs` equal CPU-bound jobs, measured now."""
    t0 = time.perf_counter()
    for _ in range(jobs):
        _burn(n)
    alone = time.perf_counter() - t0
    t0 = time.perf_counter()
    with ProcessPoolExecutor(workers) as pool:
        list(pool.map(_burn, [n] * jobs))
    return alone / (time.perf_counter() - t0)


def main() -> None:
    parser = OneLineParser(description=__doc__.splitlines()[0])
    parser.add_argument("--policy", type=Path, default=Path("policies/bper-paper10.pt"))
    parser.add_argument("--map", default="paper-10")
    parser.add_argument("--tasks", type=positive_int, default=200)
    parser.add_argument("--seed", type=seed_value, default=0)
    parser.add_argument("--workers", type=positive_int, nargs="+", default=[1, 2])
    parser.add_argument("--max-steps", type=positive_int, help="episode cap (default: the policy's MDP cap)")
    args = parser.parse_args()
    check_paths(inputs={"--policy": args.policy})
    policy = load_policy_file(args.policy)
    make_tasks(args.map, 1, args.seed)  # fail on a bad map before any timing
    print(f"{args.tasks} tasks on {args.map} with {args.policy}, greedy; {os.cpu_count()} CPUs visible")
    print("| workers | wall (s) | physical episodes/s | physical moves | speed-up | same records |")
    print("| --- | --- | --- | --- | --- | --- |")
    baseline_wall, baseline_records = None, None
    for workers in args.workers:
        report = transfer(policy, args.map, tasks=args.tasks, seed=args.seed, workers=workers,
                          max_steps=args.max_steps)
        wall, records = report["summary"]["wall_s"], comparable(report["episodes"])
        moves = sum(e["mujoco"]["steps"] - e["mujoco"]["blocked"] for e in report["episodes"])
        if baseline_wall is None:
            baseline_wall, baseline_records = wall, records
        print(f"| {workers} | {wall:.1f} | {args.tasks / wall:.2f} | {moves} | {baseline_wall / wall:.2f}x | "
              f"{'yes' if records == baseline_records else 'NO'} |", flush=True)
    for workers in args.workers[1:]:
        print(f"| {workers} (CPU-burn control) | | | | {control_speedup(workers):.2f}x | |")


if __name__ == "__main__":
    raise SystemExit(run_script(main))
