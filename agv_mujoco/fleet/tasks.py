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


class GoalSequences:
    """Tasks given, not drawn: where each AGV starts and the list of goals it is sent to in turn, as a benchmark
    hands them out (POGEMA's seeded goal generator, the League of Robot Runners' task list) or a task file holds
    them (`agv_mujoco.fleet.task_files`).  Cells are flat indices.  A list that runs out starts again from its first
    goal (POGEMA does the same with given sequences, the League cycles through its task list); the benchmark suites
    give every AGV more goals than it can reach in the run.  Unlike the drawn streams, a goal may be the cell the
    AGV stands on (both benchmarks allow it): the AGV then arrives by waiting one step.

    The same attributes as `TaskStreams` (``starts``, ``goals``, ``legs``, ``advance``, ``kind``), so a fleet runs
    either.
    """

    kind = "given"

    def __init__(self, starts: np.ndarray, sequences: list[list[int]], source: str = "given") -> None:
        starts = np.asarray(starts, dtype=np.int64)
        if len(starts) != len(sequences) or len(starts) < 1:
            raise ValueError(f"{len(starts)} starts for {len(sequences)} goal lists: one list per AGV")
        if len(set(starts.tolist())) != len(starts):
            raise ValueError("two AGVs share a start cell")
        if any(len(goals) == 0 for goals in sequences):
            raise ValueError("every AGV needs at least one goal")
        self.n = len(starts)
        self.starts = starts
        self.sequences = [list(map(int, goals)) for goals in sequences]
        self.source = source
        self.legs = np.ones(self.n, dtype=np.int64)
        self.goals = np.array([goals[0] for goals in self.sequences], dtype=np.int64)

    def advance(self, agv: int) -> int:
        goals = self.sequences[agv]
        self.goals[agv] = goals[int(self.legs[agv]) % len(goals)]
        self.legs[agv] += 1
        return int(self.goals[agv])


def check_given_tasks(layout: Layout, tasks: GoalSequences) -> None:
    """Refuse tasks that do not fit `layout`: a start or goal off the map, on an obstacle or cut off from the starts'
    region (ValueError naming the AGV and the cell)."""
    size = layout.rows * layout.cols
    region = set(connected_free_cells(layout).tolist())
    for agv, (start, goals) in enumerate(zip(tasks.starts.tolist(), tasks.sequences, strict=True)):
        for label, cell in (("start", start), *(("goal", g) for g in goals)):
            if not 0 <= cell < size or cell not in region:
                where = divmod(cell, layout.cols) if 0 <= cell < size else cell
                raise ValueError(f"AGV {agv}'s {label} {where} is not a free cell of the map's connected region")
