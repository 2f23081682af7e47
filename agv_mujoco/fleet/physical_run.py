"""A grid plan executed by the physical fleet through the visit-order layer, with AGVs made to run late on purpose.

`execute_plan` places a `MujocoFleet` on the plan's starts and, every control tick, starts the move of each AGV at
rest whose next cell is its turn in the plan's order (`VisitOrder`).  Two things make physical AGVs keep up with
the grid without giving up that order:

- **straight runs**: when the next cells lie on one line and the AGV is already the next visitor of each, it drives
  through them in one primitive (up to `MAX_RUN` cells, ending at a goal) instead of stopping at every cell centre;
  each cell behind it is released once its body has left it (centre `AGV radius + clearance` past the boundary), so
  a follower may start as soon as it is safe;
- **turning while waiting**: an AGV whose next cell is not yet its turn turns in place to face it (inside its own
  cell), so the move starts with the drive.

Lateness, per AGV and seeded: `pause_probability` / `max_pause` (before a move an AGV holds still for a uniform
0..`max_pause` seconds with this probability: a picker loading it, a network hiccup) and `slow_agvs` / `slow_factor`
(that many AGVs, the lowest ids, drive and turn at `slow_factor` of the nominal speed).

The report counts what physically happened: AGV-AGV and AGV-shelf contacts, tasks completed (the plan's arrivals
at goals, reached in physics), the simulated time it took, and whether every cell saw its AGVs in the plan's order.
Throughput is compared with the grid's for the same plan at `DEFAULT_STEP_SECONDS` per grid step.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable

import numpy as np

from agv_mujoco.fleet.execution import VisitOrder
from agv_mujoco.fleet.grid import DEFAULT_STEP_SECONDS
from agv_mujoco.fleet.physics import MujocoFleet
from agv_mujoco.fleet.runner import FleetRun
from agv_mujoco.maps.dynamic import DynamicConfig
from agv_mujoco.maps.layout import Layout
from agv_mujoco.worlds.mujoco.builder import cell_centre
from agv_mujoco.worlds.mujoco.config import PhysicsConfig
from agv_mujoco.worlds.mujoco.controller import profile_time

MAX_RETRIES = 3
"""Drives that end outside their last cell (a primitive timeout) are retried this often per AGV before the run
stops."""
MAX_RUN = 5
"""Most cells one straight drive covers: a longer run brakes later, and holds its cells' order no longer than this."""
TIMEOUT_SHARE = 0.8
"""A straight run is kept short enough that its ideal drive time takes at most this share of the primitive timeout."""
CENTRE_TOLERANCE = 0.1
"""A drive that ends further than this (m) from its cell centre, or by a timeout, is driven again: the next drive
would otherwise start off its line."""


def max_run_cells(config: PhysicsConfig, cell_size: float) -> int:
    """The longest straight run (cells, at least 1) whose ideal drive, accelerating to top speed and braking,
    fits `TIMEOUT_SHARE` of the primitive timeout for that drive (which grows with the drive: controller.py)."""
    def ideal(cells: int) -> float:
        return profile_time(cells * cell_size, config.max_speed, config.max_accel)

    def timeout(cells: int) -> float:  # the controller's primitive timeout for that drive
        return config.timeout_factor * ideal(cells) + config.timeout_slack

    cells = 1
    while cells < MAX_RUN and ideal(cells + 1) <= TIMEOUT_SHARE * timeout(cells + 1):
        cells += 1
    return cells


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


@dataclasses.dataclass
class _AGV:
    """Where one AGV is in its execution."""

    hold_until: float = 0.0
    pause_drawn: bool = False  # the pause before the next drive has been decided
    turning: bool = False  # turning in place towards a cell that is not its turn yet
    run: list[int] = dataclasses.field(default_factory=list)  # cells of the drive under way, in order
    released: int = 0  # how many cells behind it that drive has released
    origin: tuple[float, float] = (0.0, 0.0)  # centre of the cell the drive started from
    axis: tuple[float, float] = (0.0, 0.0)  # unit travel direction
    retries: int = 0


