"""Lifelong task streams: where each AGV of a fleet starts, and the endless list of goals it is sent to.

Two kinds, both seeded:

- ``shelves``: the pick-and-place cycle of a warehouse.  Goals alternate between a *shelf face* (a free cell next to a
  shelf, where a tote is picked) and a *dock* (a free cell of the map's first or last row, where it is dropped).
  Maps without shelves or without free border rows fall back to ``uniform``.
- ``uniform``: goals drawn uniformly among free cells.

Every AGV has its own random stream, spawned from the seed by its id, and its k-th goal depends only on the seed,
its id and k: the same seed sends every planner through exactly the same tasks, which is what makes their
throughputs comparable.  A goal is never the cell the AGV is sent from (its previous goal, or its start).
Starts are distinct free cells drawn from the seed.  Only the largest connected region of free cells is used, so
every goal is reachable from every start.
"""

from __future__ import annotations

from typing import Literal

import numpy as np

from agv_mujoco.maps.layout import Layout
from agv_mujoco.maps.planning import largest_free_region

TaskKind = Literal["shelves", "uniform"]
TASK_KINDS = ("shelves", "uniform")


def connected_free_cells(layout: Layout) -> np.ndarray:
    """Flat indices of the largest 4-connected region of free cells."""
    return largest_free_region(layout.obstacles)


def shelf_faces_and_docks(layout: Layout, cells: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Among `cells` (flat indices): those next to a shelf, and those on the first or last row."""
    shelf = layout.obstacles
    near = np.zeros_like(shelf)
    near[1:] |= shelf[:-1]
    near[:-1] |= shelf[1:]
    near[:, 1:] |= shelf[:, :-1]
    near[:, :-1] |= shelf[:, 1:]
    rows = cells // layout.cols
    faces = cells[near.ravel()[cells]]
    docks = cells[(rows == 0) | (rows == layout.rows - 1)]
    return faces, docks


class TaskStreams:
    """Starts and goals for `n` AGVs on `layout`.

    `goal(i)` is AGV i's current goal; `advance(i)` moves it on to the next one (call it when the AGV arrives).
    """

    def __init__(self, layout: Layout, n: int, kind: TaskKind = "shelves", seed: int = 0) -> None:
        if kind not in TASK_KINDS:
            raise ValueError(f"task kind must be one of {', '.join(TASK_KINDS)}, got {kind!r}")
        cells = connected_free_cells(layout)
        if n < 1:
            raise ValueError(f"a fleet needs at least one AGV, got {n}")
        if n > len(cells) - 1:
            raise ValueError(f"{n} AGVs do not fit on {layout.name or 'the map'}: it has {len(cells)} connected free "
                             "cells and a fleet needs at least one cell to spare")
        self.layout, self.n, self.seed = layout, n, seed
        faces, docks = shelf_faces_and_docks(layout, cells)
        self.kind: TaskKind = kind if (kind == "uniform" or (len(faces) and len(docks))) else "uniform"
        self._pools = (faces, docks) if self.kind == "shelves" else (cells,)
        children = np.random.SeedSequence(seed).spawn(n + 1)
        self.starts = np.random.default_rng(children[0]).choice(cells, size=n, replace=False).astype(np.int64)
        self._rngs = [np.random.default_rng(child) for child in children[1:]]
        self.legs = np.zeros(n, dtype=np.int64)
        """Goals handed out so far to each AGV, the current one included."""
        self.goals = np.array([self._draw(i, int(self.starts[i])) for i in range(n)], dtype=np.int64)

    def _draw(self, agv: int, origin: int) -> int:
        pool = self._pools[int(self.legs[agv]) % len(self._pools)]
        self.legs[agv] += 1
        rng = self._rngs[agv]
        while True:
            goal = int(pool[rng.integers(len(pool))])
            if goal != origin or len(pool) == 1:
                return goal

    def advance(self, agv: int) -> int:
        """AGV `agv` reached its goal: draw its next one and return it."""
        self.goals[agv] = self._draw(agv, int(self.goals[agv]))
        return int(self.goals[agv])
