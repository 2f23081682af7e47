"""A fleet: many AGVs in one warehouse with lifelong tasks, conflict rules, planners, and execution in physics.

    from agv_mujoco.fleet import FleetGrid, make_planner, run_grid
    run = run_grid(layout, 16, make_planner("pibt"), steps=1000, seed=0)
    run.report["throughput_per_100_steps"]

docs/explanation/fleet.md describes the rules and the figures.
"""

from __future__ import annotations

from agv_mujoco.fleet.conflicts import WAIT, Resolution, resolve_moves
from agv_mujoco.fleet.grid import FleetGrid, FleetStep
from agv_mujoco.fleet.planners import PLANNERS, LearnedPlanner, Planner, make_planner
from agv_mujoco.fleet.runner import FleetRun, run_grid
from agv_mujoco.fleet.tasks import TASK_KINDS, TaskStreams

__all__ = ["PLANNERS", "TASK_KINDS", "WAIT", "FleetGrid", "FleetRun", "FleetStep", "LearnedPlanner", "Planner",
           "Resolution", "TaskStreams", "make_planner", "resolve_moves", "run_grid"]
