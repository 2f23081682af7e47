"""The moving obstacles' outlines on the floor, as both worlds use them: which cells a body covers (the grid world's
occupancy), how far the AGV is from it (near misses; contacts on the grid), where a ray meets it.

A pedestrian is a disk (`PERSON_RADIUS`), a forklift a rectangle `FORKLIFT_SIZE` oriented along its travel; the
physical world gives them the same outlines as collision geometry (a cylinder, a box), so the two worlds agree on
what touches what. The AGV is a disk of `AGV_RADIUS`, the half diagonal of its chassis.
"""

from __future__ import annotations

import math

import numpy as np

from agv_mujoco.maps.layout import Layout

PERSON = 0
FORKLIFT = 1
KIND_NAMES = ("person", "forklift")
PERSON_RADIUS = 0.25
"""A walking person's footprint (m): shoulders about 0.5 m wide."""
FORKLIFT_SIZE = (1.4, 0.7)
"""A compact warehouse forklift's footprint (m), length along its travel x width, forks included; scaled down with
cells under 1 m so it still fits an aisle."""
AGV_RADIUS = 0.31
"""The AGV's footprint radius (m) for distances: the half diagonal of its 0.5 x 0.36 m chassis (agv.xml)."""


def half_extents(kinds: np.ndarray, cell_size: float) -> np.ndarray:
    """(B, 2) half length and half width of each body (a person's are both its radius)."""
    scale = min(1.0, cell_size)
    out = np.empty((len(kinds), 2))
    out[kinds == PERSON] = PERSON_RADIUS
    out[kinds == FORKLIFT] = (FORKLIFT_SIZE[0] / 2 * scale, FORKLIFT_SIZE[1] / 2 * scale)
    return out


def distances(point: tuple[float, float] | np.ndarray, kinds: np.ndarray, xy: np.ndarray, yaw: np.ndarray,
              half: np.ndarray, radius: float = AGV_RADIUS) -> np.ndarray:
    """(B,) distance (m) from a disk of `radius` at `point` to each body's outline, <= 0 where they overlap; for N
    points (N, 2), (N, B)."""
    point = np.asarray(point, dtype=float)
    dx, dy = point[..., 0, None] - xy[:, 0], point[..., 1, None] - xy[:, 1]
    c, s = np.cos(yaw), np.sin(yaw)
    along, across = np.abs(c * dx + s * dy), np.abs(-s * dx + c * dy)
    box = np.hypot(np.maximum(along - half[:, 0], 0.0), np.maximum(across - half[:, 1], 0.0))
    disk = np.hypot(dx, dy) - half[:, 0]
    return np.where(kinds == PERSON, disk, box) - radius


def covered_cells(layout: Layout, kinds: np.ndarray, xy: np.ndarray, yaw: np.ndarray,
                  half: np.ndarray) -> np.ndarray:
    """(rows, cols) bool: the cells whose square a body's outline overlaps (an open overlap: touching an edge does
    not count), off-map parts dropped."""
    s = layout.cell_size
    rows, cols = layout.shape
    out = np.zeros((rows, cols), dtype=bool)
    for kind, (x, y), angle, (hl, hw) in zip(kinds, xy, yaw, half, strict=True):
        reach = max(hl, hw) if kind == PERSON else math.hypot(hl, hw)
        c0, c1 = max(0, math.floor((x - reach) / s)), min(cols - 1, math.floor((x + reach) / s))
        y0, y1 = math.floor((y - reach) / s), math.floor((y + reach) / s)
        r0, r1 = max(0, rows - 1 - y1), min(rows - 1, rows - 1 - y0)
        if c0 > c1 or r0 > r1:
            continue
        cc, rr = np.meshgrid(np.arange(c0, c1 + 1), np.arange(r0, r1 + 1))
        cx, cy = (cc + 0.5) * s, (rows - rr - 0.5) * s
        if kind == PERSON:
            gap = np.hypot(np.maximum(np.abs(cx - x) - s / 2, 0.0), np.maximum(np.abs(cy - y) - s / 2, 0.0))
            hit = gap < hl
        else:
            hit = _box_overlaps_squares(x, y, angle, hl, hw, cx, cy, s / 2)
        out[rr[hit], cc[hit]] = True
    return out


def _box_overlaps_squares(x: float, y: float, yaw: float, hl: float, hw: float, cx: np.ndarray, cy: np.ndarray,
                          h: float) -> np.ndarray:
    """Separating-axis test of one oriented rectangle against axis-aligned squares of half side `h`."""
    c, s = math.cos(yaw), math.sin(yaw)
    dx, dy = cx - x, cy - y
    # Axes of the squares (world x, y): the rectangle's projected half extent on each.
    rx, ry = abs(c) * hl + abs(s) * hw, abs(s) * hl + abs(c) * hw
    ok = (np.abs(dx) < rx + h) & (np.abs(dy) < ry + h)
    # Axes of the rectangle: the square's projected half extent is h (|c| + |s|).
    sq = h * (abs(c) + abs(s))
    ok &= np.abs(c * dx + s * dy) < hl + sq
    ok &= np.abs(-s * dx + c * dy) < hw + sq
    return ok


def ray_hits(origin: tuple[float, float], angles: np.ndarray, kinds: np.ndarray, xy: np.ndarray, yaw: np.ndarray,
             half: np.ndarray, start: float = 0.0) -> np.ndarray:
    """(beams,) distance (m) along each ray from `origin` at which it first meets a body's outline at or beyond
    `start` (a sensor mounted that far out), inf where it meets none: what the physical world's rays report of the
    same colliders (a person's cylinder, a forklift's box)."""
    out = np.full(len(angles), np.inf)
    if len(kinds) == 0:
        return out
    dx, dy = np.cos(angles)[:, None], np.sin(angles)[:, None]
    ox, oy = origin[0] - xy[None, :, 0], origin[1] - xy[None, :, 1]
    # Disks: |o + t d|^2 = r^2.
    r = half[None, :, 0]
    b = ox * dx + oy * dy
    disc = b * b - (ox * ox + oy * oy - r * r)
    root = np.sqrt(np.maximum(disc, 0.0))
    near = -b - root
    t_disk = np.where((disc >= 0) & (near >= start), near, np.inf)
    # Rectangles: slabs in each body's frame.
    c, s = np.cos(yaw)[None, :], np.sin(yaw)[None, :]
    lo = np.stack([c * ox + s * oy, -s * ox + c * oy])  # origin in body frame, (2, beams, B)
    ld = np.stack([c * dx + s * dy, -s * dx + c * dy])
    ld = np.where(np.abs(ld) < 1e-12, 1e-12, ld)
    ext = np.stack([half[None, :, 0], half[None, :, 1]])
    t1, t2 = (-ext - lo) / ld, (ext - lo) / ld
    enter = np.minimum(t1, t2).max(axis=0)
    leave = np.maximum(t1, t2).min(axis=0)
    t_box = np.where((enter <= leave) & (enter >= start), enter, np.inf)
    t = np.where(kinds[None, :] == PERSON, t_disk, t_box)
    return t.min(axis=1)
