"""Top-down pictures of a layout with the AGV, the goal and a path: for `rgb_array` rendering and `agv map show`."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from agv_mujoco.core.atomic import atomic_write
from agv_mujoco.maps.layout import Cell, Layout

FREE_RGB = (245, 245, 240)
OBSTACLE_RGB = (40, 44, 52)
PATH_RGB = (120, 190, 120)
GOAL_RGB = (240, 190, 30)
START_RGB = (90, 140, 220)
AGV_RGB = (210, 40, 40)


def top_down(
    layout: Layout, agv: Cell | None = None, path: Sequence[Cell] = (), pixels_per_cell: int = 16
) -> np.ndarray:
    """An (H, W, 3) uint8 picture: obstacles dark, the path green, start blue, goal yellow, the AGV red."""
    img = np.empty((layout.rows, layout.cols, 3), dtype=np.uint8)
    img[:] = FREE_RGB
    img[layout.obstacles] = OBSTACLE_RGB
    for cell in path:
        img[cell] = PATH_RGB
    img[layout.start] = START_RGB
    img[layout.goal] = GOAL_RGB
    if agv is not None:
        img[agv] = AGV_RGB
    big = np.repeat(np.repeat(img, pixels_per_cell, axis=0), pixels_per_cell, axis=1)
    if pixels_per_cell >= 4:  # thin grid lines make cells countable
        big[::pixels_per_cell, :] = (big[::pixels_per_cell, :] * 0.85).astype(np.uint8)
        big[:, ::pixels_per_cell] = (big[:, ::pixels_per_cell] * 0.85).astype(np.uint8)
    return big


def save_png(image: np.ndarray, path: str | Path) -> None:
    from PIL import Image

    with atomic_write(path, "wb") as fh:
        Image.fromarray(image).save(fh, format="PNG")


def ascii_map(layout: Layout, agv: Cell | None = None, path: Sequence[Cell] = ()) -> str:
    """The map text with the path drawn as '*' and the AGV as 'A'."""
    rows = [list(line) for line in layout.to_text().splitlines()]
    for r, c in path:
        if rows[r][c] == ".":
            rows[r][c] = "*"
    if agv is not None:
        rows[agv[0]][agv[1]] = "A"
    return "\n".join("".join(row) for row in rows) + "\n"
