"""The MuJoCo warehouse: builder (Layout -> MjSpec), the AGV's wheel controller and primitives, rangefinder
sensing, and `MujocoWorld`.  MuJoCo is imported with `MujocoWorld` (or any module here but `config`), not with
`PhysicsConfig`, so a training config can name its physics section without a grid run paying for MuJoCo."""

import os
import sys

# MuJoCo reads MUJOCO_GL once, when it is first imported: default to EGL, the backend that renders offscreen on a
# headless Linux machine (Mesa on CPU here). An explicit MUJOCO_GL always wins; other systems keep MuJoCo's default.
if sys.platform.startswith("linux"):
    os.environ.setdefault("MUJOCO_GL", "egl")

from typing import Any  # noqa: E402

from agv_mujoco.worlds.mujoco.config import PhysicsConfig  # noqa: E402

__all__ = ["MujocoWorld", "PhysicsConfig"]


def __getattr__(name: str) -> Any:
    """`MujocoWorld` on first use (PEP 562), which imports MuJoCo."""
    if name == "MujocoWorld":
        from agv_mujoco.worlds.mujoco.world import MujocoWorld

        return MujocoWorld
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
