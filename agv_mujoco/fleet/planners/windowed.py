"""Windowed PIBT with large-neighbourhood search repair: the lifelong planner of the League of Robot Runners 2023
winner (WPPL, Jiang et al., "Scaling Lifelong Multi-Agent Path Finding to More Realistic Settings", 2024), on this
project's conflict rules.

Every step the fleet holds a plan for the next `window` steps, one path per AGV, free of vertex and swap conflicts
(and, unless the fleet executes rotations, of closed rotations):

1. **Roll forward**: last step's plan, shifted by one step, is extended by one PIBT step (`PIBTStep`) from its final
   configuration; the first plan, or one the fleet did not follow, is a PIBT rollout of the whole window.  PIBT
   never fails, so there is always a feasible plan.
2. **Repair**: an AGV handed a new goal replans at once; then `iterations` rounds of large-neighbourhood search
   each pick an AGV, drawn with weight its delay (its path's cost over the cost of its shortest path), gather the
   AGVs in its way (those planned next to its path at the same times, `neighbourhood` in all), and replan them one
   by one in random order, each by space-time A* against everyone else's paths.  The new paths are kept only when
   all of them were found and their total cost went down.
3. **Execute** the first step of every path.

The cost of a path is the sum over the window of its distances to the goal (0 once there), so an AGV that gets
closer sooner costs less, and an arrival costs nothing from then on; the A* heuristic is the least that sum can be
from a cell with the steps left.  A repair compares costs weighted by 1 + (steps the AGV has gone without getting
closer to its goal) / window, so the search cannot keep sacrificing the same AGV to the others: without the weight
one AGV at 192 agents on POGEMA's warehouse waited a whole deadlock window.  Iterations, not seconds, bound the
search, so a seed gives the same run on any machine.  An AGV handed a goal keeps the plan's path until its replan
is found.  Defaults (window 32, 16 iterations of 4 AGVs) were chosen on POGEMA's warehouse, seeds 0-1, 128 agents:
window 16 gave 3.17-3.20 goals per step, 24 gave 3.45-3.48, 32 gave 3.69, 48 gave 3.83 at 1.5x the time; no
repair at all (a PIBT rollout) 2.65.
"""

from __future__ import annotations

import heapq

import numpy as np

from agv_mujoco.fleet.grid import FleetGrid
from agv_mujoco.fleet.planners.base import Planner, actions_between, neighbour_cells
from agv_mujoco.fleet.planners.pibt import CANDIDATES, PIBTStep, candidate_table

DEFAULT_WINDOW = 32
DEFAULT_ITERATIONS = 16
DEFAULT_NEIGHBOURHOOD = 4


