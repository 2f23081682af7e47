"""Scan matching against the AGV's own scans of the episode: the correction of the ``odometry+scan`` localisation.

An AGV on a layout it has no map of still has what it has scanned so far.  As the front end of 2-D SLAM does
(Hector SLAM's scan-to-map Gauss-Newton, Cartographer's correlative search), each new LiDAR sweep is matched
against the map drawn from the earlier sweeps of the episode, each registered at the pose the matcher found for
it, and the pose that makes the new sweep fit best becomes the estimate; then the sweep is added to the map.

- **The map** is the hits of the earlier sweeps, each with the normal of the surface it lies on (from its
  neighbours in its sweep), and, on a fine grid (`RESOLUTION`), which of them lies nearest to each node (within
  `REACH`).  A hit within `redundancy` (the sensor's noise and the grid's resolution) of a mapped one is another
  observation of it and is averaged in, position and normal: a wall seen again adds no hits, and the noise of
  repeated observations averages out instead of thickening the wall.
- **The match** minimises, over the pose (x, y, yaw), the squared field value at every hit of the new sweep (the
  distance from each hit to the nearest mapped hit; bilinear between nodes, so it has a gradient) plus a prior that
  keeps the pose near the dead-reckoning prediction (`prior_std`): Gauss-Newton, a few iterations.  Hits farther
  than `REACH` from anything mapped (ground seen for the first time) do not take part.  The prior is what keeps an
  aisle, which fixes the pose across it but not along it, from sliding the estimate along the aisle.
- **Recovery**: when, after that, fewer than half of the hits near mapped surfaces fit them (the prediction was
  farther off than Gauss-Newton's reach, e.g. 0.2 m and 5 degrees), a correlative search tries every pose on a grid
  around the prediction (`SEARCH_SPAN_M` in steps of `SEARCH_STEP_M`, `SEARCH_SPAN_DEG` in steps of
  `SEARCH_STEP_DEG`) with a subset of the hits, and Gauss-Newton refines the best.

It knows nothing of the layout: the field's array covers the map's extent plus a margin only so that no index
check is needed (as the episode memory's does).  Units are metres and radians, the world frame.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

RESOLUTION = 0.05
"""Side (m) of the distance field's grid."""
REACH = 0.3
"""Distances are kept up to this (m): farther from every mapped hit, a hit is new ground, not a residual."""
ITERATIONS = 12
"""Gauss-Newton iterations per match at most (it stops once a step moves less than 0.1 mm)."""
SEARCH_SPAN_M = 0.35
SEARCH_STEP_M = 0.05
SEARCH_SPAN_DEG = 8.0
SEARCH_STEP_DEG = 1.0
"""The recovery search's grid of poses around the prediction."""
SEARCH_POINTS = 48
"""Hits the recovery search scores each pose with (evenly spread over the sweep)."""
SETTLED = 5.0
"""A mapped hit observed n times weighs sqrt(n / (n + SETTLED)) in a match: a surface mapped from one or two
sweeps carries the error of the poses they were mapped from, one seen from many places has averaged it out, and
where both are in view the settled one must decide (a rack end first seen down an aisle, where the aisle left the
pose along it to the dead reckoning, against the wall behind the AGV seen from everywhere)."""
POINT_WEIGHT = 0.3
"""Weight of a point-to-point residual (neither the mapped hit nor the point has a normal) against a point-to-line
one: it is mostly a point's slide along a surface, not a distance from it."""
RESIDUAL_STD = 0.02
"""Std (m) of a residual with exact ranges: a hit at a corner or an edge is matched to the nearest mapped hit,
which may lie a few centimetres along the surface."""
AXIS_STD_DEG = 0.5
AXIS_STD_PER_NOISE = 90.0
AXIS_GATE_DEG = 10.0
"""The heading the surfaces' directions give: racks and walls are aligned with the grid the AGV drives on (the
Manhattan-world assumption of indoor SLAM), so each surface normal of a sweep, turned into the world by the
heading, should lie on a grid axis; one within `AXIS_GATE_DEG` of an axis is a measurement of the heading with a
std of `AXIS_STD_DEG` plus `AXIS_STD_PER_NOISE` degrees per metre of range noise (5 degrees at 5 cm).  It bounds
the heading drift that matching against a map drawn from drifting poses cannot.  Why the noise term: the normals
of neighbouring hits share most of their window, so their errors are not independent, and a window that grazes a
corner passes the line test more easily among noisy hits; taken at 0.5 degrees each, 5 cm noise made every match
turn the heading by up to 2 degrees, where data alone held it within 0.5.  90 degrees per metre is the value that
gave the lowest pose error over the 300-move walks of scripts/figures/pose_error.py with 5 cm noise (3 and 5
degrees at 5 cm were close; 0.5 and no axis term at all were 2-3 times worse)."""
INSERT_RANGE = 4.0
"""Hits farther than this (m) are matched but not mapped: a heading error of the pose a sweep is mapped from moves
its far hits the most (1 degree: 7 cm at 4 m, 14 cm at 8 m), and the map must not pass it on; the AGV maps the
far ground when it gets closer."""
MIN_SUPPORT = 12
"""Hits near mapped surfaces a match needs before it moves the estimate at all."""

