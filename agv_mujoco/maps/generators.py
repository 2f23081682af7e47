"""Layout generators: random obstacle fields as in the paper, and warehouse floors of shelf blocks and aisles.

Every generator takes a seed or a `numpy.random.Generator`, so the same seed always gives the same map, and every
map it returns is a valid `Layout` (start and goal free and connected).
"""

from __future__ import annotations

import numpy as np

from agv_mujoco.maps.layout import Cell, Layout, LayoutError
from agv_mujoco.maps.planning import UNREACHABLE, distance_field, reachable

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


def check_warehouse(rows: int, cols: int, block: tuple[int, int], aisle: int, dock_rows: int) -> None:
    """Refuse (`LayoutError`) warehouse arguments for which not one shelf block with its aisles fits the map: the
    "warehouse" would be an empty floor."""
    if rows - 2 * dock_rows < block[0] + 2 * aisle or cols < block[1] + 2 * aisle:
        raise LayoutError(f"a {block[0]}x{block[1]} shelf block with {aisle}-cell aisles and {dock_rows} dock rows "
                          f"needs a map of at least {2 * dock_rows + block[0] + 2 * aisle}x{block[1] + 2 * aisle}, got "
                          f"{rows}x{cols}")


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
    they default to the corners.  On a map too small for one block with its aisles the layout has no shelves: the
    training mix and the held-out set draw a few such layouts at their smallest sizes and keep them, so that their
    layouts stay the published ones; a warehouse a user names is checked first (`check_warehouse`).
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


