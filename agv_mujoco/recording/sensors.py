"""Where each sensor sits on the AGV, and its readings as Foxglove messages drawn from where they were measured.

The rangefinders sit 0.18-0.25 m off the chassis centre (agv.xml), so a distance drawn from the AGV frame's origin
lands that much short of the shelf it hit.  Each rangefinder therefore gets its own frame (`agv/range_front`, ...,
x along its ray) as a static transform from the AGV frame, read from the compiled model, and its reading is drawn as
a ray from that frame's origin to the hit point, computed in the AGV frame.

A LiDAR (`world.last_scan`, a `maps.scan.Scan`-like object: origin, world angles, ranges, max_range, heading)
is published as a `foxglove.LaserScan` in its own frame `agv/lidar`, whose offset from the AGV is taken from the
first scan of the episode.  Worlds without these (the grid has no rangefinders) simply publish nothing here.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from foxglove.messages import (
    Color,
    FrameTransform,
    LaserScan,
    LinePrimitive,
    LinePrimitiveLineType,
    Point3,
    SceneEntity,
    SceneUpdate,
)

from agv_mujoco.recording.scene import stamp, transform, yaw_quaternion
from agv_mujoco.recording.topics import LIDAR, AgvNamespace

RANGEFINDER_SITES = ("front", "left", "back", "right")
"""The model's rangefinder sites `range_<name>`, in the order `MujocoWorld.ranges()` reports them."""

RAY_COLOR = Color(r=1.0, g=0.2, b=0.2, a=1.0)


@dataclass(frozen=True)
class SensorMount:
    """A sensor's place on the AGV: position in the AGV frame (x forward, y left, z up from the floor) and the
    bearing of its ray (rad, counter-clockwise from the front)."""

    name: str
    x: float
    y: float
    z: float
    bearing: float

    def hit(self, distance: float) -> tuple[float, float, float]:
        """The point `distance` metres along the ray, in the AGV frame."""
        return (self.x + distance * math.cos(self.bearing), self.y + distance * math.sin(self.bearing), self.z)


def rangefinder_mounts(world: Any) -> list[SensorMount]:
    """The rangefinders of a MuJoCo world, read from its compiled model and the chassis' height in its data; []
    for a world without them."""
    model, data = getattr(world, "model", None), getattr(world, "data", None)
    if model is None or data is None:
        return []
    mounts = []
    for name in RANGEFINDER_SITES:
        try:
            site = model.site(f"range_{name}")
        except KeyError:
            return []
        body = int(site.bodyid[0])
        body_z = float(data.xpos[body][2])
        w, qx, qy, qz = (float(v) for v in site.quat)
        # The ray is the site's +z axis: the third column of the site's rotation in the body frame.
        zx, zy = 2 * (qx * qz + w * qy), 2 * (qy * qz - w * qx)
        x, y, z = (float(v) for v in site.pos)
        mounts.append(SensorMount(f"range_{name}", x, y, body_z + z, math.atan2(zy, zx)))
    return mounts


def mount_transforms(agv: AgvNamespace, mounts: Sequence[SensorMount], ns: int) -> list[FrameTransform]:
    """Static AGV -> sensor transforms; the sensor frame's x axis is its ray."""
    return [transform(agv.frame, agv.sensor_frame(m.name), m.x, m.y, m.z, yaw_quaternion(m.bearing), ns)
            for m in mounts]


def rays(agv: AgvNamespace, mounts: Sequence[SensorMount], ranges: Sequence[float], ns: int) -> SceneUpdate:
    """Each rangefinder's ray from its sensor to what it hit, in the AGV frame (a miss, a negative reading, draws
    nothing); one entity locked to the AGV frame, replaced by every sample."""
    points = []
    for mount, distance in zip(mounts, ranges, strict=True):
        if distance >= 0:
            hx, hy, hz = mount.hit(distance)
            points += [Point3(x=mount.x, y=mount.y, z=mount.z), Point3(x=hx, y=hy, z=hz)]
    lines = [LinePrimitive(type=LinePrimitiveLineType.LineList, thickness=0.015, points=points, color=RAY_COLOR)]
    return SceneUpdate(entities=[SceneEntity(timestamp=stamp(ns), frame_id=agv.frame, id="rays", frame_locked=True,
                                             lines=lines if points else [])])


def lidar_mount(agv_x: float, agv_y: float, agv_yaw: float, scan: Any) -> SensorMount:
    """The LiDAR's place on the AGV from one scan and the AGV's pose at that moment (origin rotated into the AGV
    frame).  The z of a planar scan is taken as the floor: the scan reports none."""
    dx, dy = scan.origin[0] - agv_x, scan.origin[1] - agv_y
    c, s = math.cos(agv_yaw), math.sin(agv_yaw)
    return SensorMount(LIDAR, c * dx + s * dy, -s * dx + c * dy, 0.0, 0.0)


def laser_scan(agv: AgvNamespace, scan: Any, agv_yaw: float, ns: int) -> LaserScan:
    """A scan as `foxglove.LaserScan` in the LiDAR frame, which turns with the AGV frame: bearings are the world
    angles less the AGV frame's yaw as published (on the grid, where the scan has no heading, the AGV faces its last
    move), evenly spaced; a beam that reached `max_range` without a hit is +inf, which Foxglove omits."""
    angles = np.asarray(scan.angles, dtype=float)
    ranges = np.asarray(scan.ranges, dtype=float)
    start = float(angles[0] - agv_yaw)
    end = start + float(angles[-1] - angles[0])
    shown = np.where(ranges >= scan.max_range, math.inf, ranges)
    return LaserScan(timestamp=stamp(ns), frame_id=agv.sensor_frame(LIDAR), start_angle=start, end_angle=end,
                     ranges=shown.tolist())
