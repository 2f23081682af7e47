"""The MuJoCo warehouse: builder (Layout -> MjSpec), the AGV's wheel controller and primitives, rangefinder
sensing, and `MujocoWorld`.  Importing this package imports MuJoCo; the rest of agv_mujoco does so only on demand."""

import os
import sys

# MuJoCo reads MUJOCO_GL once, when it is first imported: default to EGL, the backend that renders offscreen on a
# headless Linux machine (Mesa on CPU here). An explicit MUJOCO_GL always wins; other systems keep MuJoCo's default.
if sys.platform.startswith("linux"):
    os.environ.setdefault("MUJOCO_GL", "egl")

from agv_mujoco.worlds.mujoco.config import PhysicsConfig  # noqa: E402
from agv_mujoco.worlds.mujoco.world import MujocoWorld  # noqa: E402

__all__ = ["MujocoWorld", "PhysicsConfig"]
