"""The rendered camera as a real one is described: its pose in the optical convention and a pinhole calibration,
so the 3D panel draws the frustum and the image panel can project the scene into the picture (both profiles).

MuJoCo's camera looks along its -z axis with y up; Foxglove and ROS (REP-103's optical frames) use z forward,
x right, y down: a half turn about x.  MuJoCo cameras are ideal pinholes: square pixels, the principal point at the
image centre, no distortion, fy = (h / 2) / tan(fovy / 2).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

_TO_OPTICAL = np.diag([1.0, -1.0, -1.0])


def intrinsics(fovy_deg: float, width: int, height: int) -> tuple[list[float], list[float]]:
    """The 3x3 K and 3x4 P matrices (row major) of an ideal pinhole with this vertical field of view."""
    f = (height / 2) / math.tan(math.radians(fovy_deg) / 2)
    cx, cy = width / 2, height / 2
    return [f, 0, cx, 0, f, cy, 0, 0, 1], [f, 0, cx, 0, 0, f, cy, 0, 0, 0, 1, 0]


@dataclass(frozen=True)
class CameraPose:
    """Where the camera is (world frame, optical axes) and its vertical field of view."""

    x: float
    y: float
    z: float
    qx: float
    qy: float
    qz: float
    qw: float
    fovy: float


class CameraView:
    """One MuJoCo camera of a world: its pose at the current state."""

    def __init__(self, world: Any, camera: str) -> None:
        import mujoco  # here, not at import: the world package picks MuJoCo's GL backend before mujoco loads

        self._mju_mat2quat = mujoco.mju_mat2Quat
        self._data = world.data
        self._id = int(mujoco.mj_name2id(world.model, mujoco.mjtObj.mjOBJ_CAMERA, camera))
        if self._id < 0:
            raise ValueError(f"the world has no camera named {camera!r}")
        self.fovy = float(world.model.cam_fovy[self._id])

    def pose(self) -> CameraPose:
        """world -> camera (optical axes) at the data's current state."""
        x, y, z = (float(v) for v in self._data.cam_xpos[self._id])
        rotation = self._data.cam_xmat[self._id].reshape(3, 3) @ _TO_OPTICAL
        quat = np.zeros(4)
        self._mju_mat2quat(quat, rotation.ravel())
        w, qx, qy, qz = (float(v) for v in quat)
        return CameraPose(x, y, z, qx, qy, qz, w, self.fovy)
