"""The physical AGV's planar LiDAR: `mj_multiRay` from the ``lidar`` site of ``agv.xml`` against physical geometry.

The site sits on the chassis axis (above the axle midpoint, so it turns in place with the AGV) and above the wheel
tops, and the AGV's own body is excluded, so the beams see shelves, walls and other AGVs, never the AGV itself.
Only the builder's physical geom groups (`RAY_GEOMGROUP`: walls, floor and the shelf colliders) are tested, never
the rack meshes, which are visual (measured: rays through meshes cost 4x and change nothing).

The beams are cast in world-aligned directions (`agv_mujoco.maps.scan.beam_angles`) from the site's real position: the
scan a robot resamples into the map frame with its heading, so it matches the grid world's beams one for one and
only the AGV's real offset from its cell centre (a few cm) remains.  `rangefinder_noise` perturbs every hit too.
"""

from __future__ import annotations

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

    def scan(self, beams: int, max_range: float, heading: float) -> Scan:
        """Ranges (m) of `beams` world-aligned beams; `max_range` where nothing physical lies closer."""
        angles = beam_angles(beams)
        origin = self.data.site_xpos[self.site].copy()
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
        return Scan((float(origin[0]), float(origin[1])), angles, ranges, max_range, heading)
