"""One fleet run on the grid: a planner, a fleet and its task streams, stepped for T steps, measured.

The report is `FleetMetrics.report` plus the planner's wall time per step (the planner alone, not the fleet step).
`steps_log`, when asked for, keeps every step's cells and actions, which is what the physical execution layer
replays and what a recording draws.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from agv_mujoco.fleet.grid import DEFAULT_STEP_SECONDS, FleetGrid
from agv_mujoco.fleet.planners import Planner
from agv_mujoco.fleet.tasks import GoalSequences, TaskKind
from agv_mujoco.maps.dynamic import DynamicConfig
from agv_mujoco.maps.layout import Layout


@dataclass
class FleetRun:
    """A finished grid run: the report, and (with `keep_log`) the cells of every AGV at every step, shape (T+1, N),
    and the goal each AGV was heading for during each step, shape (T, N)."""

    report: dict
    cells: np.ndarray | None = None
    goals: np.ndarray | None = None
    fleet: FleetGrid | None = field(default=None, repr=False)


def run_grid(layout: Layout, n: int, planner: Planner, steps: int, seed: int = 0,
             tasks: TaskKind | GoalSequences = "shelves", keep_log: bool = False,
             step_seconds: float = DEFAULT_STEP_SECONDS, deadlock_window: int | None = None,
             allow_rotations: bool = False, dynamic: DynamicConfig | None = None) -> FleetRun:
    """Run `planner` on a fresh fleet of `n` AGVs for `steps` steps (`allow_rotations`: POGEMA's rule, closed
    rotations executed; planners read it from the fleet and may then plan them), among the people and forklifts of
    `dynamic` (`fleet.obstacles`)."""
    if steps < 1:
        raise ValueError(f"a run needs at least one step, got {steps}")
    fleet = FleetGrid(layout, n, tasks, seed, allow_rotations=allow_rotations, deadlock_window=deadlock_window,
                      dynamic=dynamic)
    planner.reset(fleet, seed)
    cells = [fleet.cells.copy()] if keep_log else None
    goals = [] if keep_log else None
    planning = 0.0
    for _ in range(steps):
        began = time.perf_counter()
        actions = planner.plan(fleet)
        planning += time.perf_counter() - began
        if keep_log:
            goals.append(fleet.goals.copy())
        fleet.step(actions)
        if keep_log:
            cells.append(fleet.cells.copy())
    report = fleet.report(step_seconds)
    report.update({"planner": planner.name, "map": layout.name, "seed": seed, "tasks": fleet.streams.kind,
                   "planner_ms_per_step": 1000.0 * planning / steps, "world": "grid", **planner.diagnostics()})
    return FleetRun(report, np.array(cells) if keep_log else None, np.array(goals) if keep_log else None, fleet)
