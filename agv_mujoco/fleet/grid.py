"""`FleetGrid`: N AGVs on one layout, moving simultaneously, vectorised in NumPy so hundreds step fast.

The state is three integer arrays (cell, goal, previous cell per AGV, cells as flat indices row * cols + col); a step
resolves the joint action with `agv_mujoco.fleet.conflicts`, hands a new goal from the AGV's task stream to every AGV
that arrived, and updates `FleetMetrics`.  What each AGV senses is the single-AGV MDP's view (Eq. 2): the four
neighbour values, where another AGV reads as an obstacle (-1) and the AGV's own goal as 1.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from agv_mujoco.envs import mdp
from agv_mujoco.fleet.conflicts import N_FLEET_ACTIONS, WAIT, Resolution, resolve_moves
from agv_mujoco.fleet.distances import DistanceTable
from agv_mujoco.fleet.metrics import FleetMetrics
from agv_mujoco.fleet.obstacles import FleetTraffic
from agv_mujoco.fleet.rewards import fleet_rewards
from agv_mujoco.fleet.tasks import GoalSequences, TaskKind, TaskStreams, check_given_tasks
from agv_mujoco.maps.dynamic import DynamicConfig
from agv_mujoco.maps.layout import Layout

DEFAULT_STEP_SECONDS = 1.43
"""Nominal duration of one grid step: one 1 m cell move of the physical AGV on its braking profile (1.2 m/s top
speed, 2 m/s^2), the same move `agv_mujoco.worlds.mujoco` executes.  Used only to state throughput per hour."""


@dataclass(frozen=True)
class FleetStep:
    """What one fleet step did: the conflict resolution, who arrived, and each AGV's reward (Eq. 3)."""

    resolution: Resolution
    arrived: np.ndarray
    rewards: np.ndarray


