"""agv-mujoco: warehouse grid maps as MuJoCo worlds with a differential-drive AGV, and B-PER DQN path planning.

Importing the package registers the gymnasium ids ``agv_mujoco/GridAGV-v0`` and ``agv_mujoco/MujocoAGV-v0``.
"""

from __future__ import annotations

from importlib.metadata import PackageNotFoundError, version

import gymnasium as gym

from agv_mujoco.layout import Layout, LayoutError

try:
    __version__ = version("agv-mujoco")
except PackageNotFoundError:  # running from a source tree that was not installed
    __version__ = "0.0.0+source"

GRID_ENV_ID = "agv_mujoco/GridAGV-v0"
MUJOCO_ENV_ID = "agv_mujoco/MujocoAGV-v0"

for _env_id, _world in ((GRID_ENV_ID, "grid"), (MUJOCO_ENV_ID, "mujoco")):
    if _env_id not in gym.registry:
        gym.register(_env_id, entry_point="agv_mujoco.env:AGVEnv", kwargs={"world": _world})

__all__ = ["GRID_ENV_ID", "MUJOCO_ENV_ID", "Layout", "LayoutError", "__version__"]