def u_trap_layout(rows: int, cols: int, seed: SeedLike = None, clutter: float = 0.05,
                  cell_size: float = 1.0) -> Layout:
    """A U-shaped shelf wall around the start whose closed side faces the goal, plus sparse clutter.

    The trap that defeats a goal-greedy planner: heading straight for the goal runs into the cup's bottom, and the
    way out leads away from the goal first.  The cup is 3-6 cells deep and 3-7 cells wide inside (clipped to the map);
    the map is then turned a random quarter and maybe mirrored, so the trap opens in any direction.  `clutter` is the
    density of single shelf cells added where they keep the goal reachable.
    """
    if rows < 8 or cols < 8:
        raise LayoutError(f"a U-trap needs a map of at least 8x8, got {rows}x{cols}")
    rng = as_rng(seed)
    turns, mirror = int(rng.integers(4)), bool(rng.integers(2))
    # Build it with the goal to the east in a frame that the final turn maps onto rows x cols.
    h, w = (rows, cols) if turns % 2 == 0 else (cols, rows)
    depth = min(int(rng.integers(3, 7)), w // 2 - 2)
    half = min(int(rng.integers(2, 4)), (h - 5) // 2)
    sr = int(rng.integers(half + 1, h - half - 1))
    bottom = int(rng.integers(depth + 1, w // 2 + 1))
    grid = np.zeros((h, w), dtype=bool)
    grid[sr - half - 1:sr + half + 2, bottom] = True
    for arm in (sr - half - 1, sr + half + 1):
        grid[arm, bottom - depth:bottom + 1] = True
    start = (sr, bottom - 1)
    goal = (int(rng.integers(h)), int(rng.integers(max(bottom + 2, 2 * w // 3), w)))
    grid = _add_clutter(grid, start, goal, clutter, rng)
    grid, start, goal = _turn(grid, start, goal, turns, mirror)
    return Layout(grid, start, goal, cell_size, name=f"utrap-{rows}x{cols}")


def _add_clutter(grid: np.ndarray, start: Cell, goal: Cell, density: float, rng: np.random.Generator) -> np.ndarray:
    free = [(int(r), int(c)) for r, c in zip(*np.nonzero(~grid), strict=True) if (r, c) not in (start, goal)]
    for index in rng.permutation(len(free))[:round(density * grid.size)]:
        cell = free[int(index)]
        grid[cell] = True
        if not reachable(grid, start, goal):
            grid[cell] = False
    return grid


def _turn(grid: np.ndarray, start: Cell, goal: Cell, turns: int, mirror: bool) -> tuple[np.ndarray, Cell, Cell]:
    """Rotate a grid by `turns` quarter turns counter-clockwise (then mirror left-right), carrying two cells along."""
    marks = np.zeros(grid.shape, dtype=np.int8)
    marks[start], marks[goal] = 1, 2
    grid, marks = np.rot90(grid, turns), np.rot90(marks, turns)
    if mirror:
        grid, marks = grid[:, ::-1], marks[:, ::-1]
    find = lambda value: tuple(int(v) for v in np.argwhere(marks == value)[0])  # noqa: E731
    return np.ascontiguousarray(grid), find(1), find(2)


def maze_layout(rows: int, cols: int, loops: float = 0.0, seed: SeedLike = None, cell_size: float = 1.0) -> Layout:
    """A maze of one-cell corridors (recursive backtracker on the even cells), start and goal in random corridor
    cells; `loops` is the fraction of the remaining inner walls knocked down afterwards (0: a perfect maze, where
    every pair of cells has exactly one path)."""
    if rows < 3 or cols < 3:
        raise LayoutError(f"a maze needs a map of at least 3x3, got {rows}x{cols}")
    if not 0.0 <= loops <= 1.0:
        raise LayoutError(f"maze loops must be in [0, 1], got {loops}")
    rng = as_rng(seed)
    grid = np.ones((rows, cols), dtype=bool)
    nodes = [(r, c) for r in range(0, rows, 2) for c in range(0, cols, 2)]
    grid[0, 0] = False
    stack, seen = [(0, 0)], {(0, 0)}
    while stack:
        r, c = stack[-1]
        options = [(r + dr, c + dc) for dr, dc in ((-2, 0), (2, 0), (0, -2), (0, 2))
                   if 0 <= r + dr < rows and 0 <= c + dc < cols and (r + dr, c + dc) not in seen]
        if not options:
            stack.pop()
            continue
        nr, nc = options[int(rng.integers(len(options)))]
        grid[(r + nr) // 2, (c + nc) // 2] = grid[nr, nc] = False
        seen.add((nr, nc))
        stack.append((nr, nc))
    walls = [(r, c) for r in range(rows) for c in range(cols) if grid[r, c] and (r % 2) != (c % 2)]
    for index in rng.permutation(len(walls))[:round(loops * len(walls))]:
        grid[walls[int(index)]] = False
    start, goal = (nodes[int(i)] for i in rng.choice(len(nodes), size=2, replace=False))
    return Layout(grid, start, goal, cell_size, name=f"maze-{rows}x{cols}")


TRAP_SHARES = (0.2, 0.2)
"""(U-trap, maze) shares of ``mix:A-B:traps`` layouts when the spec names none."""


def mixed_layout(min_side: int = 10, max_side: int = 30, traps: tuple[float, float] | None = None,
                 seed: SeedLike = None, cell_size: float = 1.0) -> Layout:
    """One layout from the generalist's training mix: half warehouses with varied shelf blocks (1-3 x 2-6 cells),
    aisles (1-2) and docks (0-2 rows), half random fields at 10-30 % density; each side drawn in
    [min_side, max_side].  Start and goal are the generator's; training draws random tasks on top.

    With `traps` = (U-trap share, maze share) (``mix:10-30:traps`` is (0.2, 0.2), ``mix:10-30:traps:maze=0.4``
    (0.2, 0.4)) that share of the layouts are U-traps with their own task (start in the cup) and perfect mazes, and
    every other layout comes with a random task already: train it with ``--task fixed`` so the U-traps keep the
    start that makes them traps.  One uniform draw picks the kind, so the shares change only which kind a draw
    gives, and (0.2, 0.2) draws exactly what ``mix:10-30:traps`` always drew."""
    if not 8 <= min_side <= max_side:
        raise LayoutError(f"mixed layouts need 8 <= min side <= max side, got {min_side}..{max_side}")
    if traps is not None and not (min(traps) >= 0.0 and sum(traps) <= 1.0):
        raise LayoutError(f"the U-trap and maze shares must be at least 0 and add up to at most 1, got {traps}")
    rng = as_rng(seed)
    if traps is not None:
        utraps, mazes = traps
        kind = rng.random()
        if kind < utraps:
            side = int(rng.integers(min_side, max_side + 1))
            return u_trap_layout(side, side, seed=rng, cell_size=cell_size)
        if kind < utraps + mazes:
            side = int(rng.integers(min_side, max_side + 1))
            return random_task(maze_layout(side, side, seed=rng, cell_size=cell_size), rng)
        return random_task(mixed_layout(min_side, max_side, seed=rng, cell_size=cell_size), rng)
    rows, cols = (int(v) for v in rng.integers(min_side, max_side + 1, size=2))
    if rng.random() < 0.5:
        block = (int(rng.integers(1, 4)), int(rng.integers(2, 7)))
        aisle, docks = int(rng.integers(1, 3)), int(rng.integers(0, 3))
        docks = min(docks, (rows - 1) // 2 - 1)
        return warehouse_layout(rows, cols, block, aisle, max(docks, 0), seed=rng, cell_size=cell_size)
    return random_layout(rows, cols, float(rng.uniform(0.1, 0.3)), seed=rng, cell_size=cell_size)
