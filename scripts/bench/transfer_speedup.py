"""Batched physical evaluation: the same transfer tasks one by one and spread over worker processes, in paired
rounds, with the speed-up and a check that every configuration gives the same episode records.

`mujoco.batch` is not in MuJoCo 4.0.1 and the wheel controller is per-world Python, so the batch is processes
(`agv_mujoco.runs.transfer.compare_tasks`).  Each side times the whole comparison (grid and physical episode per
task); the physical episodes are ~99 % of it.  On a machine shared with other jobs the cores may be busy, so each
round also runs a pure-Python CPU burn one by one and on the same pool size: the speed-up the machine offers right
now.  A speed-up is elapsed time, so its verdict reads wall seconds (CPU seconds, workers included, beside them).

    python scripts/bench/transfer_speedup.py --policy policies/bper-paper10.pt [--map paper-10] [--tasks 200]
        [--seed 0] [--workers 2] [--max-steps 300] [--repeats 3]
"""

from __future__ import annotations

import os
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import paired

from agv_mujoco.cli import run_script
from agv_mujoco.cli.common import OneLineParser, check_paths, load_policy_file, positive_int, seed_value
from agv_mujoco.runs.transfer import make_tasks, transfer

BURN_JOBS, BURN_N = 8, 2_000_000


def comparable(episodes: list[dict]) -> list[dict]:
    """Episode records without their wall-clock figures, which differ from run to run."""
    return [{**e, "mujoco": {k: v for k, v in e["mujoco"].items() if not k.startswith("wall")}} for e in episodes]


def _burn(n: int) -> int:
    total = 0
    for i in range(n):
        total += i * i
    return total


def burn(workers: int) -> int:
    """`BURN_JOBS` equal CPU-bound jobs, in this process or on a pool of `workers`."""
    if workers == 1:
        for _ in range(BURN_JOBS):
            _burn(BURN_N)
    else:
        with ProcessPoolExecutor(workers) as pool:
            list(pool.map(_burn, [BURN_N] * BURN_JOBS))
    return BURN_JOBS


def main(argv: list[str] | None = None) -> int:
    parser = OneLineParser(description=__doc__.splitlines()[0])
    parser.add_argument("--policy", type=Path, default=Path("policies/bper-paper10.pt"))
    parser.add_argument("--map", default="paper-10")
    parser.add_argument("--tasks", type=positive_int, default=200)
    parser.add_argument("--seed", type=seed_value, default=0)
    parser.add_argument("--workers", type=positive_int, default=2, help="the pool size set against one worker")
    parser.add_argument("--max-steps", type=positive_int, help="episode cap (default: the policy's MDP cap)")
    paired.add_arguments(parser, repeats=3)
    args = paired.parse_args(parser, argv)
    check_paths(inputs={"--policy": args.policy})
    policy = load_policy_file(args.policy)
    make_tasks(args.map, 1, args.seed)  # fail on a bad map before any timing
    started = paired.machine()
    records: dict[int, list] = {}

    def compare(workers: int) -> int:
        report = transfer(policy, args.map, tasks=args.tasks, seed=args.seed, workers=workers,
                          max_steps=args.max_steps)
        records.setdefault(workers, comparable(report["episodes"]))
        return args.tasks if comparable(report["episodes"]) == records[workers] else 0

    here = paired.versions()
    sides = [paired.Side(f"transfer, {w} worker{'s' * (w > 1)}", lambda w=w: paired.timed(lambda: compare(w), True),
                         here) for w in (1, args.workers)]
    sides += [paired.Side(f"CPU burn, {w} worker{'s' * (w > 1)}", lambda w=w: paired.timed(lambda: burn(w), True),
                          here) for w in (1, args.workers)]
    samples = paired.rounds(sides, args.repeats, warmup=0)
    same = records[1] == records[args.workers] and all(s[side.name].work > 0 for s in samples for side in sides)
    print(f"transfer_speedup: {args.tasks} tasks on {args.map} with {args.policy}, greedy; {os.cpu_count()} CPUs "
          f"visible; the same records with 1 and {args.workers} workers in every round: {'yes' if same else 'NO'}")
    figures = [paired.ratio(samples, sides[1], sides[0], f"transfer: {args.workers} workers / 1", basis="wall"),
               paired.ratio(samples, sides[3], sides[2], f"transfer: CPU-burn control, {args.workers} workers / 1",
                            basis="wall")]
    status = paired.report("transfer_speedup", figures, args.json, started)
    return status if same else 1


if __name__ == "__main__":
    raise SystemExit(run_script(main))
