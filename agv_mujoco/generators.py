"""Layout generators: random obstacle fields as in the paper, and warehouse floors of shelf blocks and aisles.

Every generator takes a seed or a `numpy.random.Generator`, so the same seed always gives the same map, and every
map it returns is a valid `Layout` (start and goal free and connected).
"""

from __future__ import annotations

import numpy as np

from agv_mujoco.layout import Cell, Layout, LayoutError
from agv_mujoco.planning import UNREACHABLE, distance_field, reachable

SeedLike = int | np.random.Generator | None

RANDOM_TRIES = 200
"""Obstacle draws tried before falling back to reserving a random monotone corridor from start to goal."""


def as_rng(seed: SeedLike) -> np.random.Generator:
    return seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)


def _corner_cells(rows: int, cols: int, start: Cell | None, goal: Cell | None) -> tuple[Cell, Cell]:
    return start if start is not None else (0, 0), goal if goal is not None else (rows - 1, cols - 1)


def _check_density(density: float) -> None:
    if not 0.0 <= density < 0.9:
        raise LayoutError(f"obstacle density must be in [0, 0.9), got {density}")


def random_layout(
    rows: int,
    cols: int,
    density: float = 0.2,
    seed: SeedLike = None,
    start: Cell | None = None,
    goal: Cell | None = None,
    cell_size: float = 1.0,
) -> Layout:
    """Exactly round(density x (cells - 2)) obstacles placed uniformly, start top-left and goal bottom-right by default.

    Draws are rejected until the goal is reachable; after `RANDOM_TRIES` failures (dense maps) a random monotone
    corridor from start to goal is kept free and the obstacles are placed around it, so the count stays exact.
    """
    _check_density(density)
    rng = as_rng(seed)
    start, goal = _corner_cells(rows, cols, start, goal)
    Layout(np.zeros((rows, cols), dtype=bool), start, goal, cell_size)  # validates sizes, start and goal
    reserved = (start[0] * cols + start[1], goal[0] * cols + goal[1])
    candidates = np.array([i for i in range(rows * cols) if i not in reserved])
    count = round(density * (rows * cols - 2))
    for _ in range(RANDOM_TRIES):
        grid = np.zeros(rows * cols, dtype=bool)
        grid[rng.choice(candidates, size=count, replace=False)] = True
        grid = grid.reshape(rows, cols)
        if reachable(grid, start, goal):
            return Layout(grid, start, goal, cell_size, name=f"random-{rows}x{cols}")
    corridor = set(_monotone_corridor(start, goal, rng))
    rest = np.array([i for i in candidates if divmod(int(i), cols) not in corridor])
    grid = np.zeros(rows * cols, dtype=bool)
    grid[rng.choice(rest, size=min(count, len(rest)), replace=False)] = True
    return Layout(grid.reshape(rows, cols), start, goal, cell_size, name=f"random-{rows}x{cols}")


def _monotone_corridor(start: Cell, goal: Cell, rng: np.random.Generator) -> list[Cell]:
    """A random staircase of cells from start to goal that only steps towards the goal."""
    cell = start
    cells = [cell]
    while cell != goal:
        moves = []
        if cell[0] != goal[0]:
            moves.append((int(np.sign(goal[0] - cell[0])), 0))
        if cell[1] != goal[1]:
            moves.append((0, int(np.sign(goal[1] - cell[1]))))
        dr, dc = moves[rng.integers(len(moves))]
        cell = (cell[0] + dr, cell[1] + dc)
        cells.append(cell)
    return cells


def warehouse_layout(
    rows: int,
    cols: int,
    block: tuple[int, int] = (2, 4),
    aisle: int = 1,
    dock_rows: int = 2,
    seed: SeedLike = None,
    start: Cell | None = None,
    goal: Cell | None = None,
    cell_size: float = 1.0,
) -> Layout:
    """Shelf blocks of `block` (rows x cols) cells separated by aisles `aisle` cells wide, with `dock_rows` empty rows
    at the top and bottom for loading docks, the way pick-and-place warehouses are laid out.

    Start and goal default to random free cells in the top and bottom docks (the seed picks them); with no dock rows
    they default to the corners.
    """
    if block[0] < 1 or block[1] < 1:
        raise LayoutError(f"shelf blocks must be at least 1x1, got {block[0]}x{block[1]}")
    if aisle < 1:
        raise LayoutError(f"aisles must be at least 1 cell wide, got {aisle}")
    if dock_rows < 0 or 2 * dock_rows >= rows:
        raise LayoutError(f"{dock_rows} dock rows leave no storage area on a map {rows} rows high")
    rng = as_rng(seed)
    grid = np.zeros((rows, cols), dtype=bool)
    top, bottom = dock_rows, rows - dock_rows
    # Aisles run around every block, including a perimeter aisle so every shelf face is reachable; the block grid
    # is centred so leftover cells become wider outer aisles on both sides.
    n_r = (bottom - top - aisle) // (block[0] + aisle)
    n_c = (cols - aisle) // (block[1] + aisle)
    r0 = top + aisle + (bottom - top - aisle - n_r * (block[0] + aisle)) // 2
    c0 = aisle + (cols - aisle - n_c * (block[1] + aisle)) // 2
    for i in range(n_r):
        for j in range(n_c):
            r, c = r0 + i * (block[0] + aisle), c0 + j * (block[1] + aisle)
            grid[r:r + block[0], c:c + block[1]] = True
    if dock_rows > 0:
        top_free = [(rr, cc) for rr in range(top) for cc in range(cols)]
        bottom_free = [(rr, cc) for rr in range(bottom, rows) for cc in range(cols)]
        start = start if start is not None else top_free[rng.integers(len(top_free))]
        goal = goal if goal is not None else bottom_free[rng.integers(len(bottom_free))]
    else:
        start, goal = _corner_cells(rows, cols, start, goal)
    return Layout(grid, start, goal, cell_size, name=f"warehouse-{rows}x{cols}")


def random_task(layout: Layout, seed: SeedLike = None) -> Layout:
    """The same map with a start and a goal drawn uniformly among free cells that are connected and distinct."""
    rng = as_rng(seed)
    free = layout.free_cells()
    for _ in range(100):
        start = free[int(rng.integers(len(free)))]
        dist = distance_field(layout.obstacles, start)
        targets = [c for c in free if dist[c] not in (0, UNREACHABLE)]
        if targets:
            return layout.with_task(start, targets[int(rng.integers(len(targets)))])
    return layout  # every draw landed in an isolated cell: keep the map's own task, which is known to be valid
