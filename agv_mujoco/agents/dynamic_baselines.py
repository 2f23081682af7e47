"""Classical planners among moving obstacles, the baselines every learned figure with people and forklifts stands
beside. Each senses the floor only with the LiDAR (the scan the observation was built from, `World.last_scan`)
and the four neighbour values (the env's action mask), knows its TRUE CELL (localisation) and the map's bounds, and
may WAIT (action 4).

What the scans show is split into two maps, per cell, kept by `protective_field.SensedFloor`: the **static** map
(cells the LiDAR has hit and never seen free) and the **moving** obstacles now (cells hit by the latest scan that an
earlier scan saw free).

- ``stop_wait``: the mapping planner on the static map under the protective field (`protective_field`, rule
  ``halt``, `STOP_RADIUS` cells): it halts while a moving obstacle is within the radius.
- ``directional_wait``: the same A* under the ``directional`` field: it waits instead of a move that would end
  within the radius of a moving obstacle, and may step away from one.
- ``replan``: the mapping planner replanned every step on the sensed occupancy: the latest reading of every cell
  in view (a person is an obstacle where they are now, and gone once they left), the last one elsewhere; waits
  when the next move is blocked or no path is known.
- ``reservations``: a velocity-obstacle style grid planner: each moving obstacle (a 4-connected blob of moving
  cells) gets a velocity from its centroid's displacement since the last scan, its cells are reserved along that
  velocity for `HORIZON` steps (space-time reservations), and a dynamic programme over (cell, time) with waits
  picks the move that reaches the cell closest to the goal (static-map distance) by the horizon without entering
  a reserved cell.
"""

from __future__ import annotations

import numpy as np

from agv_mujoco.agents.baselines import Baseline, _blocked, _downhill, _step
from agv_mujoco.agents.protective_field import FIELD_USES, STOP_RADIUS, FieldRule, ProtectiveField, SensedFloor
from agv_mujoco.maps.layout import WAIT
from agv_mujoco.maps.planning import UNREACHABLE, distance_field

HORIZON = 6
"""reservations: how many steps ahead the moving obstacles' cells are reserved."""
MATCH_RADIUS = 3.0
"""reservations: a blob is the same obstacle as the nearest one of the previous scan within this many cells."""


class _FloorBaseline(Baseline):
    """A baseline that keeps a `SensedFloor` from the env's scans (it needs an observation kind with a LiDAR)."""

    uses = FIELD_USES

    def __init__(self, mdp=None) -> None:
        super().__init__(mdp)
        if not self._config_senses_scan():
            raise ValueError(f"the {self.name} baseline reads the LiDAR: use an observation with a scan "
                             "(lidar, local or memory)")

    def _config_senses_scan(self) -> bool:
        return self.mdp["observation"] != "paper"

    def start_episode(self, env) -> None:
        super().start_episode(env)
        self.floor = SensedFloor(env.layout.shape)

    def _plan(self, known: np.ndarray, action_mask: np.ndarray | None) -> int:
        """Down the distance field of `known`; WAIT when the goal is unreachable on it or the move is blocked."""
        cell, goal = self.cell, self.env.layout.goal
        dist = distance_field(known & ~_at(known.shape, goal), goal)
        if dist[cell] == UNREACHABLE:
            return WAIT
        action = _downhill(dist, cell, _blocked(action_mask))
        nxt = _step(cell, action)
        if _blocked(action_mask)[action] or not _inside(known.shape, nxt) or dist[nxt] >= dist[cell]:
            return WAIT
        return action


class StopWaitBaseline(_FloorBaseline):
    """A* on the sensed static map under the ``halt`` protective field; the field's floor is the one it plans on."""

    name = "stop_wait"
    rule: FieldRule = "halt"

    def start_episode(self, env) -> None:
        super().start_episode(env)
        self.field = ProtectiveField(self.rule, STOP_RADIUS)
        self.field.start_episode(env)
        self.floor = self.field.floor

    def act(self, obs, mode="greedy", rng=None, tau=None, action_mask=None) -> int:
        self.field.sense(self.env)
        return self.field.guard(self.cell, self._plan(self.floor.static, action_mask))


class DirectionalWaitBaseline(StopWaitBaseline):
    """A* on the sensed static map under the ``directional`` protective field: only a move that ends within the
    radius of a sensed moving obstacle becomes a wait."""

    name = "directional_wait"
    rule: FieldRule = "directional"


class ReplanBaseline(_FloorBaseline):
    name = "replan"

    def act(self, obs, mode="greedy", rng=None, tau=None, action_mask=None) -> int:
        self.floor.update(self.env)
        return self._plan(self.floor.occupied, action_mask)