class FleetGrid:
    """N AGVs on `layout` with lifelong task streams.

    Args:
        layout: the map (its own start and goal are ignored; the task streams place the AGVs).
        n: number of AGVs.
        tasks: "shelves" or "uniform" (`agv_mujoco.fleet.tasks`), or the given tasks of a benchmark or a task file
            (`GoalSequences`, which place the AGVs and give their goals; `n` must match).
        seed: seeds the starts and every AGV's goals (not used by given tasks).
        allow_rotations: let closed rotations through (off: a physical fleet cannot execute them).
        deadlock_window: steps without progress that count as a deadlock (default rows + cols).
        mdp_config: the per-AGV MDP's reward settings.
        dynamic: people and forklifts in the aisles (`fleet.obstacles`): the cells they cover are not free, the
            AGVs sense them as obstacles, and the report counts their contacts and near misses.
    """

    def __init__(self, layout: Layout, n: int, tasks: TaskKind | GoalSequences = "shelves", seed: int = 0,
                 allow_rotations: bool = False, deadlock_window: int | None = None,
                 mdp_config: mdp.MDPConfig | None = None, dynamic: DynamicConfig | None = None) -> None:
        self.layout = layout
        self.rows, self.cols = layout.shape
        self.free = (~layout.obstacles).ravel()
        self.allow_rotations = allow_rotations
        self.config = mdp_config or mdp.MDPConfig()
        if isinstance(tasks, GoalSequences):
            if tasks.n != n:
                raise ValueError(f"the given tasks are for {tasks.n} AGVs, not {n}")
            check_given_tasks(layout, tasks)
            self.streams: TaskStreams | GoalSequences = tasks
        else:
            self.streams = TaskStreams(layout, n, tasks, seed)
        self.n = n
        self.distances = DistanceTable(layout)
        self.window = deadlock_window if deadlock_window is not None else self.rows + self.cols
        if self.window < 1:
            raise ValueError(f"the deadlock window must be at least 1 step, got {self.window}")
        self.cells = self.streams.starts.copy()
        self.obstacles = FleetTraffic(layout, dynamic, seed, self.cells) if dynamic is not None else None
        self._pin_goals()
        self._ids = np.arange(n)
        self.metrics = FleetMetrics(n, self.window)
        self.metrics.start_tasks(self._ids, self.goal_distances())
        # Sensing reads a padded value map: an obstacle ring around the map needs no bounds checks.
        width = self.cols + 2
        self._padded_free = np.pad(~layout.obstacles, 1, constant_values=False).ravel()
        self._neighbour_offsets = np.array([-width, width, -1, 1], dtype=np.int64)
        # Lookups instead of divmod on every step: flat cell -> (row, col), flat cell -> padded flat cell.
        flat = np.arange(self.rows * self.cols)
        self._rc = np.stack(np.divmod(flat, self.cols), axis=-1)
        self._pad_index = (self._rc[:, 0] + 1) * width + self._rc[:, 1] + 1

    @property
    def goals(self) -> np.ndarray:
        """(N,) flat goal cell of every AGV (a live view of the task streams)."""
        return self.streams.goals

    def goal_distances_at(self, cells: np.ndarray) -> np.ndarray:
        """(N, k) moves from `cells[i, j]` (flat cells) to AGV i's current goal, -1 where unreachable: what PIBT
        and the fleet observation read around each AGV."""
        return self.distances.lookup(self._goal_rows[:, None], cells)

    def _pin_goals(self) -> None:
        """Pin every AGV's current goal field (`DistanceTable.pin`); `_goal_rows[i]` is AGV i's."""
        self.distances.reserve(self.n)
        self._goal_rows = np.array([self.distances.pin(g) for g in self.goals.tolist()], dtype=np.int64)

    @property
    def t(self) -> int:
        return self.metrics.steps

    def place(self, cells: np.ndarray, goals: np.ndarray) -> None:
        """Put the AGVs on `cells` with current `goals` (flat indices), e.g. to set up a scenario; the task streams
        carry on from there."""
        cells, goals = np.asarray(cells, dtype=np.int64), np.asarray(goals, dtype=np.int64)
        if len(set(cells.tolist())) != self.n or not self.free[cells].all() or not self.free[goals].all():
            raise ValueError("AGVs need distinct free cells and free goals")
        self.cells = cells.copy()
        for goal in self.goals.tolist():
            self.distances.unpin(goal)
        self.streams.goals[:] = goals
        self._pin_goals()
        self.metrics.start_tasks(self._ids, self.goal_distances())

    def goal_distances(self) -> np.ndarray:
        """(N,) moves from every AGV's cell to its current goal."""
        return self.distances.lookup(self._goal_rows, self.cells)

    def rc(self, flat: np.ndarray) -> np.ndarray:
        """Flat cell indices -> (N, 2) row/column array."""
        return self._rc[flat]

    # -- sensing -------------------------------------------------------------------------------------------------
    def sense(self) -> np.ndarray:
        """(N, 4) neighbour values in action order (up, down, left, right): -1 shelf, wall or another AGV, 1 the
        AGV's own goal, 0 free."""
        open_cells = self._padded_free.copy()
        if self.obstacles is not None:
            open_cells[self._pad_index[self.obstacles.occupied]] = False
        here = self._pad_index[self.cells]
        open_cells[here] = False
        around = here[:, None] + self._neighbour_offsets
        is_open = open_cells[around]
        values = is_open.astype(np.int8) - 1
        values += is_open & (around == self._pad_index[self.goals][:, None])
        return values

    def action_masks(self) -> np.ndarray:
        """(N, 5) int8, 1 = allowed: the fleet actions each AGV may take, the moves it does not sense as blocked
        (`sense`: no shelf, wall or other AGV there, `agv_mujoco.envs.mdp.action_mask`) and wait, always."""
        masks = np.ones((self.n, N_FLEET_ACTIONS), dtype=np.int8)
        masks[:, :WAIT] = mdp.action_mask(self.sense().T)
        return masks

    def observations(self) -> np.ndarray:
        """(N, 6) float32: Eq. 2 for every AGV (sign of the goal offset in world axes, then the sensed values)."""
        cell, goal = self.rc(self.cells), self.rc(self.goals)
        obs = np.empty((self.n, mdp.OBS_DIM), dtype=np.float32)
        obs[:, 0] = np.sign(cell[:, 1] - goal[:, 1])
        obs[:, 1] = np.sign(goal[:, 0] - cell[:, 0])  # y grows upwards, against the row
        obs[:, 2:] = self.sense()
        return obs

    # -- stepping ------------------------------------------------------------------------------------------------
    def step(self, actions: np.ndarray) -> FleetStep:
        """Move every AGV at once (actions 0..3 as in the MDP, 4 wait); arrivals get their next goal."""
        actions = np.asarray(actions, dtype=np.int64)
        if actions.shape != (self.n,):
            raise ValueError(f"expected {self.n} actions, got shape {actions.shape}")
        if ((actions < 0) | (actions > 4)).any():
            raise ValueError("fleet actions are 0..4 (up, down, left, right, wait)")
        previous = self.cells
        free = self.free
        if self.obstacles is not None:  # a cell an obstacle covers is not free, unless an AGV stands in it
            free = free & ~self.obstacles.occupied
            free[previous] = self.free[previous]
        resolution = resolve_moves(previous, actions, free, self.cols, self.allow_rotations)
        self.cells = resolution.cells
        if self.obstacles is not None:
            self.obstacles.step(previous, self.cells)
        goals = self.goals.copy()
        arrived = self.cells == goals
        blocked = resolution.bumped | resolution.conflicts
        rewards = fleet_rewards(self.rc(previous), self.rc(self.cells), self.rc(goals), blocked, self.t + 1,
                                self.rows, self.cols, self.config)
        self.metrics.update(resolution, arrived, self.goal_distances())
        done = np.flatnonzero(arrived)
        for agv in done.tolist():
            self.distances.unpin(int(goals[agv]))
            self._goal_rows[agv] = self.distances.pin(self.streams.advance(agv))
        if len(done):
            self.metrics.start_tasks(done, self.distances.lookup(self._goal_rows[done], self.cells[done]))
        return FleetStep(resolution, arrived, rewards)

    def report(self, step_seconds: float = DEFAULT_STEP_SECONDS) -> dict:
        report = self.metrics.report(step_seconds)
        if self.obstacles is not None:
            report["dynamic"] = self.obstacles.report()
        return report
