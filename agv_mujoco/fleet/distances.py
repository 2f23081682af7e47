"""Distances to goals, one breadth-first field per goal cell, shared by the metrics and every planner of a run.

A fleet needs, every step, each AGV's distance to its own goal from its cell and its neighbours; search planners
also walk whole fields.  On MovingAI's 340x164 warehouse with 10,000 AGVs a field per AGV as a full-map int32 row
would take 2.2 GB, and the NumPy wavefront costs ~9 ms of CPU per field.  So:

- a field holds the free cells only (`agv_mujoco.maps.planning.FreeCellGraph`'s numbering, plus one slot that
  every obstacle maps to and that reads unreachable), as uint16 (uint32 on maps with 65,535 free cells or more);
- fields live in one pool, a row per goal cell, so every AGV's distance is one fancy index (`lookup`);
- a goal that some AGV is heading for is *pinned* and stays; the others stay too, up to `cache_bytes`, and the
  least recently released goes first when the cache is full (a lifelong run sends AGVs to the same shelf faces and
  docks again and again, and on small maps every field stays);
- a field is computed by SciPy's compiled breadth-first search (~1.1 ms of CPU on that warehouse, ~8x faster than
  the wavefront), equal to `distance_field` cell for cell.

`row(goal)` gives a search planner the field over the whole map (flat cells, -1 unreachable) as an `array.array`,
which an inner loop indexes as fast as a list at an eighth of a list's memory; rows are cached the same way.
"""

from __future__ import annotations

from array import array
from collections import OrderedDict

import numpy as np

from agv_mujoco.maps.layout import Layout
from agv_mujoco.maps.planning import UNREACHABLE, FreeCellGraph

DEFAULT_CACHE_BYTES = 256 * 2**20
"""Memory for fields no AGV is heading for right now (pinned fields come on top): every goal of the maps of tens of
thousands of cells fits, so they are computed once per run."""


class DistanceTable:
    """Moves between goal cells and every cell of `layout` (or, with `costs`, the least cost to the goal when
    leaving free cell i by action a costs ``costs[i, a]``: a guidance graph, `agv_mujoco.fleet.planners.guided`).

    `pin(goal)` returns the pool row of `goal`'s field (computing it if needed) and keeps it until `unpin`;
    `lookup(rows, cells)` reads distances (int64, -1 where unreachable or an obstacle); `row(goal)` is the whole
    field over flat cells for search planners.
    """

    def __init__(self, layout: Layout, cache_bytes: int = DEFAULT_CACHE_BYTES, costs: np.ndarray | None = None) -> None:
        self.layout = layout
        self.graph = FreeCellGraph(layout.obstacles)
        size = len(self.graph.cells)
        self._reversed = None if costs is None else self.graph.reversed_costs(costs)
        longest = (size - 1) * (1 if costs is None else int(np.max(costs, initial=1)))
        self.dtype = np.dtype(np.uint16 if longest < np.iinfo(np.uint16).max else np.uint32)
        self._missing = np.iinfo(self.dtype).max
        self._columns = size + 1  # the last column: obstacles, always unreachable
        self._pool = np.empty((0, self._columns), dtype=self.dtype)
        self._row_of: dict[int, int] = {}
        self._pins: list[int] = []
        self._pinned = 0  # goals with at least one pin
        self._used = 0  # pool rows handed out so far; those past it were never written (nor backed by memory)
        self._spare: list[int] = []  # rows whose field was evicted
        self._released: OrderedDict[int, None] = OrderedDict()  # cached, unpinned goals, least recent first
        self._cache_fields = max(1, cache_bytes // (self._columns * self.dtype.itemsize))
        self._rows: OrderedDict[int, array] = OrderedDict()
        self._cache_rows = max(1, cache_bytes // (4 * layout.rows * layout.cols))
        self.computed = 0
        """Fields computed so far (a goal evicted and needed again counts twice)."""

    @property
    def slot(self) -> np.ndarray:
        """Flat cell -> column of a field (obstacles -> the last column)."""
        return self.graph.index

    @property
    def resident_bytes(self) -> int:
        """Memory the fields hold: the pool rows written so far and the cached rows of `row`."""
        rows = sum(found.itemsize * len(found) for found in self._rows.values())
        return self._used * self._columns * self.dtype.itemsize + rows

    def reserve(self, agvs: int) -> None:
        """Room for the goals of `agvs` AGVs and a full cache, allocated once: rows never written cost no memory,
        and growing a pool of 10,000 fields by doubling would copy gigabytes."""
        self._grow(agvs + min(self._cache_fields, len(self.graph.cells)))

    def pin(self, goal: int) -> int:
        """Pool row of `goal`'s field, kept until as many `unpin` calls as `pin` calls were made."""
        row = self._row_of.get(goal)
        if row is None:
            row = self._take_row()
            self._pool[row] = self._field(goal)
            self._row_of[goal] = row
        else:
            self._released.pop(goal, None)
        self._pinned += self._pins[row] == 0
        self._pins[row] += 1
        return row

    def unpin(self, goal: int) -> None:
        """One AGV stopped heading for `goal`; with no AGV left, its field joins the cache."""
        row = self._row_of[goal]
        self._pins[row] -= 1
        if self._pins[row] == 0:
            self._pinned -= 1
            self._released[goal] = None
            while len(self._released) > self._cache_fields:
                old, _ = self._released.popitem(last=False)
                self._spare.append(self._row_of.pop(old))

    def lookup(self, rows: np.ndarray, cells: np.ndarray) -> np.ndarray:
        """Distances of the fields in pool `rows` at flat `cells` (broadcast together), -1 where unreachable."""
        found = self._pool[rows, self.graph.index[cells]].astype(np.int64)
        found[found == self._missing] = UNREACHABLE
        return found

    def row(self, goal: int) -> array:
        """Moves from every flat cell to `goal` (-1 where unreachable), for a search planner's inner loop."""
        found = self._rows.get(goal)
        if found is not None:
            self._rows.move_to_end(goal)
            return found
        row = self._row_of.get(goal)
        field = self._pool[row] if row is not None else self._field(goal)
        flat = field[self.graph.index].astype(np.int32)
        flat[flat == self._missing] = UNREACHABLE
        code = "h" if flat.max() < np.iinfo(np.int16).max else "i"  # the same C types in NumPy and `array`
        found = array(code, flat.astype(code).tobytes())
        self._rows[goal] = found
        while len(self._rows) > max(self._cache_rows, self._pinned):  # a planner reads every pinned goal's row
            self._rows.popitem(last=False)
        return found

    # -- the pool ------------------------------------------------------------------------------------------------
    def _field(self, goal: int) -> np.ndarray:
        self.computed += 1
        graph = self.graph
        dist = graph.distances_from(goal) if self._reversed is None else graph.costs_to(goal, self._reversed)
        field = np.empty(self._columns, dtype=self.dtype)
        field[:-1] = np.where(dist == UNREACHABLE, self._missing, dist)
        field[-1] = self._missing
        return field

    def _take_row(self) -> int:
        if self._spare:
            return self._spare.pop()
        if self._used == len(self._pool):
            self._grow(max(2 * len(self._pool), 16))
        self._used += 1
        return self._used - 1

    def _grow(self, rows: int) -> None:
        if rows <= len(self._pool):
            return
        old = len(self._pool)
        pool = np.empty((rows, self._columns), dtype=self.dtype)
        pool[:self._used] = self._pool[:self._used]
        self._pool = pool
        self._pins.extend([0] * (rows - old))
