"""Training with noise against training without (the paper's suggested fix for the sim-to-real gap): policies
trained in the physical world with and without a disturbance, each run on the same tasks in the grid world and in
the disturbed physical world, beside the baselines on the same tasks in that world.  Prints a table.

    agv train --world mujoco --map paper-10 --task random --episodes 150 --seed 0 --set eps_decay_unit=step \\
        --mdp observation_extension=position --mdp max_steps=100 --out runs/clean
    agv train ... --physics rangefinder_noise=0.5 --out runs/noisy
    python scripts/figures/noise_training.py --policy clean=runs/clean/policy.pt --policy noisy=runs/noisy/policy.pt \\
        --physics rangefinder_noise=0.5 [--map paper-10] [--tasks 100] [--seed 0] [--max-steps 100] [--json out.json]

Policies go through `agv_mujoco.runs.transfer.transfer` (success in both worlds and the identical-path fraction); the
baselines (random, untrained + loop memory, bug2, A* on the full map: the optimum) through the same episode runner
on the same tasks (`transfer.make_tasks`), in the disturbed physical world and on the grid.  bug2 and the loop
memory use the true cell, A* the whole map: information the observation lacks.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from agv_mujoco.agents import load_policy
from agv_mujoco.agents.baseline_registry import make_baseline, untrained_policy
from agv_mujoco.cli import run_script
from agv_mujoco.cli.common import (
    OneLineParser,
    add_physics_arguments,
    check_paths,
    physics_overrides,
    positive_int,
    seed_value,
)
from agv_mujoco.core.atomic import atomic_write_text
from agv_mujoco.envs.mdp import MDPConfig
from agv_mujoco.runs.transfer import Acting, make_tasks, run_episode, transfer

BASELINES = ("random", "untrained", "bug2", "astar")


def baseline_success(name: str, tasks, physics: dict[str, Any], max_steps: int) -> dict[str, float]:
    """Success of baseline `name` on `tasks` on the grid and in the physical world with `physics`."""
    mdp = MDPConfig(observation="local", max_steps=max_steps)
    actor = untrained_policy(mdp) if name == "untrained" else make_baseline(name, mdp)
    acting = Acting(loop_memory=name == "untrained")
    out = {}
    for world in ("grid", "mujoco"):
        wins = [run_episode(actor, task, world, acting, physics if world == "mujoco" else None).success
                for task in tasks]
        out[world] = sum(wins) / len(wins)
    return out


def main() -> None:
    parser = OneLineParser(description=__doc__.splitlines()[0])
    parser.add_argument("--policy", action="append", required=True, metavar="NAME=FILE",
                        help="a trained policy to compare (repeatable)")
    add_physics_arguments(parser, "physics.rangefinder_noise=0.5 (the disturbance of the "
                          "physical world the policies are run in)")
    parser.add_argument("--map", default="paper-10")
    parser.add_argument("--tasks", type=positive_int, default=100)
    parser.add_argument("--seed", type=seed_value, default=0)
    parser.add_argument("--max-steps", type=positive_int, default=100)
    parser.add_argument("--json", type=Path)
    args = parser.parse_args()
    check_paths(outputs={"--json": args.json})
    physics = physics_overrides(args)[0]
    tasks = make_tasks(args.map, args.tasks, args.seed)
    rows = []
    print(f"{args.tasks} random tasks on {args.map}, seed {args.seed}, cap {args.max_steps}, physics {physics}")
    print("| actor | success grid | success MuJoCo (disturbed) | identical paths | contacts | timeouts |")
    print("| --- | --- | --- | --- | --- | --- |")
    for item in args.policy:
        name, _, file = item.partition("=")
        s = transfer(load_policy(Path(file)), args.map, tasks=args.tasks, seed=args.seed, physics=physics,
                     max_steps=args.max_steps)["summary"]
        rows.append({"actor": name, "file": file, **{k: s[k] for k in (
            "success_grid", "success_mujoco", "identical_paths", "contacts", "timeouts")}})
        print(f"| {name} ({file}) | {s['success_grid']:.3f} | {s['success_mujoco']:.3f} | "
              f"{s['identical_paths']:.3f} | {s['contacts']} | {s['timeouts']} |", flush=True)
    for name in BASELINES:
        s = baseline_success(name, tasks, physics, args.max_steps)
        rows.append({"actor": f"baseline:{name}", "success_grid": s["grid"], "success_mujoco": s["mujoco"]})
        print(f"| baseline:{name} | {s['grid']:.3f} | {s['mujoco']:.3f} | - | - | - |", flush=True)
    if args.json is not None:
        atomic_write_text(args.json, json.dumps({"physics": physics, "map": args.map, "tasks": args.tasks,
                                                 "seed": args.seed, "rows": rows}, indent=1) + "\n")


if __name__ == "__main__":
    raise SystemExit(run_script(main))
