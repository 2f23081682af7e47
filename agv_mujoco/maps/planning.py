"""Shortest paths on the 4-connected grid: the optimality reference for every path-length figure.

Every move costs one cell, so breadth-first search is exact and as fast as A* on these map sizes (a 200x200 map has
40k cells); A* is offered for callers that want a single path with a goal-directed search order.  The functions
work on a boolean obstacle array so that `Layout` can use them while validating itself.

`FreeCellGraph` is the same search for callers that need many fields on one large map (a fleet of thousands of AGVs,
each with its own goal): the free cells as a sparse graph, searched by SciPy's compiled breadth-first order.
"""

from __future__ import annotations

import heapq

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import breadth_first_order, dijkstra

Cell = tuple[int, int]

# Action -> (row delta, col delta): 0 up, 1 down, 2 left, 3 right (paper Fig. 2).
ACTION_DELTAS: tuple[Cell, ...] = ((-1, 0), (1, 0), (0, -1), (0, 1))

UNREACHABLE = -1

_UNSEEN = np.iinfo(np.int32).max
"""A* cost of a cell not reached yet, computed once: `np.iinfo` per neighbour (1.5 µs) was 40 % of a 10x10 search."""


def neighbours(cell: Cell) -> list[Cell]:
    """The four neighbour cells in action order (up, down, left, right), inside the map or not."""
    return [(cell[0] + dr, cell[1] + dc) for dr, dc in ACTION_DELTAS]


def _free_neighbours(obstacles: np.ndarray | list[list[bool]], cell: Cell) -> list[Cell]:
    """`obstacles` as the array or as nested lists (`ndarray.tolist()`), which a search indexes ~3x faster."""
    rows, cols = len(obstacles), len(obstacles[0])
    return [(r, c) for r, c in neighbours(cell) if 0 <= r < rows and 0 <= c < cols and not obstacles[r][c]]


def distance_field(obstacles: np.ndarray, source: Cell) -> np.ndarray:
    """Moves from `source` to every cell; `UNREACHABLE` for obstacles and cells cut off from it.

    A breadth-first wavefront expanded with whole-array shifts: one numpy pass per distance instead of one Python
    step per cell, which makes map validation and per-episode optimal lengths ~10x cheaper than a queue-based BFS.
    """
    free = ~np.asarray(obstacles, dtype=bool)
    dist = np.full(free.shape, UNREACHABLE, dtype=np.int32)
    if not free[source]:
        return dist
    frontier = np.zeros_like(free)
    frontier[source] = True
    unvisited = free.copy()
    unvisited[source] = False
    dist[source] = 0
    step = 0
    while frontier.any():
        step += 1
        grown = np.zeros_like(free)
        grown[1:] |= frontier[:-1]
        grown[:-1] |= frontier[1:]
        grown[:, 1:] |= frontier[:, :-1]
        grown[:, :-1] |= frontier[:, 1:]
        grown &= unvisited
        dist[grown] = step
        unvisited &= ~grown
        frontier = grown
    return dist


