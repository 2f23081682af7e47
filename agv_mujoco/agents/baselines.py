"""Baselines every generalisation figure stands beside, acting through the same `act` call as a trained policy.

- ``random``: a uniform random action; the observation only.
- ``untrained``: an untrained Q-network with loop memory (`evaluation.LoopMemory`, which uses the AGV'S OWN CELL,
  `World.cell`: the grid's cell, the physical AGV's estimate); it is a `Policy` with fresh weights, evaluated with
  ``loop_memory=True`` (`untrained_policy`).
- ``bug2``: Bug2 (Lumelsky and Stepanov 1987) on the grid: follow the start-goal line (the m-line); on a blocked
  move follow the obstacle with the left hand on it until the m-line is met again closer to the goal.  Memoryless
  apart from the hit point; uses the blocked moves the AGV senses (the env's action mask, what the observation's
  four neighbour values show) and the AGV'S OWN CELL (localisation).
- ``mapping``: A* on the cells the LiDAR has shown so far, unknown cells taken as free, replanned every step (what
  D* Lite computes incrementally); uses the observation's local window, the AGV'S OWN CELL and the map's bounds.
- ``astar``: the shortest path on the FULL MAP: the optimum, which no sensor gives.
- ``stop_wait``, ``directional_wait``, ``replan``, ``reservations``: planners among moving obstacles
  (`agents.dynamic_baselines`; the first two are A* under the protective field), which may wait a step;
  ``oracle`` (`agents.dynamic_oracle`), the optimum among them, knows the FULL MAP and the obstacles' FUTURE, and
  ``oracle_seen`` the FULL MAP and the FUTURE of the bodies its LiDAR has seen.

A baseline is told about each episode by `start_episode(env)`; what it reads from the env beyond the observation
is listed in `uses`, so a table can name it (the project's rule: a heuristic that uses information the observation
lacks is named wherever a figure depends on it).  `agents.baseline_registry` makes any of them by name.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import TYPE_CHECKING

import numpy as np

from agv_mujoco.envs.mdp import GOAL_DIMS, OBS_DIM, MDPConfig
from agv_mujoco.maps.planning import ACTION_DELTAS, UNREACHABLE, distance_field
from agv_mujoco.maps.scan import WINDOW_OBSTACLE

if TYPE_CHECKING:
    from agv_mujoco.envs.agv_env import AGVEnv

Cell = tuple[int, int]

LEFT_OF = {0: 2, 2: 1, 1: 3, 3: 0}
"""The action a quarter turn counter-clockwise of each action (up -> left -> down -> right -> up)."""
RIGHT_OF = {v: k for k, v in LEFT_OF.items()}


def _blocked(action_mask: np.ndarray | None) -> np.ndarray:
    """True where a move is refused: the complement of the env's action mask (``info["action_mask"]``)."""
    if action_mask is None:
        raise ValueError("this baseline steers round what the AGV senses: pass the env's info['action_mask']")
    return ~np.asarray(action_mask, dtype=bool)


def _step(cell: Cell, action: int) -> Cell:
    dr, dc = ACTION_DELTAS[action]
    return cell[0] + dr, cell[1] + dc


def _action_to(cell: Cell, nxt: Cell) -> int:
    return ACTION_DELTAS.index((nxt[0] - cell[0], nxt[1] - cell[1]))


class Baseline(ABC):
    """A planner that acts like a `Policy`: `act(obs, mode, rng, tau, action_mask)`; `mode` and `tau` are ignored
    (every baseline here is deterministic except `random`), `action_mask` is the env's ``info["action_mask"]``."""

    name = "baseline"
    uses = "the observation only"
    """What it reads from the env beyond the observation (`agents.baseline_registry.BASELINE_USES`)."""
    tau: float | None = None

    def __init__(self, mdp: MDPConfig | None = None) -> None:
        self.mdp = (mdp or MDPConfig()).to_dict()
        self.env: AGVEnv | None = None

    def start_episode(self, env: AGVEnv) -> None:
        """Called after each reset, before the first action."""
        self.env = env

    @property
    def cell(self) -> Cell:
        return self.env.world.cell

    @abstractmethod
    def act(self, obs: np.ndarray, mode: str = "greedy", rng: np.random.Generator | None = None,
            tau: float | None = None, action_mask: np.ndarray | None = None) -> int:
        """The next action for `obs` (and the moves `action_mask` allows)."""


class RandomBaseline(Baseline):
    name = "random"

    def act(self, obs, mode="greedy", rng=None, tau=None, action_mask=None) -> int:
        return int(rng.integers(4))


class AStarBaseline(Baseline):
    """Steps down the distance field of the full map: a shortest path, the optimum of every path-ratio figure."""

    name = "astar"
    uses = "the full map"

    def start_episode(self, env: AGVEnv) -> None:
        super().start_episode(env)
        self._dist = distance_field(env.layout.obstacles, env.layout.goal)

    def act(self, obs, mode="greedy", rng=None, tau=None, action_mask=None) -> int:
        return _downhill(self._dist, self.cell, _blocked(action_mask))


