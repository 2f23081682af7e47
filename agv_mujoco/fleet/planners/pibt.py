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

A second change, for lifelong fleets: an AGV that has gone `STALL_STEPS` steps without getting closer to its goal
than before on its task (the fleet's own count, `FleetMetrics.since_progress`) is *stuck*, and outranks every AGV
that is not, the longest stuck first, until it gets closer again.  Ranking by task age alone lets an AGV starve
behind older ones for as long as they keep coming (at 192 AGVs on POGEMA's warehouse plain PIBT had 723 deadlock
spells in 128 runs); the most urgent AGV in PIBT always moves to its best candidate when every pair of neighbouring
cells lies on a cycle (Okumura et al.), so a stuck AGV that becomes the most urgent gets closer on its next step.  A
guided planner ranks a stuck AGV's candidates by their true distance, not by their guidance cost
(`agv_mujoco.fleet.planners.guided`), so the guidance cannot hold it on a detour.  What the rule does not free is a
head-on in a dead end (the AGV that would have to back out may be the less stuck one): PIBT with the swap operation
(Okumura, LaCAM*) would; the warehouses measured here have no dead-end aisle.

`PIBTStep` is one step of it on any configuration, which `agv_mujoco.fleet.planners.windowed` rolls forward to
plan a window.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from agv_mujoco.fleet.grid import FleetGrid
from agv_mujoco.fleet.planners.base import Planner, actions_between, neighbour_cells

CANDIDATES = 5
"""A cell and its four neighbours: the most an AGV can choose from."""
STALL_STEPS = 32
"""Steps without getting closer to its goal after which an AGV is stuck and outranks the others; well under the
deadlock window of the maps it runs on here (rows + cols: 50 on warehouse-20x30, 79 on wfi_warehouse).  Chosen on
POGEMA's warehouse at 192 AGVs (128 seeds): 16, 32 and 48 all left no deadlock spell; 16 lost 1-3 % of 32's
throughput, 48 gained up to 1 %, closer to the window."""
STUCK = 1e9
"""Added to a stuck AGV's priority: above any task age a run reaches."""


def candidate_table(moves: list[list[int]]) -> np.ndarray:
    """(cells, 5) flat cells: each cell itself, then its free neighbours (`neighbour_cells`), then -1."""
    table = np.full((len(moves), CANDIDATES), -1, dtype=np.int64)
    table[:, 0] = np.arange(len(moves))
    for cell, options in enumerate(moves):
        table[cell, 1:1 + len(options)] = options
    return table


class PIBTStep:
    """One PIBT step: from `cells` (flat, distinct) and each AGV's distances to its goal, the next cells.

    What is the same for every AGV is done for all at once: the candidates' distances (one lookup), their order
    (one lexsort); only the choices, which depend on each other, run one AGV after another, with an explicit stack
    instead of recursion (a push travels down a whole aisle of AGVs, past Python's recursion limit with thousands).
    """

    def __init__(self, table: np.ndarray, allow_rotations: bool) -> None:
        self.table = table
        self.allow_rotations = allow_rotations

    def __call__(self, cells: np.ndarray, distances: Callable[[np.ndarray], np.ndarray], priority: list[float],
                 noise: np.ndarray, blocked: set[int] | frozenset[int] = frozenset()) -> list[int]:
        """`distances(c)`: (N, 5) moves from cells `c[i, k]` to AGV i's goal; `noise`: (N, 5) random numbers in
        [0, 1), the tie-breaks among equally close candidates (the k-th for the k-th candidate of the table);
        `blocked`: cells no AGV may take (sensed people and forklifts, `fleet.obstacles`), though one may keep its
        own.  Returns every AGV's next cell."""
        cells = np.asarray(cells, dtype=np.int64)
        candidates = self.table[cells]
        valid = candidates >= 0
        keys = np.where(valid, distances(np.where(valid, candidates, cells[:, None])) + noise, np.inf)
        order = np.lexsort((candidates, keys), axis=-1)  # by distance plus noise, then by cell
        self._options = np.take_along_axis(candidates, order, axis=-1).tolist()
        self._counts = valid.sum(axis=1).tolist()
        n = len(cells)
        self._cells = cells.tolist()
        self._blocked = blocked
        size = len(self.table)
        self._occupant = [-1] * size
        for agv, cell in enumerate(self._cells):
            self._occupant[cell] = agv
        self._reserved = bytearray(size)
        self._next = [-1] * n
        self._tried = [0] * n
        self._parent = [-1] * n
        self._deciding = [False] * n
        for agv in sorted(range(n), key=priority.__getitem__, reverse=True):
            if self._next[agv] < 0:
                self._decide(agv)
        return self._next

    def _decide(self, root: int) -> None:
        """PIBT's choice for `root` and, recursively, for every AGV it pushes out of the way.

        An AGV takes its best candidate that is not reserved, not its parent's cell, not blocked and (without
        rotations) not the cell of an AGV still deciding above it; if an undecided AGV stands there, that AGV
        decides next with this one as parent.  When a pushed AGV fails, its parent tries its next candidate; an
        AGV out of candidates stays, and its parent carries on; one that succeeds ends the whole chain."""
        cells, options, counts, tried = self._cells, self._options, self._counts, self._tried
        reserved, occupant, deciding, nxt, parents = (self._reserved, self._occupant, self._deciding, self._next,
                                                      self._parent)
        blocked, strict = self._blocked, not self.allow_rotations
        stack = [root]
        deciding[root] = True
        succeeded = False
        while stack:
            agv = stack[-1]
            if succeeded:
                deciding[agv] = False
                stack.pop()
                continue
            here, parent = cells[agv], parents[agv]
            parent_cell = cells[parent] if parent >= 0 else -1
            pushed = False
            k = tried[agv]
            while k < counts[agv]:
                v = options[agv][k]
                k += 1
                if reserved[v] or v == parent_cell or (v in blocked and v != here):
                    continue
                other = occupant[v]
                if strict and other >= 0 and other != agv and deciding[other]:
                    continue  # an ancestor's cell: taking it would close a rotation
                reserved[v] = 1
                nxt[agv] = v
                if other >= 0 and other != agv and nxt[other] < 0:
                    tried[agv] = k
                    parents[other] = agv
                    deciding[other] = True
                    stack.append(other)
                    pushed = True
                else:
                    succeeded = True
                break
            if pushed:
                continue
            if not succeeded:  # out of candidates: stay, and let the parent try its next one
                reserved[here] = 1
                nxt[agv] = here
            deciding[agv] = False
            stack.pop()


class PIBTPlanner(Planner):
    name = "pibt"

    def __init__(self, stall_steps: int = STALL_STEPS) -> None:
        if stall_steps < 1:
            raise ValueError(f"stall_steps must be at least 1, got {stall_steps}")
        self.stall_steps = stall_steps

    def reset(self, fleet: FleetGrid, seed: int) -> None:
        self._rng = np.random.default_rng(seed)
        self._step = PIBTStep(candidate_table(neighbour_cells(fleet.layout)), fleet.allow_rotations)
        self._tie = self._rng.random(fleet.n)
        self._priority = self._tie.copy()
        self._last_goals = fleet.goals.copy()

    def plan(self, fleet: FleetGrid) -> np.ndarray:
        renewed = fleet.goals != self._last_goals
        self._priority = np.where(renewed, self._tie, self._priority + 1.0)
        self._last_goals = fleet.goals.copy()
        blocked = set(fleet.obstacles.blocked_horizon(fleet.cells)) if fleet.obstacles is not None else frozenset()
        noise = self._rng.random((fleet.n, CANDIDATES))
        since = fleet.metrics.since_progress
        stuck = since >= self.stall_steps
        priority = np.where(stuck, STUCK + since, self._priority)
        nxt = self._step(fleet.cells, self.distances(fleet, stuck), priority.tolist(), noise, blocked)
        return actions_between(fleet.cells, np.array(nxt, dtype=np.int64), fleet.cols)

    def distances(self, fleet: FleetGrid, stuck: np.ndarray) -> Callable[[np.ndarray], np.ndarray]:
        """What ranks an AGV's candidates: (N, 5) cells -> their distances to each AGV's goal (a guided planner's
        least costs over its guidance graph for the AGVs not `stuck`, `agv_mujoco.fleet.planners.guided`)."""
        return fleet.goal_distances_at
