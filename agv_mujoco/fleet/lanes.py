"""What a cell sees of the lanes around it: the parity of its row and column and which cells one and two steps away
are free.  The learned guidance decides each cell's lane preferences from it (`agv_mujoco.fleet.planners.guided`),
and a fleet policy on the ``fleet-heuristic-lanes`` observation reads it for the cell its AGV stands in
(`agv_mujoco.fleet.observation`), so one network could learn lane conventions: a whole row of an aisle looks the
same, and rows of one parity can keep one direction.  It is the static map around the cell, nothing of one-way
streets or their costs.
"""

from __future__ import annotations

import numpy as np

from agv_mujoco.maps.layout import Layout

FEATURES = 10
"""Floats per `lane_features` row."""


def free_cells(layout: Layout) -> np.ndarray:
    """Flat indices of the free cells in reading order: the rows of preferences, features and move costs."""
    return np.flatnonzero(~layout.obstacles.ravel())


def lane_features(layout: Layout) -> np.ndarray:
    """(2 x free cells, `FEATURES`) float32, one row per decision: the horizontal preference of every free cell,
    then the vertical one.  A row holds the axis (0 horizontal, 1 vertical), the parity of the cell's line along
    it (its row for the horizontal decision, its column for the vertical one), then whether the cells one and two
    steps away are free (off the map is not): along the axis, backward then forward, then across it.  A whole row
    of an aisle so looks the same to its horizontal decision, and lanes can take one direction each."""
    free = np.pad(~layout.obstacles, 2)
    r, c = np.divmod(free_cells(layout), layout.cols)
    r, c = r + 2, c + 2

    def reach(dr: int, dc: int) -> list[np.ndarray]:
        return [free[r - dr, c - dc], free[r + dr, c + dc], free[r - 2 * dr, c - 2 * dc], free[r + 2 * dr, c + 2 * dc]]

    horizontal = np.stack([np.zeros_like(r), (r - 2) % 2, *reach(0, 1), *reach(1, 0)], axis=1)
    vertical = np.stack([np.ones_like(c), (c - 2) % 2, *reach(1, 0), *reach(0, 1)], axis=1)
    return np.concatenate([horizontal, vertical]).astype(np.float32)


CELL_FEATURES = 10
"""`cell_lane_features` per cell: row parity, column parity, then free one and two steps away (see there)."""


def cell_lane_features(layout: Layout) -> np.ndarray:
    """(rows x cols, `CELL_FEATURES`) float32 by flat cell: its row's parity, its column's, whether the cells one and
    two steps left, right, up and down are free (as `lane_features` orders them along and across its horizontal
    decision); zeros for a shelf or wall."""
    features = lane_features(layout)
    free = free_cells(layout)
    horizontal, vertical = features[:len(free)], features[len(free):]
    table = np.zeros((layout.rows * layout.cols, CELL_FEATURES), dtype=np.float32)
    table[free] = np.concatenate([horizontal[:, 1:2], vertical[:, 1:2], horizontal[:, 2:]], axis=1)
    return table
