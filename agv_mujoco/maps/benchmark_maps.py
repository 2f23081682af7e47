"""The field's public warehouse maps rebuilt from their parameters, cell for cell.

- MovingAI's ``warehouse-B-R-L-D-C`` (the MAPF benchmark's warehouses, Sturtevant's ``mapf`` set): a one-cell
  blocked border; inside it a free band of C rows above and below the shelves and a free margin M columns wide
  left and right (M = 25 for B = 10 and 50 for B = 20, the published maps; M = 5·B/2 in general); in between R rows
  of B shelf blocks, each block L cells long and D deep, with C free cells between blocks and between rows.  Width
  2 + 2M + B·L + (B−1)·C, height 2 + 2C + R·D + (R−1)·C: ``warehouse-10-20-10-2-1`` is 161 wide and 63 high with
  5,699 free cells.
- POGEMA's ``wfi_warehouse`` (the lifelong warehouse benchmark of POGEMA's benchmark paper, 33×46): 8 rows of 3
  shelves 10 cells long and 1 deep, every fourth row a free corridor; each shelf face cell (``$``) is a goal
  cell, the two 6-column bays left and right hold the start cells (``@``, 2 wide, beside ``!`` corridor columns).

Both are checked against the published files' sizes and free counts (and the POGEMA string's digest) in
tests/test_benchmark_maps.py.  Names: ``warehouse-10-20-10-2-1`` etc. and ``wfi_warehouse`` are map specs.
"""

from __future__ import annotations

import re

import numpy as np

from agv_mujoco.maps.formats import default_task
from agv_mujoco.maps.formats.pogema import PogemaMap
from agv_mujoco.maps.layout import Layout, LayoutError

MOVINGAI_WAREHOUSE = re.compile(r"warehouse-(\d+)-(\d+)-(\d+)-(\d+)-(\d+)")
WFI_WAREHOUSE = "wfi_warehouse"


def movingai_margin(blocks: int) -> int:
    """The free margin left and right of the shelves: 25 columns for 10 blocks, 50 for 20, as published."""
    return 5 * blocks // 2


def movingai_warehouse(blocks: int, block_rows: int, length: int, depth: int, corridor: int,
                       margin: int | None = None) -> Layout:
    """MovingAI's ``warehouse-B-R-L-D-C`` (B = `blocks` per row, R = `block_rows`, L = `length`, D = `depth`,
    C = `corridor`) with its default task (`default_task`)."""
    if min(blocks, block_rows, length, depth, corridor) < 1:
        raise LayoutError("warehouse-B-R-L-D-C takes positive integers")
    side = movingai_margin(blocks) if margin is None else margin
    height = 2 + 2 * corridor + block_rows * depth + (block_rows - 1) * corridor
    width = 2 + 2 * side + blocks * length + (blocks - 1) * corridor
    grid = np.zeros((height, width), dtype=bool)
    grid[[0, -1], :] = True
    grid[:, [0, -1]] = True
    for row in range(block_rows):
        top = 1 + corridor + row * (depth + corridor)
        for block in range(blocks):
            left = 1 + side + block * (length + corridor)
            grid[top:top + depth, left:left + length] = True
    start, goal = default_task(grid)
    return Layout(grid, start, goal, name=f"warehouse-{blocks}-{block_rows}-{length}-{depth}-{corridor}")


def wfi_warehouse_text(shelves_per_row: int = 3, shelf_rows: int = 8, shelf_length: int = 10,
                       start_bays: int = 2) -> str:
    """POGEMA's ``wfi_warehouse`` map string (the defaults give the published 33×46 map exactly).

    Columns: `start_bays` bays of ``!@@`` on the left, a ``!`` column, the shelf columns (shelves `shelf_length`
    long, one ``!`` column between them), a ``!`` column, the mirrored bays on the right.  Rows: a ``!`` corridor
    row, then per shelf row the face row above (``$``), the shelf (``#``), the face row below, and a ``!`` row.
    """
    shelf_span = shelves_per_row * shelf_length + shelves_per_row - 1
    left = "!@@" * start_bays + "!"
    right = "!" + "@@!" * start_bays

    def band(shelf: str) -> str:
        return left + "!".join([shelf * shelf_length] * shelves_per_row) + right

    corridor = "!" * (len(left) + shelf_span + len(right))
    rows = [corridor]
    for _ in range(shelf_rows):
        rows += [band("$"), band("#"), band("$"), corridor]
    return "\n".join(rows)


def wfi_warehouse() -> PogemaMap:
    return PogemaMap.parse(wfi_warehouse_text())


def benchmark_layout(name: str) -> Layout | None:
    """The layout a benchmark map name stands for, or None when `name` is not one."""
    if name == WFI_WAREHOUSE:
        return wfi_warehouse().layout(WFI_WAREHOUSE)
    match = MOVINGAI_WAREHOUSE.fullmatch(name)
    if match is None:
        return None
    return movingai_warehouse(*(int(v) for v in match.groups()))
