"""`VectorGridWorld`: N grid worlds stepped as NumPy arrays, one call for all of them.

Each world's value map (-1 obstacle, 0 free, 1 goal) sits on a common canvas of shape (N, H + 2, W + 2), where
H x W is the largest map loaded so far, and every cell of the canvas that is not part of a world's own map is an
obstacle.  Padding with obstacles is exact, not an approximation: outside its map an AGV senses -1 and a move there
is refused, which is the grid world's rule for the boundary (`GridWorld`).  So maps of different sizes share one
canvas, and one gather senses all N neighbourhoods and one comparison tells every blocked move.  The canvas grows
(and is re-laid) when a larger map arrives.
"""

from __future__ import annotations

import numpy as np

from agv_mujoco.maps.layout import OBSTACLE, Cell, Layout
from agv_mujoco.maps.planning import ACTION_DELTAS

_DR = np.array([d[0] for d in ACTION_DELTAS])
_DC = np.array([d[1] for d in ACTION_DELTAS])


class VectorGridWorld:
    """N instant grid worlds; `row`, `col` (shape (N,)) are the AGVs' cells.  The same moves and senses as
    `GridWorld`, for all worlds at once."""

    def __init__(self, num_worlds: int) -> None:
        if num_worlds < 1:
            raise ValueError(f"a vector world needs at least one world, got {num_worlds}")
        self.num_worlds = num_worlds
        self.row = np.zeros(num_worlds, dtype=np.int64)
        self.col = np.zeros(num_worlds, dtype=np.int64)
        self._layouts: list[Layout | None] = [None] * num_worlds
        self._canvas = np.full((num_worlds, 3, 3), OBSTACLE, dtype=np.int8)
        self._lay_out_canvas(1, 1)

    def _lay_out_canvas(self, rows: int, cols: int) -> None:
        """Make room for rows x cols maps: a fresh canvas with every loaded map copied in, flat-index helpers."""
        old = self._canvas
        self._canvas = np.full((self.num_worlds, rows + 2, cols + 2), OBSTACLE, dtype=np.int8)
        h, w = min(old.shape[1], rows + 2), min(old.shape[2], cols + 2)
        self._canvas[:, :h, :w] = old[:, :h, :w]
        self._flat = self._canvas.reshape(-1)
        width = cols + 2
        self._base = np.arange(self.num_worlds, dtype=np.int64) * (rows + 2) * width
        self._width = width
        self._move_offsets = np.array([-width, width, -1, 1], dtype=np.int64)

    @property
    def capacity(self) -> tuple[int, int]:
        """The largest map (rows, cols) the canvas holds without growing."""
        return self._canvas.shape[1] - 2, self._canvas.shape[2] - 2

    def load(self, index: int, layout: Layout, start: Cell) -> None:
        """Put world `index` on `layout` with its AGV at `start` (a layout loaded already is not copied again)."""
        rows, cols = self.capacity
        if layout.rows > rows or layout.cols > cols:
            self._lay_out_canvas(max(rows, layout.rows), max(cols, layout.cols))
        if layout is not self._layouts[index]:
            self._canvas[index] = OBSTACLE
            self._canvas[index, 1 : layout.rows + 1, 1 : layout.cols + 1] = layout.values()
            self._layouts[index] = layout
        self.row[index], self.col[index] = start

    def _positions(self) -> np.ndarray:
        return self._base + (self.row + 1) * self._width + (self.col + 1)

    def sense(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The four neighbour values of every AGV in action order (up, down, left, right), each of shape (N,)."""
        values = self._flat[self._positions()[:, None] + self._move_offsets]
        return values[:, 0], values[:, 1], values[:, 2], values[:, 3]

    def move(self, actions: np.ndarray) -> np.ndarray:
        """Try action `actions[i]` in world i; returns which moves were refused (the AGV then stays)."""
        blocked = self._flat[self._positions() + self._move_offsets[actions]] == OBSTACLE
        moved = ~blocked
        self.row += _DR[actions] * moved
        self.col += _DC[actions] * moved
        return blocked
