"""`GridWorld`: the paper's simulation, instant cell-to-cell moves with neighbours read straight from the map."""

from __future__ import annotations

import numpy as np

from agv_mujoco.layout import Cell, Layout
from agv_mujoco.planning import ACTION_DELTAS
from agv_mujoco.worlds.base import MoveResult, Sensed, World


class GridWorld(World):
    """Moves are instant and exact; a move into an obstacle or off the map is refused and the AGV stays."""

    name = "grid"

    def __init__(self) -> None:
        self._layout: Layout | None = None
        self._values: np.ndarray | None = None
        self._cell: Cell = (0, 0)

    def reset(self, layout: Layout, start: Cell, rng: np.random.Generator) -> None:
        if layout is not self._layout:
            # Pad the value map by one obstacle ring so that sensing needs no bounds checks.
            self._values = np.pad(layout.values(), 1, constant_values=-1)
            self._layout = layout
        self._cell = start

    @property
    def cell(self) -> Cell:
        return self._cell

    def sense(self) -> Sensed:
        r, c = self._cell[0] + 1, self._cell[1] + 1
        v = self._values
        return int(v[r - 1, c]), int(v[r + 1, c]), int(v[r, c - 1]), int(v[r, c + 1])

    def move(self, action: int) -> MoveResult:
        if self.sense()[action] == -1:
            return MoveResult(self._cell, True)
        dr, dc = ACTION_DELTAS[action]
        self._cell = (self._cell[0] + dr, self._cell[1] + dc)
        return MoveResult(self._cell, False)
