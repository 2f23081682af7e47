"""The AGV's four rangefinders as real ray casts against the physical geometry, computed only when read.

MuJoCo's own rangefinder sensor tests every geom, the visual rack meshes included, and runs at every physics step
whose sensors are on. On a 50x50 warehouse that made sensing 4x the cost of stepping (measured). Here each ray is
one `mujoco.mj_ray` from its site (``range_front`` ... in ``agv.xml``) along the site's +z, masked to the geom groups
that hold physical geometry (`builder.RAY_GEOMGROUP`: shelf colliders, walls, floor, AGVs), excluding the AGV's own
body, and cut at the sensor's range limit: what a time-of-flight sensor on the deck would measure. It runs when the
world reads its sensors (at cell arrival, in telemetry), not during stepping.

The readings are those of the pose of the last forward pass, exactly what a MuJoCo sensor would have reported after
the same `mj_step` (a step computes positions before integrating); the world caches them per control tick.
"""

from __future__ import annotations

import mujoco
import numpy as np

from agv_mujoco.worlds.mujoco.builder import RAY_GEOMGROUP
from agv_mujoco.worlds.mujoco.sensing import BODY_ORDER

MISS = -1.0
"""What a ray that hits nothing within range reads, as MuJoCo's rangefinder does."""


class Rangefinders:
    """The four rays of one AGV of a compiled warehouse, in body order front, left, back, right."""

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData, max_range: float, prefix: str = "") -> None:
        """`prefix` names another AGV's sites (``agv1/range_front``) in a model holding several."""
        self.model, self.data, self.max_range = model, data, max_range
        self._sites = [model.site(f"{prefix}range_{side}").id for side in BODY_ORDER]
        self._body = int(model.site_bodyid[self._sites[0]])
        self._geomid = np.zeros(1, dtype=np.int32)

    def rays(self, ranges: list[float]) -> list[tuple[np.ndarray, np.ndarray, bool]]:
        """(origin, end, hit) of each ray for `ranges` as read: to the hit point, or to the range limit."""
        out = []
        for site, distance in zip(self._sites, ranges, strict=True):
            origin = self.data.site_xpos[site].copy()
            direction = self.data.site_xmat[site].reshape(3, 3)[:, 2]
            hit = distance >= 0
            out.append((origin, origin + (distance if hit else self.max_range) * direction, hit))
        return out

    def read(self) -> list[float]:
        """Distance (m) from each site to the first physical surface along its ray, `MISS` beyond the range."""
        m, d = self.model, self.data
        out = []
        for site in self._sites:
            origin = d.site_xpos[site]
            direction = d.site_xmat[site].reshape(3, 3)[:, 2].copy()
            distance = mujoco.mj_ray(m, d, origin, direction, RAY_GEOMGROUP, 1, self._body, self._geomid)
            out.append(float(distance) if 0 <= distance <= self.max_range else MISS)
        return out
