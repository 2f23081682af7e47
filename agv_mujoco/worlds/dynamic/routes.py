"""Where people and forklifts go: pick locations, walking paths along the aisles, forklift lanes.

A picker walks from pick location to pick location (a free cell beside a shelf, where goods are picked), along the
shortest 4-connected path of free cells, i.e. along the aisles; a forklift shuttles up and down a lane, one of the
longest straight runs of free cells (an aisle or a cross aisle). Everything is drawn from the episode's generator,
so a seed gives the same routes in every world.
"""

from __future__ import annotations

import numpy as np

from agv_mujoco.maps.layout import Cell, Layout
from agv_mujoco.maps.planning import shortest_path

MIN_LANE = 4
"""A forklift lane is a straight run of at least this many free cells."""
LANE_CHOICES = 6
"""A forklift's lane is drawn among the this many longest runs (so two forklifts may share the busiest aisle)."""


def pick_cells(layout: Layout) -> list[Cell]:
    """Free cells with a shelf beside them (4-neighbourhood, the map's edge is no shelf); every free cell when the
    map has no shelves."""
    grid = layout.obstacles
    padded = np.pad(grid, 1, constant_values=False)
    beside = padded[:-2, 1:-1] | padded[2:, 1:-1] | padded[1:-1, :-2] | padded[1:-1, 2:]
    cells = np.argwhere(beside & ~grid)
    if len(cells) == 0:
        cells = np.argwhere(~grid)
    return [(int(r), int(c)) for r, c in cells]


def walking_path(layout: Layout, start: Cell, goal: Cell) -> list[Cell]:
    """The cells from `start` to `goal` (both included) along a shortest path; [start] when unreachable."""
    return shortest_path(layout.obstacles, start, goal) or [start]


def true_runs(line: np.ndarray) -> list[tuple[int, int]]:
    """The maximal runs of True in a 1-D bool array, as (first, last) indices."""
    padded = np.concatenate([[False], line, [False]]).astype(np.int8)
    edges = np.flatnonzero(np.diff(padded))
    return [(int(a), int(b) - 1) for a, b in zip(edges[::2], edges[1::2], strict=True)]


def straight_runs(layout: Layout) -> list[tuple[Cell, Cell]]:
    """Every maximal horizontal and vertical run of free cells of at least `MIN_LANE` cells, as (first, last)."""
    runs: list[tuple[int, Cell, Cell]] = []
    free = ~layout.obstacles
    for transpose in (False, True):
        grid = free.T if transpose else free
        for i, line in enumerate(grid):
            for j, k in true_runs(line):
                if k - j + 1 >= MIN_LANE:
                    a, b = ((j, i), (k, i)) if transpose else ((i, j), (i, k))
                    runs.append((k - j + 1, a, b))
    runs.sort(key=lambda run: (-run[0], run[1], run[2]))
    return [(a, b) for _, a, b in runs]


def forklift_lane(layout: Layout, rng: np.random.Generator, avoid: Cell) -> tuple[Cell, Cell] | None:
    """One of the `LANE_CHOICES` longest straight runs that does not pass through `avoid` (the AGV's start, so an
    episode never begins with a forklift driving through the AGV); None when the map has none."""
    lanes = [(a, b) for a, b in straight_runs(layout) if not _on_run(avoid, a, b)][:LANE_CHOICES]
    if not lanes:
        return None
    return lanes[int(rng.integers(len(lanes)))]


def _on_run(cell: Cell, a: Cell, b: Cell) -> bool:
    return a[0] <= cell[0] <= b[0] and a[1] <= cell[1] <= b[1]
