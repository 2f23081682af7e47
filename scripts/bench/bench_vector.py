"""Env steps/s of `GridVectorEnv` (N grid worlds as NumPy arrays, one call) against gymnasium's `SyncVectorEnv`
over N `AGVEnv`s, the same N, map and random actions, in the same run, and their ratio; then batched greedy
evaluation (`evaluate(envs=64)`) against one episode at a time (`envs=1`) on a shipped policy.

Both vector envs autoreset (NEXT_STEP, gymnasium's default) and take uniformly random actions drawn up front; the
best of `--repeats` timings is reported to damp noise from other processes on the machine.

    python scripts/bench/bench_vector.py [--steps 2000] [--repeats 3] [--envs 1 16 64 256]
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
from gymnasium.vector import SyncVectorEnv, VectorEnv

from agv_mujoco.agents import load_policy
from agv_mujoco.cli import run_script
from agv_mujoco.cli.common import OneLineParser, positive_int
from agv_mujoco.envs.agv_env import AGVEnv
from agv_mujoco.envs.vector_env import GridVectorEnv
from agv_mujoco.runs.evaluation import evaluate

POLICY = Path(__file__).resolve().parents[2] / "policies" / "bper-paper10-random.pt"
SETTINGS = {"paper-10 fixed": ("paper-10", "fixed"), "random:30x30 random tasks": ("random:30x30", "random")}


def env_steps_per_second(envs: VectorEnv, steps: int, seed: int = 0) -> float:
    """Sub-env steps per second over `steps` vector steps."""
    actions = np.random.default_rng(seed).integers(0, 4, size=(steps, envs.num_envs))
    envs.reset(seed=seed)
    start = time.perf_counter()
    for a in actions:
        envs.step(a)
    return steps * envs.num_envs / (time.perf_counter() - start)


def best_of(repeats: int, measure) -> float:
    return max(measure() for _ in range(repeats))


def main() -> None:
    parser = OneLineParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=positive_int, default=2000, help="vector steps per timing")
    parser.add_argument("--repeats", type=positive_int, default=3)
    parser.add_argument("--envs", type=positive_int, nargs="+", default=[1, 16, 64, 256])
    parser.add_argument("--tasks", type=positive_int, default=500,
                        help="evaluation tasks for the batched-evaluation rows")
    args = parser.parse_args()

    print(f"{'map / tasks':28} {'N':>4} {'GridVectorEnv':>14} {'SyncVectorEnv':>14} {'ratio':>7}   (env steps/s)")
    for label, (map_spec, task) in SETTINGS.items():
        makers = {"vector": lambda n, m=map_spec, t=task: GridVectorEnv(n, map=m, task=t),
                  "sync": lambda n, m=map_spec, t=task: SyncVectorEnv([lambda: AGVEnv(m, task=t)] * n)}
        for n in args.envs:
            steps = max(50, args.steps * 16 // max(n, 16))  # keep each timing near the same wall time
            rate = {name: best_of(args.repeats, lambda make=make, n=n, s=steps: env_steps_per_second(make(n), s))
                    for name, make in makers.items()}
            vector, sync = rate["vector"], rate["sync"]
            print(f"{label:28} {n:4d} {vector:14.0f} {sync:14.0f} {vector / sync:6.1f}x", flush=True)

    policy = load_policy(POLICY)
    print(f"\nbatched greedy evaluation, {POLICY.name}, {args.tasks} tasks, seed 0 (the report is identical)")
    print(f"{'map / tasks':28} {'envs=64 s':>10} {'envs=1 s':>10} {'ratio':>7}")
    for label, (map_spec, task) in SETTINGS.items():
        timings = {}
        for envs in (64, 1):
            start = time.perf_counter()
            evaluate(policy, map_spec, tasks=args.tasks, seed=0, task=task, envs=envs)
            timings[envs] = time.perf_counter() - start
        print(f"{label:28} {timings[64]:10.2f} {timings[1]:10.2f} {timings[1] / timings[64]:6.1f}x", flush=True)


if __name__ == "__main__":
    raise SystemExit(run_script(main))
