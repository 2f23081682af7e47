"""The MuJoCo warehouse: builder (Layout -> MjSpec), the AGV's wheel controller and primitives, rangefinder
sensing, and `MujocoWorld`.  Importing this package imports MuJoCo; the rest of agv_mujoco does so only on demand."""

from agv_mujoco.worlds.mujoco.config import PhysicsConfig
from agv_mujoco.worlds.mujoco.world import MujocoWorld

__all__ = ["MujocoWorld", "PhysicsConfig"]
