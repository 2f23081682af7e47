"""The rendered camera as Foxglove sees a real one: a `camera` frame placed where the MuJoCo camera is, and a
`foxglove.CameraCalibration` from its field of view, so the 3D panel draws the frustum and the Image panel can
project the scene into the picture.

MuJoCo's camera looks along its -z axis with y up; Foxglove follows the optical convention (z forward, x right,
y down), a half turn about x.  MuJoCo cameras are ideal pinholes: square pixels, the principal point at the image
centre, no distortion, fy = (h / 2) / tan(fovy / 2).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from foxglove.messages import CameraCalibration, FrameTransform, Quaternion

from agv_mujoco.recording.scene import stamp, transform
from agv_mujoco.recording.topics import CAMERA_FRAME, WORLD_FRAME

_TO_OPTICAL = np.diag([1.0, -1.0, -1.0])


def calibration(fovy_deg: float, width: int, height: int, ns: int) -> CameraCalibration:
    f = (height / 2) / math.tan(math.radians(fovy_deg) / 2)
    cx, cy = width / 2, height / 2
    return CameraCalibration(timestamp=stamp(ns), frame_id=CAMERA_FRAME, width=width, height=height,
                             distortion_model="plumb_bob", D=[0.0] * 5, K=[f, 0, cx, 0, f, cy, 0, 0, 1],
                             R=[1, 0, 0, 0, 1, 0, 0, 0, 1], P=[f, 0, cx, 0, 0, f, cy, 0, 0, 0, 1, 0])


class CameraView:
    """One MuJoCo camera of a world: its calibration for a frame size and its pose at the current state."""

    def __init__(self, world: Any, camera: str) -> None:
        import mujoco  # here, not at import: the world package picks MuJoCo's GL backend before mujoco loads

        self._mju_mat2quat = mujoco.mju_mat2Quat
        self._data = world.data
        self._id = int(mujoco.mj_name2id(world.model, mujoco.mjtObj.mjOBJ_CAMERA, camera))
        if self._id < 0:
            raise ValueError(f"the world has no camera named {camera!r}")
        self.fovy = float(world.model.cam_fovy[self._id])

    def transform(self, ns: int) -> FrameTransform:
        """world -> camera (optical axes) at the data's current state."""
        x, y, z = (float(v) for v in self._data.cam_xpos[self._id])
        rotation = self._data.cam_xmat[self._id].reshape(3, 3) @ _TO_OPTICAL
        quat = np.zeros(4)
        self._mju_mat2quat(quat, rotation.ravel())
        w, qx, qy, qz = (float(v) for v in quat)
        return transform(WORLD_FRAME, CAMERA_FRAME, x, y, z, Quaternion(x=qx, y=qy, z=qz, w=w), ns)