_NEIGHBOURS = np.array([(dr, dc) for dr in (-1, 0, 1) for dc in (-1, 0, 1)])


@dataclass(frozen=True)
class Match:
    """The outcome of one match: the pose, the share of the hits near mapped surfaces that fit them (within three
    times the residual's std), how many hits were near mapped surfaces, and whether the recovery search ran."""

    pose: tuple[float, float, float]
    fit: float
    support: int
    searched: bool = False


class ScanMatcher:
    """The episode's scan map and the matcher (module doc) for one AGV on a floor of `width` x `height` metres.

    `sensor` is the LiDAR's position on the chassis (body frame, m), `noise` the std of its range noise as
    specified (m)."""

    def __init__(self, width: float, height: float, max_range: float, sensor: tuple[float, float] = (0.0, 0.0),
                 noise: float = 0.0, margin: float = 1.0) -> None:
        self.max_range, self.sensor, self.noise = max_range, sensor, noise
        self.sigma = math.hypot(RESIDUAL_STD, noise)
        """Std (m) of a residual: `RESIDUAL_STD` and the range noise."""
        self.redundancy = max(RESOLUTION, 2.5 * noise)
        """A hit this close to a mapped one is another observation of it, averaged in."""
        self.origin = (-margin, -margin)
        shape = (math.ceil((height + 2 * margin) / RESOLUTION) + 1, math.ceil((width + 2 * margin) / RESOLUTION) + 1)
        self.nearest = np.full(shape, -1, dtype=np.int32)
        """Per grid node, the index of the nearest mapped hit within `REACH` (-1: none)."""
        self._node_distance = np.full(shape, np.inf, dtype=np.float32)
        self._hits = np.zeros((1024, 2))
        """Per mapped hit, the mean of its observations: `_sums` / `_counts`."""
        self._sums = np.zeros((1024, 2))
        self._counts = np.zeros(1024)
        self._normals = np.full((1024, 2), np.nan)
        """Per mapped hit, the unit normal of the surface it lies on (NaN at a corner or an edge): the mean of its
        observations' normals, `_normal_sums` normalised."""
        self._normal_sums = np.zeros((1024, 2))
        k = math.ceil(REACH / RESOLUTION)
        self._stencil = np.stack(np.meshgrid(np.arange(-k, k + 1), np.arange(-k, k + 1), indexing="ij"), axis=-1
                                 ).reshape(-1, 2)
        self.hits = 0
        """Hits in the map."""

    def reset(self) -> None:
        """Forget every sweep: a new episode starts a new map."""
        self.nearest.fill(-1)
        self._node_distance.fill(np.inf)
        self.hits = 0

    # -- geometry -------------------------------------------------------------------------------------------------
    def body_points(self, angles: np.ndarray, ranges: np.ndarray) -> np.ndarray:
        """(N, 2) body-frame hit points of a sweep (`angles` body-frame, `ranges` m; a range at `max_range` is a
        miss and left out)."""
        angles, ranges = np.asarray(angles, dtype=np.float64), np.asarray(ranges, dtype=np.float64)
        hit = (ranges > 0) & (ranges < self.max_range * 0.999)
        a, r = angles[hit], ranges[hit]
        return np.stack([self.sensor[0] + r * np.cos(a), self.sensor[1] + r * np.sin(a)], axis=1)

    @staticmethod
    def _place(pose: tuple[float, float, float], points: np.ndarray) -> np.ndarray:
        c, s = math.cos(pose[2]), math.sin(pose[2])
        return np.stack([pose[0] + c * points[:, 0] - s * points[:, 1], pose[1] + s * points[:, 0] + c * points[:, 1]],
                        axis=1)

    def _node(self, world: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The grid node nearest to each world point (row, col) and whether it lies on the grid."""
        row = np.rint((world[:, 1] - self.origin[1]) / RESOLUTION).astype(np.int64)
        col = np.rint((world[:, 0] - self.origin[0]) / RESOLUTION).astype(np.int64)
        rows, cols = self.nearest.shape
        inside = (row >= 0) & (row < rows) & (col >= 0) & (col < cols)
        return np.where(inside, row, 0), np.where(inside, col, 0), inside

    def _nearest(self, world: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """For world points (N, 2): the nearest of the mapped hits their 3 x 3 grid nodes hold (index, -1 for
        none within `REACH`), the distance to it and the vector from it."""
        row, col, inside = self._node(world)
        rows, cols = self.nearest.shape
        r = np.clip(row[:, None] + _NEIGHBOURS[None, :, 0], 0, rows - 1)
        c = np.clip(col[:, None] + _NEIGHBOURS[None, :, 1], 0, cols - 1)
        index = np.where(inside[:, None], self.nearest[r, c], -1)
        vector = world[:, None, :] - self._hits[np.where(index >= 0, index, 0)]
        gap = np.where(index >= 0, np.hypot(vector[..., 0], vector[..., 1]), np.inf)
        best = np.argmin(gap, axis=1)
        take = np.arange(len(world))
        hit, gap, vector = index[take, best], gap[take, best], vector[take, best]
        known = gap < REACH
        return np.where(known, hit, -1), np.where(known, gap, np.inf), vector

    def distance(self, world: np.ndarray, normals: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """For world points (N, 2): their distance to the mapped surface (`REACH` where no mapped hit is within
        it) and its gradient (N, 2).  Where the nearest mapped hit has a surface normal, or else the point itself
        (`normals`, world frame, NaN where none), the distance is along it (point to line: zero anywhere on a
        re-observed face, between hits too); else to the hit itself (a corner, an edge), with `POINT_WEIGHT`."""
        hit, gap, vector = self._nearest(world)
        known = hit >= 0
        gap = np.where(known, gap, 0.0)
        normal = self._normals[np.where(known, hit, 0)]
        if normals is not None:
            normal = np.where(np.isnan(normal[:, :1]), normals, normal)
        flat = known & ~np.isnan(normal[:, 0])
        normal = np.nan_to_num(normal)
        counts = self._counts[np.where(known, hit, 0)]
        trust = np.sqrt(counts / (counts + SETTLED))
        along = np.where(flat, np.sum(normal * vector, axis=1), 0.0)
        value = np.where(flat, np.abs(along), gap * POINT_WEIGHT) * trust
        grad = np.where(flat[:, None], normal * np.sign(along)[:, None],
                        vector / np.maximum(gap, 1e-9)[:, None] * POINT_WEIGHT) * trust[:, None]
        grad[~known] = 0.0
        return np.where(known, value, REACH), grad

    # -- the map --------------------------------------------------------------------------------------------------
    def insert(self, pose: tuple[float, float, float], angles: np.ndarray, ranges: np.ndarray) -> int:
        """Add a sweep taken at `pose`: a hit within `redundancy` of a mapped hit is averaged into it (so repeated
        noisy observations of a surface converge on it), the others become mapped hits, at most one per
        `redundancy` along the sweep; returns how many new ones."""
        body = self.body_points(angles, ranges)
        world = self._place(pose, body)
        if len(world) == 0:
            return 0
        normals = snap_to_axes(surface_normals(world, self.noise))
        close = np.hypot(body[:, 0] - self.sensor[0], body[:, 1] - self.sensor[1]) <= INSERT_RANGE
        world, normals = world[close], normals[close]
        hit, gap, _ = self._nearest(world)
        seen = gap <= self.redundancy
        self._average(hit[seen], world[seen], normals[seen])
        new = ~seen
        new[new] = _spaced(world[new], self.redundancy)  # and not twice from one sweep
        world, normals = world[new], normals[new]
        if len(world) == 0:
            return 0
        first = self.hits
        while len(self._hits) < first + len(world):
            grow = len(self._hits)
            self._hits = np.concatenate([self._hits, np.zeros((grow, 2))])
            self._sums = np.concatenate([self._sums, np.zeros((grow, 2))])
            self._counts = np.concatenate([self._counts, np.zeros(grow)])
            self._normal_sums = np.concatenate([self._normal_sums, np.zeros((grow, 2))])
            self._normals = np.concatenate([self._normals, np.full((grow, 2), np.nan)])
        span = slice(first, first + len(world))
        self._hits[span] = self._sums[span] = world
        self._counts[span] = 1.0
        self._normal_sums[span] = np.nan_to_num(normals)
        self._normals[span] = normals
        self.hits += len(world)
        row, col, _ = self._node(world)
        nodes = np.stack([row, col], axis=1)[:, None, :] + self._stencil[None, :, :]
        position = nodes * RESOLUTION + np.array([self.origin[1], self.origin[0]])
        dist = np.hypot(position[..., 0] - world[:, None, 1], position[..., 1] - world[:, None, 0])
        index = np.broadcast_to(np.arange(first, first + len(world))[:, None], dist.shape)
        rows, cols = self.nearest.shape
        ok = ((nodes[..., 0] >= 0) & (nodes[..., 0] < rows) & (nodes[..., 1] >= 0) & (nodes[..., 1] < cols)
              & (dist < REACH))
        flat = nodes[..., 0][ok] * cols + nodes[..., 1][ok]
        dist, index = dist[ok], index[ok]
        order = np.lexsort((dist, flat))  # by node, nearest first
        flat, dist, index = flat[order], dist[order], index[order]
        first_of_node = np.ones(len(flat), dtype=bool)
        first_of_node[1:] = flat[1:] != flat[:-1]
        flat, dist, index = flat[first_of_node], dist[first_of_node], index[first_of_node]
        closer = dist < self._node_distance.ravel()[flat]
        self._node_distance.ravel()[flat[closer]] = dist[closer]
        self.nearest.ravel()[flat[closer]] = index[closer]
        return len(world)

    def _average(self, hits: np.ndarray, points: np.ndarray, normals: np.ndarray) -> None:
        """Fold re-observations `points` (and their normals, NaN where none) into mapped hits `hits` (indices)."""
        if len(hits) == 0:
            return
        np.add.at(self._sums, hits, points)
        np.add.at(self._counts, hits, 1.0)
        known = ~np.isnan(normals[:, 0])
        mapped = self._normal_sums[hits[known]]
        flip = np.where(np.sum(mapped * normals[known], axis=1) < 0, -1.0, 1.0)  # a normal's sign is arbitrary
        np.add.at(self._normal_sums, hits[known], normals[known] * flip[:, None])
        touched = np.unique(hits)
        self._hits[touched] = self._sums[touched] / self._counts[touched, None]
        length = np.hypot(self._normal_sums[touched, 0], self._normal_sums[touched, 1])
        self._normals[touched] = np.where((length > 1e-9)[:, None],
                                          self._normal_sums[touched] / np.maximum(length, 1e-9)[:, None], np.nan)

    # -- matching -------------------------------------------------------------------------------------------------
    def match(self, prior: tuple[float, float, float], angles: np.ndarray, ranges: np.ndarray,
              prior_std: tuple[float, float] = (0.05, math.radians(1.0))) -> Match:
        """The pose that best fits the sweep (`angles` body-frame) to the map, starting from and held near `prior`
        (std `prior_std`: metres per axis, radians).  With too few hits near mapped surfaces it returns `prior`."""
        points = self.body_points(angles, ranges)
        self._body_normals, self._normal_spread = normals_with_spread(points, self.noise)
        pose, support, fit = self._refine(prior, points, prior, prior_std)
        searched = False
        if support >= MIN_SUPPORT and fit < 0.5:
            start = self._search(prior, points)
            candidate, c_support, c_fit = self._refine(start, points, start, prior_std)
            searched = True
            if c_fit > fit:
                pose, support, fit = candidate, c_support, c_fit
        if support < MIN_SUPPORT:
            return Match(prior, fit, support, searched)
        return Match(pose, fit, support, searched)

    def _refine(self, start: tuple[float, float, float], points: np.ndarray, prior: tuple[float, float, float],
                prior_std: tuple[float, float]) -> tuple[tuple[float, float, float], int, float]:
        """Gauss-Newton from `start` on the hits within a gate of the map, the gate shrinking from `REACH` to three
        residual stds (a hit on a face seen for the first time next to a mapped one must not pull the converged
        pose, but the first iterations must reach a pose that is far off); each step halved until it lowers the
        cost.  Returns the pose, the hits near mapped surfaces and the share of them that fit."""
        weights = np.array([1 / prior_std[0] ** 2, 1 / prior_std[0] ** 2, 1 / prior_std[1] ** 2])
        w_data = 1.0 / self.sigma ** 2
        prior_pose = np.asarray(prior, dtype=np.float64)
        floor = 3.0 * self.sigma

        def offset(pose: np.ndarray) -> np.ndarray:
            d = pose - prior_pose
            d[2] = math.remainder(d[2], 2 * math.pi)
            return d

        body_normals = self._body_normals
        known = ~np.isnan(body_normals[:, 0])
        directions = np.arctan2(body_normals[known, 1], body_normals[known, 0])
        axis_std = math.radians(AXIS_STD_DEG + AXIS_STD_PER_NOISE * self.noise)
        axis_weights = 1.0 / (axis_std ** 2 + self._normal_spread[known] ** 2)

        def axis_terms(yaw: float) -> tuple[np.ndarray, np.ndarray]:
            """Each surface normal's world direction off the nearest grid axis (rad), where it is within
            `AXIS_GATE_DEG` of one, and its weight."""
            r = np.remainder(directions + yaw + math.pi / 4, math.pi / 2) - math.pi / 4
            near = np.abs(r) < math.radians(AXIS_GATE_DEG)
            return r[near], axis_weights[near]

        def cost(pose: np.ndarray, gate: float) -> tuple[float, np.ndarray, np.ndarray, np.ndarray]:
            world = self._place(tuple(pose), points)
            c, s = math.cos(pose[2]), math.sin(pose[2])
            turned = snap_to_axes(np.stack([c * body_normals[:, 0] - s * body_normals[:, 1],
                                            s * body_normals[:, 0] + c * body_normals[:, 1]], axis=1))
            value, grad = self.distance(world, turned)
            d = offset(pose)
            clipped = np.minimum(value, gate)
            axes, w_axes = axis_terms(pose[2])
            return (w_data * float(clipped @ clipped) + float(d @ (weights * d)) + float(w_axes @ (axes * axes)),
                    world, value, grad)

        pose = np.array(start, dtype=np.float64)
        gate = REACH
        current, world, value, grad = cost(pose, gate)
        for _ in range(ITERATIONS):
            inside = value < gate
            if inside.sum() < MIN_SUPPORT:
                break
            rel = world[inside] - pose[:2]
            g = grad[inside]
            jac = np.stack([g[:, 0], g[:, 1], -g[:, 0] * rel[:, 1] + g[:, 1] * rel[:, 0]], axis=1)
            hessian = w_data * jac.T @ jac + np.diag(weights)
            gradient = w_data * jac.T @ value[inside] + weights * offset(pose)
            axes, w_axes = axis_terms(pose[2])
            hessian[2, 2] += float(w_axes.sum())
            gradient[2] += float(w_axes @ axes)
            step = -np.linalg.solve(hessian, gradient)
            for _ in range(5):
                trial = pose + step
                trial_cost, trial_world, trial_value, trial_grad = cost(trial, gate)
                if trial_cost < current:
                    break
                step = step / 2
            else:
                trial, trial_world, trial_value, trial_grad = pose, world, value, grad
                step = np.zeros(3)
            pose, world, value, grad = trial, trial_world, trial_value, trial_grad
            small = abs(step[0]) + abs(step[1]) < 1e-4 and abs(step[2]) < 1e-5
            if small and gate <= floor:
                break
            gate = max(floor, gate / 2)
            current, _, _, _ = cost(pose, gate)
        near = value < REACH
        support = int(near.sum())
        fit = float((value[near] < floor).mean()) if support else 0.0
        return (float(pose[0]), float(pose[1]), math.remainder(float(pose[2]), 2 * math.pi)), support, fit

    def _search(self, prior: tuple[float, float, float], points: np.ndarray) -> tuple[float, float, float]:
        """The pose on the recovery grid around `prior` whose subset of hits lies closest to the map."""
        if len(points) > SEARCH_POINTS:
            points = points[np.linspace(0, len(points) - 1, SEARCH_POINTS).astype(np.int64)]
        steps = np.arange(-SEARCH_SPAN_M, SEARCH_SPAN_M + 1e-9, SEARCH_STEP_M)
        turns = np.radians(np.arange(-SEARCH_SPAN_DEG, SEARCH_SPAN_DEG + 1e-9, SEARCH_STEP_DEG))
        best, best_score = prior, math.inf
        for turn in turns:
            yaw = prior[2] + turn
            c, s = math.cos(yaw), math.sin(yaw)
            rotated = np.stack([c * points[:, 0] - s * points[:, 1], s * points[:, 0] + c * points[:, 1]], axis=1)
            xs, ys = np.meshgrid(prior[0] + steps, prior[1] + steps, indexing="ij")
            shifts = np.stack([xs.ravel(), ys.ravel()], axis=1)
            world = (shifts[:, None, :] + rotated[None, :, :]).reshape(-1, 2)
            value, _ = self.distance(world)
            score = value.reshape(len(shifts), len(points)).sum(axis=1)
            k = int(np.argmin(score))
            if score[k] < best_score:
                best_score, best = float(score[k]), (float(shifts[k, 0]), float(shifts[k, 1]), yaw)
        return best


def _spaced(points: np.ndarray, spacing: float) -> np.ndarray:
    """A mask keeping, in order, each point farther than `spacing` from the last one kept (a sweep's hits run
    along the surfaces in beam order, so this thins them to about one per `spacing`)."""
    keep = np.zeros(len(points), dtype=bool)
    last = None
    for i, (x, y) in enumerate(points.tolist()):
        if last is None or math.hypot(x - last[0], y - last[1]) > spacing:
            keep[i], last = True, (x, y)
    return keep


NORMAL_WINDOW = 3
"""Hits each side of a hit (in beam order) whose line gives its surface normal, with exact ranges; with range noise
the window grows (`normal_window`)."""
MIN_NORMAL_SPAN = 0.1
"""A normal needs its window of hits to span at least this (m) ..."""
MAX_LINE_SPREAD = 0.01
"""... and to lie on one line within this std (m, plus the range noise): else it is a corner or an edge."""


def normal_window(noise: float) -> int:
    """Hits each side whose line gives a hit's normal under range noise `noise` (m): the angular std of a line fitted
    to k evenly spaced hits falls as sigma k^-3/2, so k = 2 w + 1 grows as (sigma / sigma0)^(2/3) to keep the
    normal as steady as `NORMAL_WINDOW` keeps it with exact ranges (sigma0 = `MAX_LINE_SPREAD`, sigma =
    hypot(noise, sigma0)): w = 3 without noise, 10 at 5 cm.  A normal fitted to 7 hits 5 cm noisy is off by
    12 degrees (std), beyond the axis gate, and the match is left with no surface to slide along."""
    k0 = 2 * NORMAL_WINDOW + 1
    k = k0 * (math.hypot(noise, MAX_LINE_SPREAD) / MAX_LINE_SPREAD) ** (2 / 3)
    return max(NORMAL_WINDOW, round((k - 1) / 2))


def surface_normals(points: np.ndarray, noise: float = 0.0) -> np.ndarray:
    """(N, 2) unit normals of a sweep's hits `points` (world frame, in beam order): the normal of the line through
    the hit and its `normal_window(noise)` neighbours each side, NaN where they do not lie on one line."""
    return normals_with_spread(points, noise)[0]


def normals_with_spread(points: np.ndarray, noise: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """`surface_normals` and each normal's angular std (rad): the range noise (and `MAX_LINE_SPREAD`) over the
    window's length, as a line fit of k points spanning L has, sigma sqrt(12 / k) / L; inf where no normal."""
    n = len(points)
    normals = np.full((n, 2), np.nan)
    spread = np.full(n, np.inf)
    half = normal_window(noise)
    k = 2 * half + 1
    if n < k:
        return normals, spread
    windows = np.lib.stride_tricks.sliding_window_view(points, (k, 2))[:, 0]  # (n - k + 1, k, 2)
    centred = windows - windows.mean(axis=1, keepdims=True)
    cov = np.einsum("wki,wkj->wij", centred, centred) / k
    eigenvalues, eigenvectors = np.linalg.eigh(cov)  # ascending: the first eigenvector is the normal
    span = np.hypot(*(windows[:, -1] - windows[:, 0]).T)
    line = (span >= MIN_NORMAL_SPAN) & (np.sqrt(np.maximum(eigenvalues[:, 0], 0.0)) <= MAX_LINE_SPREAD + noise)
    inner = np.arange(half, n - half)
    normals[inner[line]] = eigenvectors[line, :, 0]
    spread[inner[line]] = math.hypot(noise, MAX_LINE_SPREAD) * math.sqrt(12 / k) / span[line]
    return normals, spread



def snap_to_axes(normals: np.ndarray) -> np.ndarray:
    """Each normal (world frame) as the grid axis it lies within `AXIS_GATE_DEG` of, NaN where none: the racks and
    walls are aligned with the grid (module doc), so a surface's direction is an axis, and a normal fitted to a few
    noisy hits is replaced by the axis it measures."""
    angle = np.arctan2(normals[:, 1], normals[:, 0])
    quarter = np.round(angle / (np.pi / 2))
    off = np.abs(angle - quarter * (np.pi / 2))
    snapped = np.stack([np.cos(quarter * np.pi / 2), np.sin(quarter * np.pi / 2)], axis=1)
    keep = ~np.isnan(angle) & (off <= np.radians(AXIS_GATE_DEG))
    return np.where(keep[:, None], np.round(snapped), np.nan)