class FreeCellGraph:
    """The free cells of a map as a graph, for breadth-first distance fields on maps with tens of thousands of cells.

    Free cell i (in reading order) is flat cell `cells[i]`; `index[flat]` is its number, and every obstacle maps to
    ``len(cells)``, one past the last free cell, so a table with one extra column answers obstacles without a branch.
    A field from `distances_from` equals `distance_field` on the free cells.  It costs a compiled breadth-first
    traversal (SciPy) and a few array passes that turn its predecessor tree into depths, about a tenth of the
    wavefront's time on MovingAI's 340x164 warehouse (38,756 free cells).
    """

    def __init__(self, obstacles: np.ndarray) -> None:
        free = ~np.asarray(obstacles, dtype=bool)
        rows, cols = free.shape
        flat = free.ravel()
        self.cells = np.flatnonzero(flat)
        self.index = np.full(rows * cols, len(self.cells), dtype=np.int64)
        self.index[self.cells] = np.arange(len(self.cells))
        self._moves = []  # per action (up, down, left, right): the free cells it leaves, and those it enters
        for step, edge in ((-cols, None), (cols, None), (-1, 0), (1, cols - 1)):
            target = self.cells + step
            ok = (target >= 0) & (target < rows * cols)
            if edge is not None:
                ok &= self.cells % cols != edge  # a step left from column 0 or right from the last wraps a row
            ok[ok] = flat[target[ok]]
            self._moves.append((np.flatnonzero(ok), self.index[target[ok]]))
        here, there = (np.concatenate(part) for part in zip(*self._moves, strict=True))
        size = len(self.cells)
        self.graph = csr_matrix((np.ones(len(here), dtype=np.int8), (here, there)), shape=(size, size))

    def distances_from(self, source: int) -> np.ndarray:
        """(len(cells),) int32 moves between flat cell `source` and every free cell; `UNREACHABLE` where cut off
        (everywhere if `source` is an obstacle)."""
        size = len(self.cells)
        start = int(self.index[source])
        if start == size:
            return np.full(size, UNREACHABLE, dtype=np.int32)
        order, parent = breadth_first_order(self.graph, start, directed=True, return_predecessors=True)
        # Depth in the breadth-first tree is the distance.  By position in the visiting order: `up[p]` is the
        # position of p's parent (the root its own), `hops[p]` the moves from p up to `up[p]`; jumping to the
        # ancestor's ancestor doubles the reach, so ~log2(longest distance) passes.
        position = np.empty(size, dtype=np.intp)
        position[order] = np.arange(len(order))
        parent[start] = start
        up = position[parent[order]]
        hops = np.ones(len(order), dtype=np.int32)
        hops[0] = 0
        while up[-1] != 0:  # the last visited is the deepest: once it reaches the root, every cell has
            hops += hops[up]
            up = up[up]
        dist = np.full(size, UNREACHABLE, dtype=np.int32)
        dist[order] = hops
        return dist


    def reversed_costs(self, weights: np.ndarray) -> csr_matrix:
        """The graph with a cost on every move, `weights[i, a]` (>= 1) for leaving free cell i by action a, and its
        edges reversed: a search from a target over it reaches every cell with that cell's cost to the target."""
        weights = np.asarray(weights, dtype=np.float64)
        if weights.shape != (len(self.cells), 4) or not (weights >= 1).all():
            raise ValueError(f"move costs are (free cells, 4) = ({len(self.cells)}, 4), each at least 1")
        here = np.concatenate([leaving for leaving, _ in self._moves])
        there = np.concatenate([entering for _, entering in self._moves])
        cost = np.concatenate([weights[leaving, a] for a, (leaving, _) in enumerate(self._moves)])
        size = len(self.cells)
        return csr_matrix((cost, (there, here)), shape=(size, size))

    def costs_to(self, target: int, reversed_costs: csr_matrix) -> np.ndarray:
        """(len(cells),) int32 least cost from every free cell to flat cell `target` over `reversed_costs`
        (integer move costs), `UNREACHABLE` where cut off; with every cost 1 it is `distances_from(target)`."""
        size = len(self.cells)
        start = int(self.index[target])
        if start == size:
            return np.full(size, UNREACHABLE, dtype=np.int32)
        found = dijkstra(reversed_costs, directed=True, indices=start)
        return np.where(np.isfinite(found), np.rint(found), UNREACHABLE).astype(np.int32)


def largest_free_region(obstacles: np.ndarray) -> np.ndarray:
    """Flat indices (row-major, ascending) of the largest 4-connected region of free cells; empty if none."""
    unassigned = ~np.asarray(obstacles, dtype=bool)
    best = np.zeros(0, dtype=np.int64)
    while unassigned.any() and unassigned.sum() > len(best):
        seed_cell = tuple(int(v) for v in np.argwhere(unassigned)[0])
        region = distance_field(obstacles, seed_cell) != UNREACHABLE
        unassigned &= ~region
        if region.sum() > len(best):
            best = np.flatnonzero(region)
    return best


def reachable(obstacles: np.ndarray, start: Cell, goal: Cell) -> bool:
    return bool(distance_field(obstacles, start)[goal] != UNREACHABLE)


def shortest_length(obstacles: np.ndarray, start: Cell, goal: Cell) -> int | None:
    """Number of moves on a shortest path, or None when the goal cannot be reached."""
    d = int(distance_field(obstacles, goal)[start])
    return None if d == UNREACHABLE else d


def shortest_path(obstacles: np.ndarray, start: Cell, goal: Cell) -> list[Cell] | None:
    """A shortest path as the list of cells from start to goal inclusive (A*, Manhattan heuristic), or None."""

    blocked = np.asarray(obstacles, dtype=bool).tolist()
    rows, cols, (goal_row, goal_col) = len(blocked), len(blocked[0]), goal
    came_from: dict[Cell, Cell] = {}
    cost = {start: 0}
    frontier = [(abs(start[0] - goal_row) + abs(start[1] - goal_col), 0, start)]
    push, pop = heapq.heappush, heapq.heappop
    while frontier:  # neighbours and heuristic inline (the recorder plans every task: ~2x faster than with calls)
        _, g, cell = pop(frontier)
        if cell == goal:
            path = [cell]
            while cell in came_from:
                cell = came_from[cell]
                path.append(cell)
            return path[::-1]
        if g > cost[cell]:
            continue
        row, col = cell
        g += 1
        for dr, dc in ACTION_DELTAS:  # `neighbours` order
            r, c = row + dr, col + dc
            if 0 <= r < rows and 0 <= c < cols and not blocked[r][c] and g < cost.get((r, c), _UNSEEN):
                cost[r, c] = g
                came_from[r, c] = cell
                push(frontier, (g + abs(r - goal_row) + abs(c - goal_col), g, (r, c)))
    return None


def optimal_action(obstacles: np.ndarray, goal_distances: np.ndarray, cell: Cell) -> int | None:
    """An action that moves one step closer to the goal given `distance_field(obstacles, goal)`, or None at the goal."""
    here = goal_distances[cell]
    if here <= 0:
        return None
    free = _free_neighbours(obstacles, cell)
    for action, nxt in enumerate(neighbours(cell)):
        if nxt in free and goal_distances[nxt] == here - 1:
            return action
    return None
