"""Env steps/s of AGVEnv over GridWorld against gymnasium's FrozenLake-v1, in paired rounds, and their ratio.

Both go through `gymnasium.make` (so both pay the same wrapper stack) and take uniformly random actions, resetting
at episode ends.  Each round runs every env once in a rotated order (scripts/bench/paired.py); the figure is
AGVEnv's time per step over FrozenLake's within a round, its median and quartiles over rounds (target ≤ 2×).

    python scripts/bench/bench_grid.py [--steps 50000] [--repeats 5]
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import paired

import agv_mujoco  # noqa: F401  (registers the ids)
from agv_mujoco.cli import run_script
from agv_mujoco.cli.common import OneLineParser, positive_int

TARGET = paired.Target(2.0, at_least=False)
"""AGVEnv's time per step at most twice FrozenLake's."""


def steps(env: gym.Env, actions: np.ndarray, seed: int = 0) -> int:
    env.reset(seed=seed)
    for action in actions:
        _, _, terminated, truncated, _ = env.step(int(action))
        if terminated or truncated:
            env.reset()
    return len(actions)


def main(argv: list[str] | None = None) -> int:
    parser = OneLineParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=positive_int, default=50_000, help="env steps per run")
    paired.add_arguments(parser, repeats=5)
    args = paired.parse_args(parser, argv)
    started = paired.machine()
    contenders = {
        "AGVEnv paper-10": lambda: gym.make("agv_mujoco/GridAGV-v0", map="paper-10"),
        "AGVEnv random:30x30": lambda: gym.make("agv_mujoco/GridAGV-v0", map="random:30x30"),
        "FrozenLake-v1 8x8": lambda: gym.make("FrozenLake-v1", map_name="8x8", is_slippery=False),
    }
    actions = np.random.default_rng(0).integers(0, 4, size=args.steps)
    sides = []
    for name, make in contenders.items():
        env = make()
        sides.append(paired.Side(name, lambda env=env: paired.timed(lambda: steps(env, actions)),
                                 paired.versions() if name.startswith("AGV") else paired.package_versions(
                                     ["gymnasium", "numpy"])))
    samples = paired.rounds(sides, args.repeats)
    peer = sides[-1]
    figures = [paired.ratio(samples, peer, side, f"grid: {side.name} time per step / FrozenLake's", TARGET)
               for side in sides[:-1]]
    print(f"bench_grid: {args.steps} random steps per run; steps/s, median over {args.repeats} rounds (CPU time)")
    for side in sides:
        median = paired.Spread.of([s[side.name].rate("cpu") for s in samples]).median
        print(f"  {side.name:24} {median:10,.0f}")
    return paired.report("bench_grid", figures, args.json, started)


if __name__ == "__main__":
    raise SystemExit(run_script(main))