class PlanExecution:
    """Runs one plan on one physical fleet; `step` is one control tick of decisions and physics."""

    def __init__(self, layout: Layout, run: FleetRun, fleet: MujocoFleet, rng: np.random.Generator,
                 pause_probability: float, max_pause: float, pre_turn: bool) -> None:
        self.layout, self.plan, self.fleet, self.rng = layout, run, fleet, rng
        self.pause_probability, self.max_pause, self.pre_turn = pause_probability, max_pause, pre_turn
        self.order = VisitOrder.from_plan(run.cells)
        self.arrivals = goal_visits(run, self.order)
        self.n = fleet.n
        self.agvs = [_AGV() for _ in range(self.n)]
        self.entries: dict[int, list[int]] = {c: [] for c in self.order.order}
        for agv in range(self.n):
            self.entries[int(run.cells[0, agv])].append(agv)
            self._show_goal(agv)
        self.clearance = fleet.release_distance
        self.longest_run = [max_run_cells(config, layout.cell_size) for config in fleet.configs]
        self.tasks = self.pauses = self.retries = 0
        self.ticks = {"moving": 0, "paused": 0, "waiting": 0}
        self.stalled = False

    def cell(self, flat: int) -> tuple[int, int]:
        return divmod(int(flat), self.layout.cols)

    @property
    def finished(self) -> bool:
        return all(self.order.done(i) for i in range(self.n))

    def _show_goal(self, agv: int) -> None:
        """Point AGV `agv`'s goal marker at the goal the plan gives it after its current visit."""
        t = self.order.entry_step[agv][self.order.progress[agv]]
        if t < len(self.plan.goals):
            self.fleet.show_goal(agv, self.cell(self.plan.goals[t, agv]))

    # -- decisions ---------------------------------------------------------------------------------------------
    def _straight_run(self, agv: int) -> list[int]:
        """The next cells the AGV may drive through in one go: on one line, each its turn now, ending at a goal."""
        order, k = self.order, self.order.progress[agv]
        visits = order.visits[agv]
        run = [visits[k + 1]]
        step = visits[k + 1] - visits[k]
        longest = self.longest_run[agv]
        while len(run) < longest and k + len(run) not in self.arrivals[agv] and k + len(run) + 1 < len(visits):
            nxt = visits[k + len(run) + 1]
            if nxt - run[-1] != step or abs(step) == 1 and nxt // self.layout.cols != run[-1] // self.layout.cols:
                break
            if order.order[nxt][order.turn[nxt]] != agv:
                break
            run.append(nxt)
        return run

    def _start(self, agv: int) -> None:
        state, fleet, order = self.agvs[agv], self.fleet, self.order
        if fleet.busy(agv) or order.done(agv) or fleet.time < state.hold_until:
            return
        if not order.may_enter(agv):
            if self.pre_turn:
                state.turning = fleet.start_turn(agv, self.cell(order.next_cell(agv)))
            return
        if not state.pause_drawn:
            state.pause_drawn = True
            if self.pause_probability > 0 and self.rng.random() < self.pause_probability:
                state.hold_until = fleet.time + self.rng.uniform(0.0, self.max_pause)
                self.pauses += 1
                return
        run = self._straight_run(agv)
        for cell in run:
            self.entries[cell].append(agv)
        here = self.cell(order.visits[agv][order.progress[agv]])
        state.run, state.released = run, 0
        state.origin = cell_centre(self.layout, here)
        last = cell_centre(self.layout, self.cell(run[-1]))
        length = math.dist(state.origin, last)
        state.axis = ((last[0] - state.origin[0]) / length, (last[1] - state.origin[1]) / length)
        fleet.start_move(agv, self.cell(run[-1]))

    # -- progress ----------------------------------------------------------------------------------------------
    def _advance(self, agv: int) -> None:
        """The AGV's body has left the cell it was in: release it, count a task if it reached a goal."""
        self.order.arrived(agv)
        if self.order.progress[agv] in self.arrivals[agv]:
            self.tasks += 1
            self._show_goal(agv)

    def _release_passed(self, agv: int) -> None:
        state = self.agvs[agv]
        x, y, _ = self.fleet.pose(agv)
        along = (x - state.origin[0]) * state.axis[0] + (y - state.origin[1]) * state.axis[1]
        size = self.layout.cell_size
        # Cell j of the run counts as entered once the body has left cell j - 1 (the origin for j = 0); the last
        # cell only when the AGV stands in it, which is when a task there is done.
        while state.released < len(state.run) - 1 and along >= (state.released + 0.5) * size + self.clearance:
            state.released += 1
            self._advance(agv)

    def _finish(self, agv: int) -> None:
        state, fleet = self.agvs[agv], self.fleet
        x, y, _ = fleet.pose(agv)
        result = fleet.results[agv]
        centre = cell_centre(self.layout, self.cell(state.run[-1]))
        if result.timeout or math.dist((x, y), centre) > CENTRE_TOLERANCE:
            state.retries += 1
            self.retries += 1
            if state.retries > MAX_RETRIES:
                self.stalled = True
            elif fleet.cell(agv) == self.cell(state.run[-1]):
                fleet.start_move_to_centre(agv)
            else:
                fleet.start_move(agv, self.cell(state.run[-1]))
            return
        while state.released < len(state.run):
            state.released += 1
            self._advance(agv)
        state.run, state.pause_drawn, state.retries = [], False, 0

    def step(self) -> None:
        fleet = self.fleet
        for agv in range(self.n):
            self._start(agv)
        for agv, state in enumerate(self.agvs):
            if not self.order.done(agv):
                kind = ("moving" if fleet.busy(agv) and not state.turning else
                        "paused" if fleet.time < state.hold_until else "waiting")
                self.ticks[kind] += 1
        if not any(fleet.busy(i) or fleet.time < self.agvs[i].hold_until for i in range(self.n)):
            self.stalled = True  # nobody moving, nobody pausing, nobody allowed to move: a deadlock
            return
        done = fleet.tick()
        for agv, state in enumerate(self.agvs):
            if state.run and not state.turning:
                self._release_passed(agv)
        for agv in done:
            if self.agvs[agv].turning:
                self.agvs[agv].turning = False
            else:
                self._finish(agv)


