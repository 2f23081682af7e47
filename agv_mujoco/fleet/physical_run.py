"""A grid plan executed by the physical fleet through the visit-order layer, with AGVs made to run late on purpose.

`execute_plan` places a `MujocoFleet` on the plan's starts and, every control tick, starts the move of each AGV at
rest whose next cell is free for it in the plan's order (`VisitOrder`).  Lateness, per AGV and seeded:

- `pause_probability` / `max_pause`: before a move an AGV holds still for a uniform 0..`max_pause` seconds with this
  probability (a picker loading it, a network hiccup);
- `slow_agvs` / `slow_factor`: that many AGVs (the lowest ids) drive and turn at `slow_factor` of the nominal speed.

The report counts what physically happened: AGV-AGV and AGV-shelf contacts, tasks completed (a task is the plan's
arrival at the goal, now reached in physics), the simulated time it took, and whether every cell saw its AGVs in the
plan's order.  Throughput is compared with the grid's for the same plan at `DEFAULT_STEP_SECONDS` per grid step.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import numpy as np

from agv_mujoco.fleet.execution import VisitOrder
from agv_mujoco.fleet.grid import DEFAULT_STEP_SECONDS
from agv_mujoco.fleet.physics import MujocoFleet
from agv_mujoco.fleet.runner import FleetRun
from agv_mujoco.layout import Layout
from agv_mujoco.worlds.mujoco.config import PhysicsConfig

MAX_RETRIES = 3
"""Moves that end outside their target cell (a primitive timeout) are retried this often before the run stops."""


def _flat_to_cell(layout: Layout, flat: int) -> tuple[int, int]:
    return divmod(int(flat), layout.cols)


def goal_visits(run: FleetRun, order: VisitOrder) -> list[set[int]]:
    """Per AGV, the indices into its visit list at which the plan has it arrive at its goal (a task done)."""
    arrivals: list[set[int]] = [set() for _ in range(run.cells.shape[1])]
    for agv in range(run.cells.shape[1]):
        steps = order.entry_step[agv]
        for k in range(1, len(steps)):
            t = steps[k]
            if run.cells[t, agv] == run.goals[t - 1, agv]:
                arrivals[agv].add(k)
    return arrivals


def execute_plan(layout: Layout, run: FleetRun, config: PhysicsConfig | None = None, pause_probability: float = 0.0,
                 max_pause: float = 0.0, slow_agvs: int = 0, slow_factor: float = 1.0, seed: int = 0,
                 max_sim_seconds: float | None = None,
                 on_fleet: Callable[[MujocoFleet], None] | None = None) -> dict:
    """Run the plan of `run` (made with ``keep_log=True``) on physical AGVs; see the module doc for the options.

    `on_fleet` is called with the fleet before the first tick (a recorder or a video attaches its tick hook there).
    """
    if run.cells is None:
        raise ValueError("the grid run kept no log: run it with keep_log=True")
    if not 0.0 <= pause_probability <= 1.0:
        raise ValueError(f"pause_probability must be in [0, 1], got {pause_probability}")
    if max_pause < 0 or not 0 < slow_factor <= 1 or slow_agvs < 0:
        raise ValueError("max_pause must be >= 0, slow_factor in (0, 1], slow_agvs >= 0")
    config = config or PhysicsConfig()
    n = run.cells.shape[1]
    slow = dataclasses.replace(config, max_speed=config.max_speed * slow_factor,
                               max_turn_rate_deg=config.max_turn_rate_deg * slow_factor)
    configs = [slow if i < slow_agvs else config for i in range(n)]
    order = VisitOrder.from_plan(run.cells)
    arrivals = goal_visits(run, order)
    fleet = MujocoFleet(layout, [_flat_to_cell(layout, c) for c in run.cells[0]], configs)
    for agv in range(n):
        nxt = _next_goal(run, order, agv)
        if nxt is not None:
            fleet.show_goal(agv, nxt)
    if on_fleet is not None:
        on_fleet(fleet)
    rng = np.random.default_rng(seed)
    hold_until = np.zeros(n)
    entries: dict[int, list[int]] = {c: [] for c in order.order}
    for agv in range(n):
        entries[int(run.cells[0, agv])].append(agv)
    retries, tasks, stalled = 0, 0, False
    paused = 0
    limit = max_sim_seconds if max_sim_seconds is not None else 20.0 * len(run.cells) * DEFAULT_STEP_SECONDS
    dt = config.steps_per_tick * config.timestep
    moving_to: list[int | None] = [None] * n  # the cell of the move under way (paused, driving or retried)
    started = [False] * n  # whether that move has begun driving (its entry is recorded once)
    while not all(order.done(i) for i in range(n)) and fleet.time < limit:
        for agv in range(n):
            if fleet.busy(agv) or order.done(agv) or fleet.time < hold_until[agv] or not order.may_enter(agv):
                continue
            if moving_to[agv] is None and pause_probability > 0 and rng.random() < pause_probability:
                hold_until[agv] = fleet.time + rng.uniform(0.0, max_pause)
                moving_to[agv] = order.next_cell(agv)  # the pause belongs to this move: draw once
                paused += 1
                continue
            target = order.next_cell(agv)
            if not started[agv]:
                entries[target].append(agv)
                started[agv] = True
            moving_to[agv] = target
            fleet.start_move(agv, _flat_to_cell(layout, target))
        if not any(fleet.busy(i) or fleet.time < hold_until[i] for i in range(n)):
            stalled = True  # nobody moving, nobody pausing, nobody allowed to move: a deadlock
            break
        for agv in fleet.tick():
            target = moving_to[agv]
            if fleet.cell(agv) != _flat_to_cell(layout, target):
                retries += 1
                if retries > MAX_RETRIES * n:
                    stalled = True
                continue
            order.arrived(agv)
            moving_to[agv], started[agv] = None, False
            if order.progress[agv] in arrivals[agv]:
                tasks += 1
                nxt = _next_goal(run, order, agv)
                if nxt is not None:
                    fleet.show_goal(agv, nxt)
        if stalled:
            break
    sim_seconds = fleet.time
    grid_seconds = (len(run.cells) - 1) * DEFAULT_STEP_SECONDS
    planned_tasks = sum(len(a) for a in arrivals)
    order_kept = all(entries[c] == order.order[c][:len(entries[c])] for c in order.order)

    finished = all(order.done(i) for i in range(n))
    return {
        "world": "mujoco",
        "agvs": n,
        "plan_steps": len(run.cells) - 1,
        "moves_planned": order.moves,
        "moves_executed": sum(order.progress),
        "tasks_planned": planned_tasks,
        "tasks_completed": tasks,
        "finished": finished,
        "deadlock": stalled or not finished,
        "sim_seconds": sim_seconds,
        "grid_seconds": grid_seconds,
        "throughput_per_hour": 3600.0 * tasks / max(sim_seconds, dt),
        "grid_throughput_per_hour": 3600.0 * planned_tasks / grid_seconds,
        "throughput_vs_grid": (planned_tasks and (tasks / max(sim_seconds, dt)) / (planned_tasks / grid_seconds)),
        "agv_agv_contacts": fleet.agv_contacts,
        "agv_shelf_contacts": fleet.shelf_contacts,
        "visit_order_kept": order_kept,
        "retries": retries,
        "pauses": paused,
        "disturbances": {"pause_probability": pause_probability, "max_pause": max_pause, "slow_agvs": slow_agvs,
                         "slow_factor": slow_factor, "seed": seed},
    }


def _next_goal(run: FleetRun, order: VisitOrder, agv: int) -> tuple[int, int] | None:
    """The goal AGV `agv` heads for after its current visit, as the plan had it."""
    t = order.entry_step[agv][order.progress[agv]]
    if t >= len(run.goals):
        return None
    return divmod(int(run.goals[t, agv]), run.fleet.cols)