class WindowedLNSPlanner(Planner):
    name = "windowed-lns"

    def __init__(self, window: int = DEFAULT_WINDOW, iterations: int = DEFAULT_ITERATIONS,
                 neighbourhood: int = DEFAULT_NEIGHBOURHOOD) -> None:
        if window < 1 or iterations < 0 or neighbourhood < 1:
            raise ValueError("window and neighbourhood must be at least 1, iterations at least 0")
        self.window, self.iterations, self.neighbourhood = window, iterations, neighbourhood

    def reset(self, fleet: FleetGrid, seed: int) -> None:
        self._rng = np.random.default_rng(seed)
        self._moves = neighbour_cells(fleet.layout)
        self._pibt = PIBTStep(candidate_table(self._moves), fleet.allow_rotations)
        self._strict = not fleet.allow_rotations
        self._size = fleet.rows * fleet.cols
        self._tie = self._rng.random(fleet.n).tolist()
        self._priority = list(self._tie)
        self._last_goals = fleet.goals.tolist()
        self._paths: list[list[int]] | None = None
        self._rows: list | None = None
        self._best = [1 << 30] * fleet.n
        self._stalled = [0] * fleet.n
        self._accepted = self._tried = 0

    def diagnostics(self) -> dict:
        return {"lns": {"window": self.window, "iterations_per_step": self.iterations,
                        "neighbourhood": self.neighbourhood, "repairs_tried": self._tried,
                        "repairs_kept": self._accepted}}

    # -- the step ------------------------------------------------------------------------------------------------
    def plan(self, fleet: FleetGrid) -> np.ndarray:
        cells, goals = fleet.cells.tolist(), fleet.goals.tolist()
        n = len(cells)
        changed = [i for i in range(n) if goals[i] != self._last_goals[i]]
        renewed = set(changed)
        for i in range(n):
            self._priority[i] = self._tie[i] if goals[i] != self._last_goals[i] else self._priority[i] + 1.0
        self._last_goals = goals
        if self._rows is None:
            self._rows = [fleet.distances.row(g) for g in goals]
        for i in changed:
            self._rows[i] = fleet.distances.row(goals[i])
        for i in range(n):
            d = self._rows[i][cells[i]]
            if i in renewed or d < self._best[i]:
                self._best[i], self._stalled[i] = d, 0
            else:
                self._stalled[i] += 1
        paths = self._paths
        if paths is None or any(paths[i][1] != cells[i] for i in range(n)):
            paths = self._rollout(fleet, cells)
        else:
            paths = [p[1:] for p in paths]
            last = self._pibt(np.array([p[-1] for p in paths]), fleet.goal_distances_at, self._priority,
                              self._rng.random((n, CANDIDATES)))
            for p, cell in zip(paths, last, strict=True):
                p.append(cell)
        self._paths = paths
        self._index()
        if changed:
            self._repair(changed, force=True)
        self._delays = np.array([self._delay(i) for i in range(n)], dtype=float)
        for _ in range(self.iterations):
            group = self._neighbourhood()
            if group and self._repair(group, force=False):
                for agv in group:
                    self._delays[agv] = self._delay(agv)
        return actions_between(fleet.cells, np.array([p[1] for p in self._paths], dtype=np.int64), fleet.cols)

    def _rollout(self, fleet: FleetGrid, cells: list[int]) -> list[list[int]]:
        paths = [[c] for c in cells]
        config = cells
        for _ in range(self.window):
            config = self._pibt(np.array(config), fleet.goal_distances_at, self._priority,
                                self._rng.random((len(cells), CANDIDATES)))
            for p, cell in zip(paths, config, strict=True):
                p.append(cell)
        return paths

    # -- reservations ----------------------------------------------------------------------------------------
    def _index(self) -> None:
        """Vertex table (t * size + cell -> AGV) of the current paths, t = 0 .. window."""
        self._at: dict[int, int] = {}
        for agv, path in enumerate(self._paths):
            self._reserve(agv, path)

    def _reserve(self, agv: int, path: list[int]) -> None:
        size, at = self._size, self._at
        for t, cell in enumerate(path):
            at[t * size + cell] = agv

    def _release(self, agv: int, path: list[int]) -> None:
        size, at = self._size, self._at
        for t, cell in enumerate(path):
            if at.get(t * size + cell) == agv:
                del at[t * size + cell]

    def _cost(self, agv: int, path: list[int]) -> int:
        dist = self._rows[agv]
        return sum(dist[c] for c in path[1:]) * (self.window + self._stalled[agv])

    # -- large-neighbourhood search --------------------------------------------------------------------------
    def _delay(self, agv: int) -> int:
        """How much the AGV's path costs over the least any path from its cell could."""
        path = self._paths[agv]
        return self._cost(agv, path) - self._bound(agv, path[0], 0) * (self.window + self._stalled[agv])

    def _neighbourhood(self) -> list[int]:
        """An AGV drawn by its delay and the AGVs planned next to its path, `neighbourhood` at most."""
        delays = self._delays  # kept up to date by the repairs: recomputing 10,000 of them per draw took seconds
        if delays.sum() <= 0:
            return []
        seed = int(self._rng.choice(len(delays), p=delays / delays.sum()))
        group = [seed]
        size, at, moves = self._size, self._at, self._moves
        for t, cell in enumerate(self._paths[seed][1:], start=1):
            for v in (cell, *moves[cell]):
                other = at.get(t * size + v)
                if other is not None and other not in group:
                    group.append(other)
                    if len(group) == self.neighbourhood:
                        return group
        return group

    def _repair(self, group: list[int], force: bool) -> bool:
        """Replan `group` in random order; keep the new paths when all were found and (unless `force`) cheaper.
        Returns whether they were kept."""
        self._tried += 0 if force else 1
        old = {agv: self._paths[agv] for agv in group}
        for agv in group:
            self._release(agv, old[agv])
        order = [group[k] for k in self._rng.permutation(len(group))]
        new: dict[int, list[int]] = {}
        for agv in order:
            path = self._search(agv)
            if path is None:
                break
            new[agv] = self._paths[agv] = path  # the searches after it see where it goes
            self._reserve(agv, path)
        found = len(new) == len(group)
        better = found and (force or sum(self._cost(a, new[a]) for a in group) < sum(
            self._cost(a, old[a]) for a in group))
        if not better:
            for agv, path in new.items():
                self._release(agv, path)
            for agv in group:
                self._paths[agv] = old[agv]
                self._reserve(agv, old[agv])
            return False
        self._accepted += 0 if force else 1
        return True

    def _bound(self, agv: int, cell: int, t: int) -> int:
        """The least cost the rest of a path can have from `cell` at time `t`: its distance falls by one a step."""
        d, left = self._rows[agv][cell], self.window - t
        return left * d - left * (left + 1) // 2 if d > left else d * (d - 1) // 2

    def _search(self, agv: int) -> list[int] | None:
        """Space-time A* for `agv` over the window against the reserved paths; None when none exists."""
        size, at, moves, window = self._size, self._at, self._moves, self.window
        dist = self._rows[agv]
        start = self._paths[agv][0]
        frontier = [(self._bound(agv, start, 0), 0, start, 0)]
        parent: dict[int, int] = {}
        best = {start: 0}
        while frontier:
            _, g, cell, t = heapq.heappop(frontier)
            key = t * size + cell
            if g > best[key]:
                continue
            if t == window:
                path = [cell]
                while key in parent:
                    key = parent[key]
                    path.append(key % size)
                return path[::-1]
            nt = t + 1
            for nxt in (cell, *moves[cell]):
                nkey = nt * size + nxt
                if nkey in at:
                    continue
                if nxt != cell:
                    ahead = at.get(t * size + nxt)
                    if ahead is not None and self._paths[ahead][nt] == cell:
                        continue  # the AGV in that cell moves into this one: a swap
                    if self._strict and ahead is not None and self._closes_rotation(ahead, nxt, cell, nt):
                        continue
                ng = g + dist[nxt]
                if ng >= best.get(nkey, 1 << 60):
                    continue
                best[nkey] = ng
                parent[nkey] = key
                heapq.heappush(frontier, (ng + self._bound(agv, nxt, nt), ng, nxt, nt))
        return None

    def _closes_rotation(self, ahead: int, cell: int, left: int, t: int) -> bool:
        """Whether following `ahead` out of `cell` at time `t` closes a chain of followers back into `left`."""
        size, at, paths = self._size, self._at, self._paths
        for _ in range(len(paths)):
            nxt = paths[ahead][t]
            if nxt == left:
                return True
            if nxt == cell:
                return False
            following = at.get((t - 1) * size + nxt)
            if following is None:
                return False
            ahead, cell = following, nxt
        return False
