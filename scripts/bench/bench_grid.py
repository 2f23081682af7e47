"""Env steps/s of AGVEnv over GridWorld against gymnasium's FrozenLake-v1, in the same run, and their ratio.

Both go through `gymnasium.make` (so both pay the same wrapper stack) and take uniformly random actions, resetting
at episode ends; the best of `--repeats` timings is reported to damp noise from other processes.

    python scripts/bench/bench_grid.py [--steps 100000] [--repeats 3]
"""

from __future__ import annotations

import time

import gymnasium as gym
import numpy as np

import agv_mujoco  # noqa: F401  (registers the ids)
from agv_mujoco.cli import run_script
from agv_mujoco.cli.common import OneLineParser, positive_int


def steps_per_second(env: gym.Env, steps: int, seed: int = 0) -> float:
    actions = np.random.default_rng(seed).integers(0, env.action_space.n, size=steps)
    env.reset(seed=seed)
    start = time.perf_counter()
    for action in actions:
        _, _, terminated, truncated, _ = env.step(int(action))
        if terminated or truncated:
            env.reset()
    return steps / (time.perf_counter() - start)


def main() -> None:
    parser = OneLineParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=positive_int, default=100_000)
    parser.add_argument("--repeats", type=positive_int, default=3)
    args = parser.parse_args()
    contenders = {
        "AGVEnv grid paper-10": lambda: gym.make("agv_mujoco/GridAGV-v0", map="paper-10"),
        "AGVEnv grid random:30x30": lambda: gym.make("agv_mujoco/GridAGV-v0", map="random:30x30"),
        "FrozenLake-v1 8x8": lambda: gym.make("FrozenLake-v1", map_name="8x8", is_slippery=False),
    }
    rates = {name: max(steps_per_second(make(), args.steps) for _ in range(args.repeats))
             for name, make in contenders.items()}
    peer = rates["FrozenLake-v1 8x8"]
    print(f"{'env':28} {'steps/s':>10} {'vs FrozenLake':>14}")
    for name, rate in rates.items():
        print(f"{name:28} {rate:10.0f} {rate / peer:13.2f}x")
    print(f"\nslowest AGVEnv costs {peer / min(r for n, r in rates.items() if n.startswith('AGV')):.2f}x "
          "FrozenLake's time per step (target: <= 2x)")


if __name__ == "__main__":
    raise SystemExit(run_script(main))
