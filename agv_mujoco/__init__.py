"""agv-mujoco: warehouse grid maps as MuJoCo worlds with a differential-drive AGV, and B-PER DQN path planning.

Importing the package registers the gymnasium ids ``agv_mujoco/GridAGV-v0`` (with a NumPy-vectorised
``gymnasium.make_vec`` face, `agv_mujoco.envs.vector_env.GridVectorEnv`) and ``agv_mujoco/MujocoAGV-v0``.
"""

from __future__ import annotations

from importlib.metadata import PackageNotFoundError, version

import gymnasium as gym

from agv_mujoco.maps.layout import Layout, LayoutError

try:
    __version__ = version("agv-mujoco")
except PackageNotFoundError:  # running from a source tree that was not installed
    __version__ = "0.0.0+source"

GRID_ENV_ID = "agv_mujoco/GridAGV-v0"
MUJOCO_ENV_ID = "agv_mujoco/MujocoAGV-v0"

# `gymnasium.make_vec(GRID_ENV_ID, num_envs=N)` builds the NumPy-vectorised `GridVectorEnv`; the physical world has
# no vectorised face, so make_vec of MUJOCO_ENV_ID falls back to gymnasium's SyncVectorEnv over AGVEnv.
_VECTOR_ENTRY_POINTS = {GRID_ENV_ID: "agv_mujoco.envs.vector_env:GridVectorEnv", MUJOCO_ENV_ID: None}
for _env_id, _world in ((GRID_ENV_ID, "grid"), (MUJOCO_ENV_ID, "mujoco")):
    if _env_id not in gym.registry:
        gym.register(_env_id, entry_point="agv_mujoco.envs.agv_env:AGVEnv",
                     vector_entry_point=_VECTOR_ENTRY_POINTS[_env_id], kwargs={"world": _world})

__all__ = ["GRID_ENV_ID", "MUJOCO_ENV_ID", "Layout", "LayoutError", "__version__"]
