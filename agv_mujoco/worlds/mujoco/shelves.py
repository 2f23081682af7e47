"""Shelf geometry without MuJoCo: the collider rectangles a layout's obstacle cells merge into, and the shelf meshes.

Colliders are few large boxes (each adjacent run of shelf cells merged) because MuJoCo's collision cost grows with
the number of geoms near the AGV, and box-box tests are far cheaper than mesh tests (~25 % of a step, measured).
The meshes are what a camera sees; they never collide.  All racks of a map are one mesh per part (three geoms in
all) because every geom costs work at every physics step, collider or not (kinematics, and the rangefinder rays
test every geom): a geom per rack part and cell, 540 on paper-30, stepped it at ~20k steps/s against ~30k for three.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import trimesh

SHELF_HEIGHT = 2.0
"""Metres. Taller than every rangefinder ray and than the AGV, so the colliders are what the sensors see."""


@dataclass(frozen=True)
class CellRect:
    """Cells ``row0 <= r < row1``, ``col0 <= c < col1``: one merged collider box."""

    row0: int
    col0: int
    row1: int
    col1: int

    def cells(self) -> list[tuple[int, int]]:
        return [(r, c) for r in range(self.row0, self.row1) for c in range(self.col0, self.col1)]


def merge_cells(obstacles: np.ndarray) -> list[CellRect]:
    """Cover exactly the True cells with disjoint rectangles, greedily: widest run in a row, then as far down as the
    whole run stays True. Not minimal, but within a few boxes of it on warehouse maps and linear in the map area."""
    todo = np.array(obstacles, dtype=bool)
    rows, cols = todo.shape
    rects: list[CellRect] = []
    for r in range(rows):
        c = 0
        while c < cols:
            if not todo[r, c]:
                c += 1
                continue
            c1 = c
            while c1 < cols and todo[r, c1]:
                c1 += 1
            r1 = r + 1
            while r1 < rows and todo[r1, c:c1].all():
                r1 += 1
            todo[r:r1, c:c1] = False
            rects.append(CellRect(r, c, r1, c1))
            c = c1
    return rects


def _boxes(parts: list[tuple[tuple[float, float, float], tuple[float, float, float]]]) -> trimesh.Trimesh:
    """One mesh from (extents, centre) boxes."""
    meshes = [trimesh.creation.box(extents=ext, transform=trimesh.transformations.translation_matrix(ctr))
              for ext, ctr in parts]
    return trimesh.util.concatenate(meshes)


@lru_cache(maxsize=8)
def rack_meshes(cell_size: float) -> dict[str, trimesh.Trimesh]:
    """A pallet rack filling one cell, centred on the cell with z from the floor: 'frame' (four uprights), 'boards'
    (four levels) and 'goods' (a carton on each of the lower three). Separate meshes so each gets its own
    material; eleven boxes in all, because a CPU renderer pays for every triangle of every rack on the map.
    Cached per cell size: every rack of every world is a copy of these."""
    half = cell_size / 2
    post = 0.06
    inset = half - 0.03 - post / 2  # posts stand 3 cm inside the cell, so the collider face is what rays hit first
    span = 2 * inset + post
    levels = (0.12, 0.7, 1.3, 1.9)
    frame = [((post, post, SHELF_HEIGHT), (sx * inset, sy * inset, SHELF_HEIGHT / 2))
             for sx in (-1, 1) for sy in (-1, 1)]
    boards = [((span, span, 0.03), (0, 0, z)) for z in levels]
    goods = []
    for i, z in enumerate(levels[:-1]):
        # Carton sizes vary by level so that a row of racks does not look stamped.
        w, d, h = (0.7 - 0.15 * i) * cell_size, (0.55 + 0.1 * (i % 2)) * cell_size, 0.3 + 0.08 * i
        goods.append(((w, d, h), ((i - 1) * 0.08 * cell_size, 0, z + 0.015 + h / 2)))
    return {"frame": _boxes(frame), "boards": _boxes(boards), "goods": _boxes(goods)}


def tiled_racks(obstacles: np.ndarray, cell_size: float) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """One (vertices, faces) mesh per rack part holding a rack on every True cell, in world coordinates
    (x = (col + 1/2) s, y = (rows - row - 1/2) s). Tiled with numpy, so a new map costs no trimesh work."""
    rows = obstacles.shape[0]
    r, c = np.nonzero(obstacles)
    offsets = np.stack([(c + 0.5) * cell_size, (rows - r - 0.5) * cell_size, np.zeros(len(r))], axis=1)
    out = {}
    for part, mesh in rack_meshes(cell_size).items():
        verts = np.asarray(mesh.vertices)
        faces = np.asarray(mesh.faces)
        out[part] = ((verts[None, :, :] + offsets[:, None, :]).reshape(-1, 3),
                     (faces[None, :, :] + (np.arange(len(r)) * len(verts))[:, None, None]).reshape(-1, 3))
    return out
