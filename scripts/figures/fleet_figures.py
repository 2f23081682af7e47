"""The grid figures of the fleet results: every planner on warehouse-20x30 at 8, 16 and 32 AGVs, 1000 steps, seeds 0-4.

    python scripts/figures/fleet_figures.py [--steps 1000] [--seeds 5] [--json out.json]

Prints one markdown table row per planner and fleet size: throughput (tasks per 100 steps and per simulated hour),
collisions (vertex + swap + rotation, summed over seeds), deadlocks (AGV spells without progress for the window),
mean task time over the single-AGV shortest path, and planner time per step; mean +- std over seeds.
The learned rows run shipped single-AGV policies on every AGV (decentralised, the others only obstacles).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from agv_mujoco.agents import load_policy
from agv_mujoco.cli import run_script
from agv_mujoco.cli.common import OneLineParser, check_paths, positive_int, positive_ints
from agv_mujoco.core.atomic import atomic_write_text
from agv_mujoco.fleet import LearnedPlanner, make_planner, run_grid
from agv_mujoco.maps.specs import load_named

POLICIES = Path(__file__).resolve().parents[2] / "policies"
LEARNED = ("bper-paper10-6d.pt", "bper-random10.pt")


def planners():
    for name in ("prioritised", "pibt", "random"):
        yield name, lambda name=name: make_planner(name)
    for file in LEARNED:
        policy = load_policy(POLICIES / file)
        yield f"learned ({file})", lambda policy=policy: LearnedPlanner(policy)


def main() -> None:
    parser = OneLineParser(description=__doc__.splitlines()[0])
    parser.add_argument("--map", default="warehouse-20x30")
    parser.add_argument("--agvs", type=positive_ints, default="8,16,32", help="fleet sizes, comma-separated")
    parser.add_argument("--steps", type=positive_int, default=1000)
    parser.add_argument("--seeds", type=positive_int, default=5)
    parser.add_argument("--json", type=Path)
    args = parser.parse_args()
    check_paths(outputs={"--json": args.json})
    layout = load_named(args.map)
    rows = []
    print("| planner | AGVs | tasks / 100 steps | tasks / h | collisions | deadlocks | task time / shortest "
          "| planner ms / step |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- |")
    for label, build in planners():
        for n in args.agvs:
            reports = [run_grid(layout, n, build(), args.steps, seed=s).report for s in range(args.seeds)]
            rows.append({"planner": label, "agvs": n, "runs": reports})

            def stat(key, reports=reports):
                values = np.array([r[key] for r in reports], dtype=float)
                return f"{values.mean():.2f} ± {values.std():.2f}"

            ratios = [r["mean_task_time_ratio"] for r in reports if r["mean_task_time_ratio"] is not None]
            ratio = f"{np.mean(ratios):.3f}" if ratios else "n/a"
            print(f"| {label} | {n} | {stat('throughput_per_100_steps')} | "
                  f"{np.mean([r['throughput_per_hour'] for r in reports]):.0f} | "
                  f"{sum(r['collisions']['total'] for r in reports)} | {sum(r['deadlocks'] for r in reports)} | "
                  f"{ratio} | {stat('planner_ms_per_step')} |", flush=True)
    if args.json is not None:
        atomic_write_text(args.json, json.dumps(rows) + "\n")


if __name__ == "__main__":
    raise SystemExit(run_script(main))
