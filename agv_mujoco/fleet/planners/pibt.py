"""PIBT, Priority Inheritance with Backtracking (Okumura et al., IJCAI 2019; AIJ 2022), for lifelong tasks.

Each step, AGVs choose their next cell in priority order; an AGV's priority grows by one every step until it reaches
its goal and drops back to its fixed random tie-breaker (below 1) when it is handed the next one, so every AGV
eventually becomes the most urgent.  An AGV takes the best free neighbour by distance to its goal (ties broken at
random); if that cell holds an AGV that has not chosen yet, that AGV inherits the priority and must move out first,
recursively; if it cannot, the parent tries its next candidate (backtracking), and an AGV with no candidate stays.

One change to the published algorithm, so that every plan can run on a physical fleet: an AGV never takes the cell of
an AGV that is still deciding further up its own chain of inherited priority.  That is the published swap rule
(never the parent's cell) extended to every ancestor, and it rules out closed rotations, which a physical fleet
cannot execute (`agv_mujoco.fleet.conflicts`).  Following, an AGV moving into a cell that is being vacated, stays.
On a fleet that executes rotations (POGEMA's rule, ``FleetGrid(allow_rotations=True)``) only the published rule
applies.

`PIBTStep` is one step of it on any configuration, which `agv_mujoco.fleet.planners.windowed` rolls forward to
plan a window.
"""

from __future__ import annotations

import numpy as np

from agv_mujoco.fleet.grid import FleetGrid
from agv_mujoco.fleet.planners.base import Planner, action_between, move_table


class PIBTStep:
    """One PIBT step: from `cells` (flat, distinct) and each AGV's distance row to its goal, the next cells."""

    def __init__(self, moves: list[list[int]], allow_rotations: bool) -> None:
        self.moves = moves
        self.allow_rotations = allow_rotations

    def __call__(self, cells: list[int], rows: list[list[int]], priority: list[float],
                 noise: list[float], blocked: set[int] | frozenset[int] = frozenset()) -> list[int]:
        """`noise`: 5 random numbers in [0, 1) per AGV, the tie-breaks among equally close candidates; `blocked`:
        cells no AGV may take (sensed people and forklifts, `fleet.obstacles`), though one may keep its own."""
        self._blocked = blocked
        n = len(cells)
        self._cells, self._rows, self._noise = cells, rows, noise
        self._occupant = {cell: i for i, cell in enumerate(cells)}
        self._next = [-1] * n
        self._reserved: dict[int, int] = {}
        self._deciding = [False] * n
        for agv in sorted(range(n), key=priority.__getitem__, reverse=True):
            if self._next[agv] < 0:
                self._choose(agv, -1)
        return self._next

    def _choose(self, agv: int, parent: int) -> bool:
        """Pick AGV `agv`'s next cell, pushing undecided AGVs out of the way; False if it had to stay."""
        here = self._cells[agv]
        dist = self._rows[agv]
        noise = self._noise
        base = 5 * agv
        candidates = sorted((dist[v] + noise[base + k], v) for k, v in enumerate((here, *self.moves[here])))
        reserved, occupant, deciding = self._reserved, self._occupant, self._deciding
        parent_cell = self._cells[parent] if parent >= 0 else -1
        strict = not self.allow_rotations
        deciding[agv] = True
        for _, v in candidates:
            if v in reserved or v == parent_cell or (v in self._blocked and v != here):
                continue
            other = occupant.get(v, -1)
            if strict and other >= 0 and other != agv and deciding[other]:
                continue  # an ancestor's cell: taking it would close a rotation
            reserved[v] = agv
            self._next[agv] = v
            if other >= 0 and other != agv and self._next[other] < 0 and not self._choose(other, agv):
                continue
            deciding[agv] = False
            return True
        reserved[here] = agv
        self._next[agv] = here
        deciding[agv] = False
        return False


class PIBTPlanner(Planner):
    name = "pibt"

    def reset(self, fleet: FleetGrid, seed: int) -> None:
        self._rng = np.random.default_rng(seed)
        self._step = PIBTStep([[cell for _, cell in moves] for moves in move_table(fleet.layout)],
                              fleet.allow_rotations)
        self._tie = self._rng.random(fleet.n).tolist()
        self._priority = list(self._tie)
        self._last_goals = fleet.goals.tolist()

    def plan(self, fleet: FleetGrid) -> np.ndarray:
        cells = fleet.cells.tolist()
        goals = fleet.goals.tolist()
        n = len(cells)
        for i in range(n):
            if goals[i] != self._last_goals[i]:
                self._priority[i] = self._tie[i]
            else:
                self._priority[i] += 1.0
        self._last_goals = goals
        rows = [fleet.distances.row(g) for g in goals]
        blocked = set(fleet.obstacles.blocked_horizon(fleet.cells)) if fleet.obstacles is not None else frozenset()
        nxt = self._step(cells, rows, self._priority, self._rng.random(5 * n).tolist(), blocked)
        cols = fleet.cols
        return np.array([action_between(cells[i], nxt[i], cols) for i in range(n)], dtype=np.int64)
