"""`GridWorld`: the paper's simulation, instant cell-to-cell moves with neighbours read straight from the map."""

from __future__ import annotations

import numpy as np

from agv_mujoco.maps.layout import Cell, Layout
from agv_mujoco.maps.planning import ACTION_DELTAS
from agv_mujoco.maps.scan import Scan, beam_angles, cast_on_grid
from agv_mujoco.worlds.base import MoveResult, Sensed, World


class GridWorld(World):
    """Moves are instant and exact; a move into an obstacle or off the map is refused and the AGV stays."""

    name = "grid"

    def __init__(self) -> None:
        self._layout: Layout | None = None
        self._values: list[list[int]] = []
        self._cell: Cell = (0, 0)
        self.last_scan: Scan | None = None

    def reset(self, layout: Layout, start: Cell, rng: np.random.Generator) -> None:
        if layout is not self._layout:
            # Pad the value map by one obstacle ring so that sensing needs no bounds checks.
            # Nested lists: indexing them is several times cheaper than indexing numpy scalars, and a step is hot.
            self._values = np.pad(layout.values(), 1, constant_values=-1).tolist()
            self._layout = layout
        self._cell = start

    @property
    def cell(self) -> Cell:
        return self._cell

    def sense(self) -> Sensed:
        r, c = self._cell[0] + 1, self._cell[1] + 1
        v = self._values
        return v[r - 1][c], v[r + 1][c], v[r][c - 1], v[r][c + 1]

    def scan(self, beams: int, max_range: float) -> Scan:
        self.last_scan = grid_scan(self._layout, self._cell, beams, max_range)
        return self.last_scan

    def move(self, action: int) -> MoveResult:
        dr, dc = ACTION_DELTAS[action]
        target = (self._cell[0] + dr, self._cell[1] + dc)
        if self._values[target[0] + 1][target[1] + 1] == -1:
            return MoveResult(self._cell, True)
        self._cell = target
        return MoveResult(self._cell, False)


def grid_scan(layout: Layout, cell: Cell, beams: int, max_range: float) -> Scan:
    """The grid's LiDAR (`GridWorld.scan`, `GridVectorEnv`): exact ray casting from the cell centre against the
    shelf cells and the walls around the map; `max_range` in metres."""
    s = layout.cell_size
    ranges = cast_on_grid(layout.obstacles, cell, beams, max_range / s) * s
    return Scan(layout.centre(cell), beam_angles(beams), ranges, max_range)
