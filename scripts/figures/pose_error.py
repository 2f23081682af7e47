"""How far the physical AGV's own pose estimate strays from the truth over long episodes, per localisation.

    python scripts/figures/pose_error.py [--moves 300] [--episodes 2] [--localisation odometry odometry+scan]
        [--set physics.rangefinder_noise=0.05 ...] [--seed 0]

Each episode is a random walk of `--moves` executed moves (uniform among the moves the rangefinders allow) on a
held-out layout of each family (warehouse 30x30, random 20 % 30x30, U-trap 25x25, maze 21x21: `experiments.heldout`),
the AGV starting from a known pose with the default encoder and gyro noise.  After every move the estimate's
distance from the true pose is read (`info["odometry_error"]`); the table gives its mean and maximum over all moves
of all episodes, and its mean at the last move, per localisation, on the same walks' layouts and seeds.
"""

from __future__ import annotations

import sys
import time

import numpy as np

from agv_mujoco.cli import run_script
from agv_mujoco.cli.common import OneLineParser, add_physics_arguments, physics_overrides
from agv_mujoco.core.typed_config import ConfigError
from agv_mujoco.experiments.heldout import held_out_layouts
from agv_mujoco.maps.generators import random_task
from agv_mujoco.worlds.mujoco import MujocoWorld, PhysicsConfig

LAYOUTS = (("warehouse", 30), ("random", 30), ("utrap", 25), ("maze", 21))


def walk(world: MujocoWorld, layout, moves: int, seed: int) -> tuple[list[float], list[float]]:
    """Position (m) and heading (deg) error of the estimate after each of `moves` executed random moves."""
    rng = np.random.default_rng(seed)
    world.reset(layout, layout.start, rng)
    position, heading = [], []
    while len(position) < moves:
        free = [a for a, v in enumerate(world.sense()) if v != -1]
        result = world.move(int(rng.choice(free)))
        error_m, error_deg = result.details["odometry_error"]
        position.append(error_m)
        heading.append(error_deg)
    return position, heading


def main() -> int:
    parser = OneLineParser(description=__doc__.splitlines()[0])
    parser.add_argument("--moves", type=int, default=300)
    parser.add_argument("--episodes", type=int, default=2, help="episodes per layout family")
    parser.add_argument("--localisation", nargs="+", default=["odometry", "odometry+scan"])
    add_physics_arguments(parser, "physics.rangefinder_noise=0.05")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    try:
        physics = physics_overrides(args)[0]
        for mode in args.localisation:
            PhysicsConfig(**physics, localisation=mode)
    except (ConfigError, ValueError) as exc:
        print(f"pose_error: {exc}", file=sys.stderr)
        return 2
    if "truth" in args.localisation or args.moves < 1 or args.episodes < 1:
        print("pose_error: --localisation modes must estimate (not truth); --moves and --episodes >= 1",
              file=sys.stderr)
        return 2
    walks = []
    for family, side in LAYOUTS:
        layouts = [layout for layout in held_out_layouts(family, args.episodes) if layout.rows == side]
        for i, layout in enumerate(layouts):
            task_rng = np.random.default_rng([args.seed, i])
            walks.append((f"{family} {side}x{side}", random_task(layout, task_rng) if family != "utrap" else layout,
                          args.seed * 1000 + i))
    print(f"{len(walks)} random walks of {args.moves} moves (held-out layouts: "
          f"{', '.join(f'{f} {s}x{s}' for f, s in LAYOUTS)}); physics {physics or 'default'}")
    print("| localisation | position error mean / max (m) | at the last move, mean (m) | heading error mean / max "
          "(deg) | wall s |")
    print("| --- | --- | --- | --- | --- |")
    for mode in args.localisation:
        world = MujocoWorld(PhysicsConfig(**physics, localisation=mode))
        t0 = time.perf_counter()
        position, heading, last = [], [], []
        for _, layout, seed in walks:
            p, h = walk(world, layout, args.moves, seed)
            position += p
            heading += h
            last.append(p[-1])
        print(f"| {mode} | {np.mean(position):.4f} / {np.max(position):.4f} | {np.mean(last):.4f} | "
              f"{np.mean(heading):.3f} / {np.max(heading):.3f} | {time.perf_counter() - t0:.0f} |", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(run_script(main))
