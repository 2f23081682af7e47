"""Env steps/s of `GridVectorEnv` (N grid worlds as NumPy arrays, one call) against gymnasium's `SyncVectorEnv`
over N `AGVEnv`s, the same N, map and random actions, in paired rounds, and their ratio; then batched greedy
evaluation (`evaluate(envs=64)`) against one episode at a time (`envs=1`) on a shipped policy.

Both vector envs autoreset (NEXT_STEP, gymnasium's default) and take uniformly random actions drawn up front.  Each
round runs both sides once in a rotated order (scripts/bench/paired.py); the ratio is taken within a round.

    python scripts/bench/bench_vector.py [--steps 2000] [--repeats 3] [--envs 1 16 64 256]
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import paired
from gymnasium.vector import SyncVectorEnv, VectorEnv

from agv_mujoco.agents import load_policy
from agv_mujoco.cli import run_script
from agv_mujoco.cli.common import OneLineParser, positive_int
from agv_mujoco.envs.agv_env import AGVEnv
from agv_mujoco.envs.vector_env import GridVectorEnv
from agv_mujoco.runs.evaluation import evaluate

POLICY = Path(__file__).resolve().parents[2] / "policies" / "bper-paper10-random.pt"
SETTINGS = {"paper-10 fixed": ("paper-10", "fixed"), "random:30x30 random tasks": ("random:30x30", "random")}


def env_steps(envs: VectorEnv, steps: int, seed: int = 0) -> paired.Sample:
    """Sub-env steps over `steps` vector steps, timed after the reset."""
    actions = np.random.default_rng(seed).integers(0, 4, size=(steps, envs.num_envs))
    envs.reset(seed=seed)

    def run() -> int:
        for a in actions:
            envs.step(a)
        return steps * envs.num_envs

    return paired.timed(run)


def evaluated(policy, map_spec: str, task: str, tasks: int, envs: int) -> paired.Sample:
    """Greedy evaluation of `tasks` tasks with `envs` envs at a time, timed; the work is the tasks."""
    return paired.timed(lambda: len(evaluate(policy, map_spec, tasks=tasks, seed=0, task=task, envs=envs)["episodes"]))


def main(argv: list[str] | None = None) -> int:
    parser = OneLineParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=positive_int, default=2000, help="vector steps per timing")
    parser.add_argument("--envs", type=positive_int, nargs="+", default=[1, 16, 64, 256])
    parser.add_argument("--tasks", type=positive_int, default=500,
                        help="evaluation tasks for the batched-evaluation rows")
    paired.add_arguments(parser, repeats=3)
    args = paired.parse_args(parser, argv)
    started = paired.machine()
    here, figures = paired.versions(), []
    for label, (map_spec, task) in SETTINGS.items():
        for n in args.envs:
            steps = max(50, args.steps * 16 // max(n, 16))  # keep each timing near the same wall time
            vector = GridVectorEnv(n, map=map_spec, task=task)
            sync = SyncVectorEnv([lambda m=map_spec, t=task: AGVEnv(m, task=t)] * n)
            sides = [paired.Side(f"GridVectorEnv, N = {n}", lambda e=vector, s=steps: env_steps(e, s), here),
                     paired.Side(f"SyncVectorEnv, N = {n}", lambda e=sync, s=steps: env_steps(e, s), here)]
            figures.append(paired.ratio(paired.rounds(sides, args.repeats), *sides,
                                        f"vector: {label}, N = {n}, GridVectorEnv / SyncVectorEnv"))
    policy = load_policy(POLICY)
    for label, (map_spec, task) in SETTINGS.items():
        sides = [paired.Side(f"evaluate, envs = {envs}",
                             lambda e=envs, m=map_spec, t=task: evaluated(policy, m, t, args.tasks, e), here)
                 for envs in (64, 1)]
        figures.append(paired.ratio(paired.rounds(sides, args.repeats), *sides,
                                    f"vector: {label}, {args.tasks} greedy evaluation tasks, envs = 64 / envs = 1"))
    print(f"bench_vector: {args.steps} vector steps per timing (scaled down above N = 16); evaluation of "
          f"{POLICY.name}, seed 0 (the report is identical)")
    return paired.report("bench_vector", figures, args.json, started)


if __name__ == "__main__":
    raise SystemExit(run_script(main))
