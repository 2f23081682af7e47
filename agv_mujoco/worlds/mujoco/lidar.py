"""The physical AGV's planar LiDAR: `mj_multiRay` from the ``lidar`` site of ``agv.xml`` against physical geometry.

The site sits on the chassis axis (above the axle midpoint, so it turns in place with the AGV) and above the wheel
tops, and the AGV's own body is excluded, so the beams see shelves, walls and other AGVs, never the AGV itself.
Only the builder's physical geom groups (`RAY_GEOMGROUP`: walls, floor and the shelf colliders) are tested, never
the rack meshes, which are visual (measured: rays through meshes cost 4x and change nothing).

The beams are world-aligned (`agv_mujoco.maps.scan.beam_angles`) *as the AGV believes*: the scan a robot resamples
into its map frame with its heading estimate.  The sensor fires at the body angles that point at those world angles
by the believed heading, which the true heading turns into the world, and the AGV registers the hits from its
believed sensor position (`scan`'s `believed`; docs/explanation/localisation.md), so an estimate that is off moves
the AGV's memory with it.  With the true pose (localisation truth) the beams match the grid world's one for one and
only the AGV's real offset from its cell centre (a few cm) remains.  `rangefinder_noise` perturbs every hit too.

`sweep` is the same sensor's full sweep in body-fixed angles, for the scan matcher (scan_matching.py).
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from agv_mujoco.maps.scan import Scan, beam_angles
from agv_mujoco.worlds.mujoco.builder import RAY_GEOMGROUP
from agv_mujoco.worlds.mujoco.disturbances import RangeNoise

SITE = "lidar"


class Lidar:
    """Casts a sweep on demand (rays cost time, so only when an observation or a recorder asks)."""

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData, noise: RangeNoise | None = None) -> None:
        self.model, self.data, self.noise = model, data, noise
        self.site = int(model.site(SITE).id)
        self.body = int(model.site_bodyid[self.site])

    def scan(self, beams: int, max_range: float, heading: float,
             believed: tuple[float, float, float] | None = None) -> tuple[Scan, Scan]:
        """`beams` beams at the believed world angles out to `max_range` (m; `max_range` where nothing physical lies
        closer): the scan as the AGV registers it (origin its believed sensor position, angles the world angles it
        believes, heading its believed yaw) and as it physically happened (the true origin, the beams' true world
        directions and the true `heading`), for ground-truth logs.  `believed` None: the true pose."""
        angles = beam_angles(beams)
        origin = self.data.site_xpos[self.site].copy()
        cast = angles if believed is None else angles + (heading - believed[2])
        ranges = self._cast(origin, cast, max_range)
        truth = Scan((float(origin[0]), float(origin[1])), cast, ranges, max_range, heading)
        if believed is None:
            return truth, truth
        x, y, yaw = believed
        ox, oy = (float(v) for v in self.model.site_pos[self.site][:2])
        c, s = math.cos(yaw), math.sin(yaw)
        return Scan((x + c * ox - s * oy, y + s * ox + c * oy), angles, ranges, max_range, yaw), truth

    def sweep(self, beams: int, max_range: float, heading: float) -> tuple[np.ndarray, np.ndarray]:
        """A sweep of `beams` evenly spaced body-frame angles ((i + 1/2) 360 / beams degrees from the front) and its
        ranges (m, `max_range` for a miss): what the scan matcher reads; `heading` is the true yaw."""
        angles = beam_angles(beams)
        return angles, self._cast(self.data.site_xpos[self.site].copy(), angles + heading, max_range)

    def _cast(self, origin: np.ndarray, angles: np.ndarray, max_range: float) -> np.ndarray:
        beams = len(angles)
        vec = np.zeros((beams, 3))
        vec[:, 0], vec[:, 1] = np.cos(angles), np.sin(angles)
        geom = np.zeros(beams, dtype=np.int32)
        dist = np.zeros(beams)
        mujoco.mj_multiRay(
            self.model, self.data, origin, vec.ravel(), RAY_GEOMGROUP, 1, self.body, geom, dist, None, beams, max_range
        )
        hit = (geom >= 0) & (dist >= 0) & (dist < max_range)
        ranges = np.where(hit, dist, max_range)
        if self.noise is not None:
            noisy = np.asarray(self.noise(np.where(hit, ranges, -1.0).tolist(), float(self.data.time)))
            ranges = np.where(hit, np.clip(noisy, 0.0, max_range), max_range)
        return ranges