class ReservationBaseline(_FloorBaseline):
    name = "reservations"

    def start_episode(self, env) -> None:
        super().start_episode(env)
        self._previous: list[np.ndarray] = []

    def act(self, obs, mode="greedy", rng=None, tau=None, action_mask=None) -> int:
        self.floor.update(self.env)
        floor, cell, goal = self.floor, self.cell, self.env.layout.goal
        static = floor.static & ~_at(floor.shape, goal)
        dist = distance_field(static, goal)
        blobs = _blobs(floor.moving)
        reserved = self._reservations(blobs, floor.shape)
        self._previous = [b.mean(axis=0) for b in blobs]
        action = _space_time_choice(static, dist, reserved, cell, goal)
        if action != WAIT and _blocked(action_mask)[action]:
            return WAIT
        return action

    def _reservations(self, blobs: list[np.ndarray], shape: tuple[int, int]) -> np.ndarray:
        """(HORIZON + 1, rows, cols): cells each moving obstacle is predicted to cover t steps from now (t = 0: now),
        each blob moved along its velocity (centroid displacement since the previous scan, 0 when new)."""
        out = np.zeros((HORIZON + 1, *shape), dtype=bool)
        for blob in blobs:
            centre = blob.mean(axis=0)
            velocity = np.zeros(2)
            if self._previous:
                gaps = [np.hypot(*(centre - p)) for p in self._previous]
                k = int(np.argmin(gaps))
                if gaps[k] <= MATCH_RADIUS:
                    velocity = centre - self._previous[k]
            for t in range(HORIZON + 1):
                for shift in {tuple(np.round(velocity * s).astype(int)) for s in (t - 0.5, t, t + 0.5) if s >= 0}:
                    cells = blob + np.array(shift)
                    ok = (cells[:, 0] >= 0) & (cells[:, 0] < shape[0]) & (cells[:, 1] >= 0) & (cells[:, 1] < shape[1])
                    out[t, cells[ok, 0], cells[ok, 1]] = True
        return out


def _space_time_choice(static: np.ndarray, dist: np.ndarray, reserved: np.ndarray, cell, goal) -> int:
    """The first action (0-3 or WAIT) of the best plan over (cell, time) up to the horizon: each step moves to a
    neighbour or waits, never into a static obstacle or a cell reserved at that time; the cost is the steps taken
    plus the static distance left at the horizon (the goal ends the plan)."""
    horizon = reserved.shape[0] - 1
    big = float(static.size * 4)
    value = np.where(dist == UNREACHABLE, big, dist).astype(float)
    value[static] = np.inf
    for t in range(horizon, 0, -1):
        ok = ~static & ~reserved[t]
        nxt = np.where(ok, value, np.inf)
        best = nxt.copy()  # waiting
        best[1:, :] = np.minimum(best[1:, :], nxt[:-1, :])
        best[:-1, :] = np.minimum(best[:-1, :], nxt[1:, :])
        best[:, 1:] = np.minimum(best[:, 1:], nxt[:, :-1])
        best[:, :-1] = np.minimum(best[:, :-1], nxt[:, 1:])
        value = best + 1.0
        value[goal] = 0.0
    # value now holds, per cell, the cost of being there at t = 1; pick among the moves from `cell` at t = 0.
    options = [(value[cell] if not reserved[1][cell] else np.inf, WAIT)]
    for action in range(4):
        nxt = _step(cell, action)
        if _inside(static.shape, nxt) and not static[nxt] and not reserved[1][nxt]:
            options.append((0.0 if nxt == goal else value[nxt], action))
    cost, action = min(options, key=lambda o: (o[0], o[1] == WAIT, o[1]))
    return action if np.isfinite(cost) else WAIT


def _blobs(mask: np.ndarray) -> list[np.ndarray]:
    """4-connected components of `mask`, each as an (n, 2) array of cells."""
    seen = np.zeros_like(mask)
    out = []
    for start in zip(*np.nonzero(mask), strict=True):
        if seen[start]:
            continue
        stack, cells = [start], []
        seen[start] = True
        while stack:
            r, c = stack.pop()
            cells.append((r, c))
            for nr, nc in ((r - 1, c), (r + 1, c), (r, c - 1), (r, c + 1)):
                if 0 <= nr < mask.shape[0] and 0 <= nc < mask.shape[1] and mask[nr, nc] and not seen[nr, nc]:
                    seen[nr, nc] = True
                    stack.append((nr, nc))
        out.append(np.array(cells))
    return out


def _at(shape: tuple[int, int], cell) -> np.ndarray:
    out = np.zeros(shape, dtype=bool)
    out[cell] = True
    return out


def _inside(shape: tuple[int, int], cell) -> bool:
    return 0 <= cell[0] < shape[0] and 0 <= cell[1] < shape[1]