def _downhill(dist: np.ndarray, cell: Cell, blocked: np.ndarray) -> int:
    """The first action (in action order) to a reachable neighbour with the smallest distance to the goal."""
    rows, cols = dist.shape
    best, best_d = 0, None
    for action in range(4):
        r, c = _step(cell, action)
        if blocked[action] or not (0 <= r < rows and 0 <= c < cols) or dist[r, c] == UNREACHABLE:
            continue
        if best_d is None or dist[r, c] < best_d:
            best, best_d = action, dist[r, c]
    return best


class MappingBaseline(Baseline):
    """A* on what the LiDAR has shown, unknown as free, replanned every step: on a static map this is exactly the
    path D* Lite follows (it only computes it incrementally).  Needs the "local" or "memory" observation (its
    window; in the "memory" one the window is already remembered, which the planner does itself anyway)."""

    name = "mapping"
    uses = "the AGV's own cell (localisation) and the map's bounds"

    def __init__(self, mdp: MDPConfig | None = None) -> None:
        config = mdp or MDPConfig(observation="local")
        if config.observation not in ("local", "memory"):
            raise ValueError("the mapping baseline reads the local window: use observation='local' or 'memory'")
        super().__init__(config)
        self._size = config.local_size

    def start_episode(self, env: AGVEnv) -> None:
        super().start_episode(env)
        self.known = np.zeros(env.layout.shape, dtype=bool)

    def act(self, obs, mode="greedy", rng=None, tau=None, action_mask=None) -> int:
        cell, k = self.cell, self._size
        window = obs[OBS_DIM + GOAL_DIMS : OBS_DIM + GOAL_DIMS + k * k].reshape(k, k)
        rows, cols = np.nonzero(window == WINDOW_OBSTACLE)
        rows, cols = rows + cell[0] - k // 2, cols + cell[1] - k // 2
        inside = (rows >= 0) & (rows < self.known.shape[0]) & (cols >= 0) & (cols < self.known.shape[1])
        self.known[rows[inside], cols[inside]] = True
        return _downhill(distance_field(self.known, self.env.layout.goal), cell, _blocked(action_mask))


class Bug2Baseline(Baseline):
    """Bug2 on the 4-connected grid.  The m-line is the 4-connected digital line from start to goal, which a
    4-connected path cannot cross without stepping on it, so the leave test "on the m-line, closer to the goal than
    the hit point, and the next m-line cell is free" is never skipped."""

    name = "bug2"
    uses = "the AGV's own cell (localisation)"

    def start_episode(self, env: AGVEnv) -> None:
        super().start_episode(env)
        self.line = m_line(env.layout.start, env.layout.goal)
        self.index = {cell: i for i, cell in enumerate(self.line)}
        self.following = False
        self.heading = 0
        self.hit_index = -1

    def act(self, obs, mode="greedy", rng=None, tau=None, action_mask=None) -> int:
        blocked, cell = _blocked(action_mask), self.cell
        i = self.index.get(cell)
        if i is not None and i + 1 < len(self.line) and (not self.following or i > self.hit_index):
            along = _action_to(cell, self.line[i + 1])
            if not blocked[along]:
                self.following = False
                return along
            # A hit (or, while following, the m-line met closer to the goal but blocked: leave and hit at once):
            # turn so that this obstacle is on the left hand, then follow it.
            self.following, self.hit_index, self.heading = True, i, RIGHT_OF[along]
        elif not self.following:  # off the m-line without a hit (a physical move that ended elsewhere)
            self.following, self.hit_index = True, -1
        for action in (LEFT_OF[self.heading], self.heading, RIGHT_OF[self.heading], LEFT_OF[LEFT_OF[self.heading]]):
            if not blocked[action]:
                self.heading = action
                return action
        return self.heading


def m_line(start: Cell, goal: Cell) -> list[Cell]:
    """The 4-connected cells the straight segment from start to goal passes through, in order (ties at a corner
    step along rows first)."""
    (r0, c0), (r1, c1) = start, goal
    dr, dc = r1 - r0, c1 - c0
    sr, sc = int(np.sign(dr)), int(np.sign(dc))
    cells, r, c = [start], r0, c0
    n_r, n_c = abs(dr), abs(dc)
    i = j = 0
    while (i, j) != (n_r, n_c):
        # Next boundary crossing along each axis, as a fraction of the segment: (k + 1/2) / n.
        t_r = (i + 0.5) / n_r if i < n_r else np.inf
        t_c = (j + 0.5) / n_c if j < n_c else np.inf
        if t_r <= t_c:
            r, i = r + sr, i + 1
        else:
            c, j = c + sc, j + 1
        cells.append((r, c))
    return cells
