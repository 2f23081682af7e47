"""The planar LiDAR's geometry, shared by both worlds and the MDP: beam angles, exact casting on the grid, and the
occupancy window a scan reveals.

Units are cells (one cell = 1) here; the worlds report metres and divide by the cell size.  Beams are world-aligned:
beam i points at angle (i + 1/2) * 2 pi / N counter-clockwise from +x (east).  The half-beam offset is deliberate:
with N = 32 no beam passes closer than 0.07 cells to a grid corner within the local window (whole-beam angles send
the 45-degree beams exactly through corners, where "which cell did it hit" has no answer), so a pose error of a few
centimetres on the physical AGV never changes which cell a beam reports.  The physical LiDAR casts the same
world-aligned beams from its real position (the scan resampled into the map frame by the heading, as a robot does
with its localisation), so the grid agent, which has no heading, and the physical AGV see the same thing.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

WINDOW_OBSTACLE = -1.0
WINDOW_UNKNOWN = 0.0
WINDOW_FREE = 0.5
WINDOW_GOAL = 1.0
"""Values of a local-window cell: a beam ended in it, no beam reached it, a beam passed through it, the goal."""

SAMPLE_STEP = 0.05
"""Spacing (cells) of the points along a beam that mark the cells it passed through as free."""

HIT_NUDGE = 1e-3
"""A hit point lies on a cell face; moving it this far (cells) along the beam puts it inside the cell that was hit."""


@dataclass(frozen=True)
class Scan:
    """One LiDAR sweep as a world reports it, in the world frame (metres, radians).

    `origin` is where the beams start (the sensor site, x and y), `angles` the world direction of each beam,
    `ranges` the distance to the first physical surface or `max_range` when nothing lies closer, `heading` the
    AGV's yaw (0 on the grid, whose agent has none), so a viewer can show the scan in the sensor's own frame.
    """

    origin: tuple[float, float]
    angles: np.ndarray
    ranges: np.ndarray
    max_range: float
    heading: float = 0.0

    def body_angles(self) -> np.ndarray:
        """The beam angles in the sensor's frame (what a LaserScan message carries)."""
        return np.mod(self.angles - self.heading + np.pi, 2 * np.pi) - np.pi


def beam_angles(beams: int) -> np.ndarray:
    """World angle of each beam: (i + 1/2) 2 pi / N, counter-clockwise from +x."""
    if beams < 4:
        raise ValueError(f"a LiDAR needs at least 4 beams, got {beams}")
    return (np.arange(beams) + 0.5) * (2 * np.pi / beams)


@lru_cache(maxsize=16)
def beam_cells(beams: int, max_range: float) -> tuple[np.ndarray, np.ndarray]:
    """For a beam from a cell centre: the cells it enters, as (row, col) offsets, and the distance at which it
    enters each, padded to one length per beam (distance inf past the range).  Shape (beams, L, 2) and (beams, L).

    Cells are unit boxes centred on integer offsets; the beam from (0, 0) crosses the face x = k - 1/2 (or y) at
    t = (k - 1/2) / |cos| (or / |sin|), and each crossing enters the next cell along that axis (exact, no stepping).
    """
    per_beam = []
    for theta in beam_angles(beams):
        dx, dy = np.cos(theta), np.sin(theta)
        crossings = []
        for axis, d in ((1, dx), (0, dy)):
            if abs(d) < 1e-12:
                continue
            k = 1
            while (t := (k - 0.5) / abs(d)) < max_range:
                crossings.append((t, axis))
                k += 1
        crossings.sort()
        row, col, cells = 0, 0, []
        for t, axis in crossings:
            if axis == 1:
                col += 1 if dx > 0 else -1
            else:
                row += -1 if dy > 0 else 1  # y grows upwards, against the row
            cells.append((row, col, t))
        per_beam.append(cells)
    length = max(len(c) for c in per_beam)
    offsets = np.zeros((beams, length, 2), dtype=np.int64)
    enter = np.full((beams, length), np.inf)
    for b, cells in enumerate(per_beam):
        for j, (row, col, t) in enumerate(cells):
            offsets[b, j] = (row, col)
            enter[b, j] = t
    return offsets, enter


def cast_on_grid(obstacles: np.ndarray, cell: tuple[int, int], beams: int, max_range: float) -> np.ndarray:
    """Exact ranges (cells) from the centre of `cell`: the distance at which each beam enters its first obstacle
    cell or leaves the map (the map is walled), `max_range` when that is farther."""
    offsets, enter = beam_cells(beams, max_range)
    rows, cols = obstacles.shape
    r = cell[0] + offsets[..., 0]
    c = cell[1] + offsets[..., 1]
    inside = (r >= 0) & (r < rows) & (c >= 0) & (c < cols)
    blocked = ~inside
    blocked[inside] = obstacles[r[inside], c[inside]]
    blocked &= np.isfinite(enter)
    first = np.argmax(blocked, axis=1)
    hit = blocked[np.arange(beams), first]
    return np.where(hit, enter[np.arange(beams), first], max_range)