def execute_plan(layout: Layout, run: FleetRun, config: PhysicsConfig | None = None, pause_probability: float = 0.0,
                 max_pause: float = 0.0, slow_agvs: int = 0, slow_factor: float = 1.0, seed: int = 0,
                 max_sim_seconds: float | None = None, pre_turn: bool = True,
                 on_fleet: Callable[[MujocoFleet], None] | None = None,
                 dynamic: DynamicConfig | None = None) -> dict:
    """Run the plan of `run` (made with ``keep_log=True``) on physical AGVs; see the module doc for the options.
    `config` applies to every AGV (its latency, odometry and floor-code settings included).

    `on_fleet` is called with the fleet before the first tick (a recorder or a video attaches its tick hook there).
    `dynamic` puts people and forklifts among the AGVs (`MujocoFleet`); their contacts are ``agv_mover_contacts``.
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
    fleet = MujocoFleet(layout, [divmod(int(c), layout.cols) for c in run.cells[0]],
                        [slow if i < slow_agvs else config for i in range(n)], seed=seed, dynamic=dynamic)
    execution = PlanExecution(layout, run, fleet, np.random.default_rng(seed), pause_probability, max_pause, pre_turn)
    if on_fleet is not None:
        on_fleet(fleet)
    limit = max_sim_seconds if max_sim_seconds is not None else 20.0 * len(run.cells) * DEFAULT_STEP_SECONDS
    worst_drift = [0.0] * n
    while not execution.finished and not execution.stalled and fleet.time < limit:
        execution.step()
        if config.dead_reckoning:
            worst_drift = [max(w, e) for w, e in zip(worst_drift, fleet.odometry_errors(), strict=True)]
    order = execution.order
    dt = config.steps_per_tick * config.timestep
    sim_seconds = fleet.time
    grid_seconds = (len(run.cells) - 1) * DEFAULT_STEP_SECONDS
    planned_tasks = sum(len(a) for a in execution.arrivals)
    tasks = execution.tasks
    return {
        "world": "mujoco",
        "agvs": n,
        "plan_steps": len(run.cells) - 1,
        "moves_planned": order.moves,
        "moves_executed": sum(order.progress),
        "tasks_planned": planned_tasks,
        "tasks_completed": tasks,
        "finished": execution.finished,
        "deadlock": execution.stalled or not execution.finished,
        "sim_seconds": sim_seconds,
        "grid_seconds": grid_seconds,
        "throughput_per_hour": 3600.0 * tasks / max(sim_seconds, dt),
        "grid_throughput_per_hour": 3600.0 * planned_tasks / grid_seconds,
        "throughput_vs_grid": (planned_tasks and (tasks / max(sim_seconds, dt)) / (planned_tasks / grid_seconds)),
        "agv_seconds": {kind: ticks * dt for kind, ticks in execution.ticks.items()},
        "seconds_per_move": execution.ticks["moving"] * dt / max(sum(order.progress), 1),
        "agv_agv_contacts": fleet.agv_contacts,
        "agv_shelf_contacts": fleet.shelf_contacts,
        **({"agv_mover_contacts": fleet.mover_contacts} if dynamic is not None else {}),
        "visit_order_kept": all(seen == order.order[c][:len(seen)] for c, seen in execution.entries.items()),
        "retries": execution.retries,
        "pauses": execution.pauses,
        "disturbances": {"pause_probability": pause_probability, "max_pause": max_pause, "slow_agvs": slow_agvs,
                         "slow_factor": slow_factor, "seed": seed, "actuator_latency": config.actuator_latency,
                         "latency_compensation": config.latency_compensation,
                         "localisation": config.localisation_mode,
                         "odometry": config.dead_reckoning,
                         "odometry_noise": config.odometry_noise if config.dead_reckoning else None,
                         "odometry_gyro": config.dead_reckoning and config.odometry_gyro,
                         "floor_codes": config.reads_floor_codes,
                         "map_ranging": config.map_ranging_on(world_default=True)},
        "floor_code_fixes": fleet.odometry_fixes(),
        "map_ranging_fixes": dict(zip(("axes", "rejected"), fleet.range_fixes(), strict=True)),
        "odometry_error_m": ({"worst": max(worst_drift), "mean_worst": float(np.mean(worst_drift)),
                              "final_mean": float(np.mean(fleet.odometry_errors()))}
                             if config.dead_reckoning else None),
        "pre_turn": pre_turn,
    }
