"""The physical-fleet figures (docs/results/fleet.md): grid plans executed by MuJoCo AGVs through the visit-order layer.

    python scripts/figures/fleet_physics_figures.py [--agvs 8] [--steps 200] [--seeds 0,1,2] [--json out.json]
        [--set physics.actuator_latency=0.06 physics.odometry=true ...]

For each classical planner and seed: plan `--steps` grid steps for `--agvs` AGVs on warehouse-20x30, then execute
the plan in physics twice, nominal and with AGVs made late (each move preceded by a pause of up to 3 s with
probability 0.2, and two AGVs at 60 % speed).  Prints contacts (AGV-AGV, AGV-shelf), deadlock, whether every cell
saw its AGVs in the plan's order, and throughput against the grid's for the same plan (1.43 s per grid step).
`--set physics.KEY=VALUE` (or `--physics KEY=VALUE`) sets `PhysicsConfig` fields for every AGV (the physics
issue's disturbances: actuator latency, odometry and its noise, floor codes, map ranging, latency compensation);
with odometry on, the table adds how far the AGVs' estimates drifted from the truth and how many floor-code fixes
and map-ranging corrections (axes corrected, readings rejected) they took.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

from agv_mujoco.cli import run_script
from agv_mujoco.cli.common import (
    OneLineParser,
    add_physics_arguments,
    check_paths,
    physics_overrides,
    positive_int,
)
from agv_mujoco.core.atomic import atomic_write_text
from agv_mujoco.fleet import make_planner, run_grid
from agv_mujoco.fleet.physical_run import execute_plan
from agv_mujoco.maps.specs import load_named
from agv_mujoco.worlds.mujoco import PhysicsConfig

LATE = {"pause_probability": 0.2, "max_pause": 3.0, "slow_agvs": 2, "slow_factor": 0.6}


def main() -> None:
    parser = OneLineParser(description=__doc__.splitlines()[0])
    parser.add_argument("--map", default="warehouse-20x30")
    parser.add_argument("--agvs", type=positive_int, default=8)
    parser.add_argument("--steps", type=positive_int, default=200)
    parser.add_argument("--seeds", default="0,1,2")
    parser.add_argument("--planners", default="prioritised,pibt")
    parser.add_argument("--late", default="no,yes", help="which runs: no (nominal), yes (AGVs made late), or both")
    add_physics_arguments(parser, "physics.actuator_latency=0.06 physics.odometry=true "
                          "physics.floor_codes=true (every AGV)")
    parser.add_argument("--json", type=Path)
    args = parser.parse_args()
    check_paths(outputs={"--json": args.json})
    layout = load_named(args.map)
    physics = PhysicsConfig(**physics_overrides(args)[0])
    print(f"physics: actuator_latency {physics.actuator_latency} s, odometry {physics.odometry}"
          + f", latency compensation {physics.latency_compensation}"
          + (f" (encoder noise {physics.odometry_noise}, gyro {physics.odometry_gyro}, floor codes "
             f"{physics.floor_codes}, map ranging {physics.map_ranging is not False})" if physics.odometry else ""))
    rows = []
    print("| planner | seed | AGVs made late | moves | tasks | sim s (grid s) | throughput vs grid | s / move "
          "| AGV-AGV | AGV-shelf | deadlock | order kept | retries | odometry drift m (worst, mean worst) "
          "| floor-code fixes | map-ranging fixes (axes, rejected) | wall s |")
    print("| --- " * 17 + "|")
    for planner in args.planners.split(","):
        for seed in (int(s) for s in args.seeds.split(",")):
            run = run_grid(layout, args.agvs, make_planner(planner), args.steps, seed=seed, keep_log=True)
            for late in (flag == "yes" for flag in args.late.split(",")):
                began = time.perf_counter()
                report = execute_plan(layout, run, physics, seed=seed, **(LATE if late else {}))
                wall = time.perf_counter() - began
                rows.append({"planner": planner, "seed": seed, "late": late, "grid": run.report, "mujoco": report})
                print(f"| {planner} | {seed} | {'yes' if late else 'no'} | "
                      f"{report['moves_executed']}/{report['moves_planned']} | "
                      f"{report['tasks_completed']}/{report['tasks_planned']} | "
                      f"{report['sim_seconds']:.1f} ({report['grid_seconds']:.1f}) | "
                      f"{report['throughput_vs_grid']:.3f} | {report['seconds_per_move']:.2f} | "
                      f"{report['agv_agv_contacts']} | {report['agv_shelf_contacts']} | {report['deadlock']} | "
                      f"{report['visit_order_kept']} | {report['retries']} | {_drift(report)} | "
                      f"{report['floor_code_fixes']} | {_ranging(report)} | {wall:.0f} |",
                      flush=True)
    if args.json is not None:
        atomic_write_text(args.json, json.dumps(rows) + "\n")


def _ranging(report: dict) -> str:
    fixes = report["map_ranging_fixes"]
    return f"{fixes['axes']}, {fixes['rejected']}" if report["disturbances"]["map_ranging"] else "-"


def _drift(report: dict) -> str:
    drift = report["odometry_error_m"]
    return "-" if drift is None else f"{drift['worst']:.2f}, {drift['mean_worst']:.2f}"


if __name__ == "__main__":
    raise SystemExit(run_script(main))
