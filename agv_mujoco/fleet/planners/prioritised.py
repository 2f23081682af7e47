"""Prioritised planning with a space-time reservation table, rolling-horizon for lifelong tasks.

Every step the AGVs plan one after another in priority order (the longest-running task first, a fixed random
tie-breaker after that); each runs space-time A* (states: cell and time, moves and waits of one step, the true
distance to its goal as heuristic) against the cells and edges reserved by those before it, over a window of
`window` steps, then reserves its own path.  Only the first step is executed; the next step plans again from where
everyone is, which is how rolling-horizon planners (RHCR, Li et al. 2021) keep lifelong tasks coordinated.

One rule makes the executed step collision-free by construction: at time 1 an AGV may not enter a cell in which an
AGV that has not planned yet stands.  So that AGV can always wait where it is; if its search finds nothing (boxed
in by reservations) it does so.  Swaps and vertex conflicts with earlier AGVs are excluded by the reservation table.

Priorities alone livelock in one-cell aisles: an AGV squeezed between two AGVs that each plan through its cell one
step later finds no path, and the same happens again next step.  So an AGV whose search fails plans first from then
on, before every AGV that was never boxed in, until it finishes its task; the others then plan around it.
"""

from __future__ import annotations

import heapq

import numpy as np

from agv_mujoco.fleet.grid import FleetGrid
from agv_mujoco.fleet.planners.base import Planner, actions_between, neighbour_cells

DEFAULT_WINDOW = 24
"""Steps each AGV plans ahead. 16 left one AGV stuck for a deadlock window on one of five seeds at 32 AGVs on
warehouse-20x30; 24 none (docs/explanation/fleet.md), at about twice the planning time."""
MAX_EXPANSIONS = 4000
"""Search nodes per AGV per step; past this the AGV counts as boxed in (it never came close on the maps here)."""
NOT_BOXED = np.iinfo(np.int64).max


class PrioritisedPlanner(Planner):
    name = "prioritised"

    def __init__(self, window: int = DEFAULT_WINDOW) -> None:
        if window < 1:
            raise ValueError(f"the planning window must be at least 1 step, got {window}")
        self.window = window

    def reset(self, fleet: FleetGrid, seed: int) -> None:
        rng = np.random.default_rng(seed)
        self._moves = neighbour_cells(fleet.layout)
        self._tie = rng.random(fleet.n)
        self._task_began = np.zeros(fleet.n, dtype=np.int64)
        self._boxed_since = np.full(fleet.n, NOT_BOXED, dtype=np.int64)
        self._last_goals = fleet.goals.copy()
        self._horizon = 0

    def plan(self, fleet: FleetGrid) -> np.ndarray:
        changed = fleet.goals != self._last_goals
        self._task_began[changed] = fleet.t
        self._boxed_since[changed] = NOT_BOXED
        self._last_goals = fleet.goals.copy()
        # Boxed-in AGVs first (the earliest first), then the oldest task, then the tie-breaker.
        order = np.lexsort((-self._tie, self._task_began, self._boxed_since))
        cells, goals = fleet.cells.tolist(), fleet.goals.tolist()
        cols = fleet.cols
        size = fleet.rows * cols
        vertices: set[int] = set()  # t * size + cell
        edges: set[int] = set()  # (t * size + from) * size + to, for the move from -> to arriving at t
        self._blocked: set[int] = set()  # sensed people and forklifts: blocked for the horizon (fleet.obstacles)
        if fleet.obstacles is not None:
            self._blocked = set(fleet.obstacles.blocked_horizon(fleet.cells))
            self._horizon = fleet.obstacles.config.horizon
        waiting = set(cells)  # cells of AGVs that have not planned yet: closed at time 1
        nxt = list(cells)
        for agv in order.tolist():
            here = cells[agv]
            waiting.discard(here)
            path = self._search(here, fleet.distances.row(goals[agv]), vertices, edges, waiting, size)
            if path is None:
                path = [here, here]
                if self._boxed_since[agv] == NOT_BOXED:
                    self._boxed_since[agv] = fleet.t
            for t in range(1, len(path)):
                vertices.add(t * size + path[t])
                edges.add((t * size + path[t - 1]) * size + path[t])
            nxt[agv] = path[1]
        return actions_between(fleet.cells, np.array(nxt, dtype=np.int64), cols)

    def _search(self, start: int, dist: list[int], vertices: set[int], edges: set[int], closed_now: set[int],
                size: int) -> list[int] | None:
        """Space-time A* from `start` at time 0; the path of cells at times 0, 1, ... up to the goal or the window.
        None when the AGV is boxed in: no path reaches the window's end.  A wait costs a little more the earlier
        it comes, so of two equally short paths the one that moves now wins: otherwise an AGV that must make way
        plans to do it one step later, every step, and never does."""
        window, moves = self.window, self._moves
        early_wait = 1.0 / (window * window)  # sums to < 1 over a window, so it only breaks ties
        counter = 0
        frontier = [(float(dist[start]), 0.0, counter, start, 0)]
        parent: dict[int, int] = {}
        best = {start: 0.0}  # cheapest cost found so far per space-time key
        expansions = 0
        while frontier and expansions < MAX_EXPANSIONS:
            _, g, _, cell, t = heapq.heappop(frontier)
            key = t * size + cell
            if g > best[key]:
                continue
            if dist[cell] == 0 or t == window:
                return self._unwind(parent, key, size) if t > 0 else [start, start]
            expansions += 1
            nt = t + 1
            for nxt in (cell, *moves[cell]):
                nkey = nt * size + nxt
                if nkey in vertices or (nxt in self._blocked and nxt != start and nt <= self._horizon):
                    continue  # reserved by an AGV before, or a sensed obstacle (its own cell an AGV may keep)
                if nt == 1 and nxt != start and nxt in closed_now:
                    continue
                if nxt != cell and (nt * size + nxt) * size + cell in edges:
                    continue  # someone reserved the opposite move: a swap
                ng = g + 1.0 + (early_wait * (window - t) if nxt == cell else 0.0)
                if ng >= best.get(nkey, float("inf")):
                    continue
                best[nkey] = ng
                parent[nkey] = key
                counter += 1
                heapq.heappush(frontier, (ng + dist[nxt], ng, counter, nxt, nt))
        return None

    @staticmethod
    def _unwind(parent: dict[int, int], key: int, size: int) -> list[int] | None:
        path = [key % size]
        while key in parent:
            key = parent[key]
            path.append(key % size)
        return path[::-1]