def _window_samples(
    origin: tuple[float, float], angles: np.ndarray, size: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Distances of the sample points along every beam, the flat window index of each and whether it lies inside;
    cached for the grid's zero origin, where a step would otherwise spend most of its time here."""
    if origin == (0.0, 0.0) or origin == (0, 0):
        return _centred_samples(len(angles), float(angles[0]), size)
    return _samples(origin, angles, size)


@lru_cache(maxsize=16)
def _centred_samples(beams: int, first_angle: float, size: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    angles = first_angle + np.arange(beams) * (2 * np.pi / beams)
    return _samples((0.0, 0.0), angles, size)


def _samples(origin: tuple[float, float], angles: np.ndarray, size: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    half = size // 2
    t = np.arange(0.0, (half + 1) * np.sqrt(2) + SAMPLE_STEP, SAMPLE_STEP)
    cols = np.floor(origin[0] + t[None, :] * np.cos(angles)[:, None] + 0.5).astype(np.int64)
    rows = -np.floor(origin[1] + t[None, :] * np.sin(angles)[:, None] + 0.5).astype(np.int64)
    inside = (np.abs(rows) <= half) & (np.abs(cols) <= half)
    flat = np.where(inside, (rows + half) * size + cols + half, 0)
    return t, flat, inside


AMBIGUOUS_GAP = 0.25
"""Face crossings of one beam closer than this (cells) are one ambiguous cluster (see `read_hits`).  Why this value:
the gaps between successive face crossings of the 32 beams from a cell centre are 0.022, 0.054, 0.141, 0.155,
0.201, then 0.304 cells and more, so 0.25 puts every corner-grazing pair in a cluster and leaves the next gap
0.05 cells clear on both sides; a noisy range must then be off by more than 0.125 cells (2.5 sigma of 5 cm noise
on 1 m cells) to be read at a face of another cluster."""


@dataclass(frozen=True)
class HitReading:
    """What one scan tells about the cells, beam by beam, in cell units: each beam passed freely through every point
    closer than `reach`, and, where `hit` is set, entered an obstacle cell at `reach`."""

    reach: np.ndarray
    hit: np.ndarray


def _face_crossings(origin: tuple[float, float], angles: np.ndarray, limit: float) -> np.ndarray:
    """(beams, F) distances, sorted, at which each beam from `origin` (inside its cell, |x|, |y| < 1/2) crosses a
    cell face, up to `limit`; inf pads."""
    steps = np.arange(int(np.ceil(limit)) + 2) + 0.5  # faces at +-(j + 1/2) from the cell centre
    per_axis = []
    for start, direction in ((origin[0], np.cos(angles)), (origin[1], np.sin(angles))):
        moving = np.abs(direction) > 1e-9
        d = np.where(moving, direction, 1.0)[:, None]
        t = (np.sign(d) * steps[None, :] - start) / d
        per_axis.append(np.where(moving[:, None] & (t > 0) & (t <= limit), t, np.inf))
    return np.sort(np.concatenate(per_axis, axis=1), axis=1)


def read_hits(origin: tuple[float, float], angles: np.ndarray, ranges: np.ndarray, max_range: float) -> HitReading:
    """The cell evidence of a scan (cell units; `origin` as in `local_window`), read the same way from an exact scan
    and from a noisy one.

    Shelves and walls are whole cells, so a true hit lies on a cell face: each hit is read at the face crossing of
    its beam nearest to the measured range, which a range error smaller than half the gap to the next crossing does
    not change.  Near a cell corner two crossings lie closer than any noise allows to tell apart (a beam entering
    the cell beside the corner, or the one diagonally beyond it): crossings closer than `AMBIGUOUS_GAP` form a
    cluster, and a hit read in a cluster of several crossings marks no obstacle, only the free way up to the
    cluster, since either of its cells may be the one hit.  For the same reason the last `AMBIGUOUS_GAP` before
    `max_range` is not used: a hit there may read as a miss (a range pushed past the limit), and a miss as a free
    way through the cell where the hit was.  Exact and noisy ranges therefore give the same evidence unless the
    noise exceeds AMBIGUOUS_GAP / 2."""
    ranges = np.asarray(ranges, dtype=np.float64)
    usable = max_range - AMBIGUOUS_GAP
    reach = np.full(ranges.shape, usable)
    hit = np.zeros(ranges.shape, dtype=bool)
    measured = ranges < max_range
    if not measured.any():
        return HitReading(reach, hit)
    crossings = _face_crossings(origin, angles[measured], max_range + AMBIGUOUS_GAP)
    r = ranges[measured]
    nearest = np.argmin(np.abs(crossings - r[:, None]), axis=1)
    gaps = np.diff(np.where(np.isfinite(crossings), crossings, np.finfo(np.float64).max), axis=1)
    cluster = np.concatenate([np.zeros((len(r), 1), dtype=np.int64), np.cumsum(gaps >= AMBIGUOUS_GAP, axis=1)], axis=1)
    members = (cluster == cluster[np.arange(len(r)), nearest][:, None]) & np.isfinite(crossings)
    first = np.where(members, crossings, np.inf).min(axis=1)
    inside = first < usable
    reach[measured] = np.where(inside, first, usable)
    hit[measured] = inside & (members.sum(axis=1) == 1)
    return HitReading(reach, hit)


def local_window(
    origin: tuple[float, float],
    reading: HitReading,
    angles: np.ndarray,
    size: int,
    goal_offset: tuple[int, int] | None,
) -> np.ndarray:
    """The `size` x `size` occupancy window centred on the AGV's cell, world-aligned (row 0 is north, like the map),
    from one scan's `read_hits` evidence in cell units.

    `origin` is the sensor's offset (x right, y up, cells) from the centre of the AGV's cell: 0 on the grid, a few
    hundredths on the physical AGV.  A cell holding a beam's hit point (nudged into the surface) is an obstacle;
    a cell holding a sample point closer than the beam's reach is free; the rest is unknown.  `goal_offset` (row,
    col from the AGV) marks the goal when it lies inside the window, since the AGV knows where it is sent.
    """
    half = size // 2
    window = np.full((size, size), WINDOW_UNKNOWN, dtype=np.float32)
    t, flat, inside = _window_samples(origin, angles, size)
    keep = inside & (t[None, :] < reading.reach[:, None])
    window.ravel()[flat[keep]] = WINDOW_FREE
    hits = reading.hit
    end = reading.reach[hits] + HIT_NUDGE
    hc = np.floor(origin[0] + end * np.cos(angles[hits]) + 0.5).astype(np.int64)
    hr = -np.floor(origin[1] + end * np.sin(angles[hits]) + 0.5).astype(np.int64)
    inside = (np.abs(hr) <= half) & (np.abs(hc) <= half)
    window[hr[inside] + half, hc[inside] + half] = WINDOW_OBSTACLE
    if goal_offset is not None and abs(goal_offset[0]) <= half and abs(goal_offset[1]) <= half:
        window[goal_offset[0] + half, goal_offset[1] + half] = WINDOW_GOAL
    return window


def cast_rays(obstacles: np.ndarray, origin: tuple[float, float], angles: np.ndarray, max_range: float) -> np.ndarray:
    """Exact ranges (cells) of beams from any point `origin` (x, y in cells, the map's world frame: x = col,
    y = rows - row, so a cell centre is (col + 1/2, rows - row - 1/2)) in the world directions `angles`, against the
    obstacle cells and the walls around the map; `max_range` where nothing lies closer.  A grid traversal
    (Amanatides and Woo), every beam at once: the grid's error model casts from the true pose in the directions
    the AGV believes (`worlds.grid`), and the scan matcher's tests cast known scans."""
    rows, cols = obstacles.shape
    angles = np.asarray(angles, dtype=np.float64)
    dx, dy = np.cos(angles), np.sin(angles)
    x0, y0 = float(origin[0]), float(origin[1])
    col = np.full(angles.shape, int(np.floor(x0)))
    row = np.full(angles.shape, rows - 1 - int(np.floor(y0)))
    step_c = np.where(dx > 0, 1, -1)
    step_r = np.where(dy > 0, -1, 1)  # y grows upwards, against the row
    with np.errstate(divide="ignore"):
        inv_x = np.where(np.abs(dx) > 1e-12, 1.0 / np.abs(dx), np.inf)
        inv_y = np.where(np.abs(dy) > 1e-12, 1.0 / np.abs(dy), np.inf)
    fx, fy = x0 - np.floor(x0), y0 - np.floor(y0)
    t_x = np.where(dx > 0, 1.0 - fx, fx) * inv_x  # distance to the first vertical face
    t_y = np.where(dy > 0, 1.0 - fy, fy) * inv_y
    ranges = np.full(angles.shape, float(max_range))
    live = np.ones(angles.shape, dtype=bool)
    for _ in range(2 * (int(np.ceil(max_range)) + 2)):
        along_x = t_x < t_y
        t = np.where(along_x, t_x, t_y)
        col = np.where(along_x, col + step_c, col)
        row = np.where(along_x, row, row + step_r)
        t_x = np.where(along_x, t_x + inv_x, t_x)
        t_y = np.where(along_x, t_y, t_y + inv_y)
        inside = (row >= 0) & (row < rows) & (col >= 0) & (col < cols)
        hit = ~inside
        hit[inside] = obstacles[row[inside], col[inside]]
        now = live & hit & (t < max_range)
        ranges[now] = t[now]
        live &= ~hit & (t < max_range)
        if not live.any():
            break
    return ranges
