"""The floor every planner must beat: each AGV takes one of the five fleet actions uniformly at random."""

from __future__ import annotations

import numpy as np

from agv_mujoco.fleet.conflicts import N_FLEET_ACTIONS
from agv_mujoco.fleet.grid import FleetGrid
from agv_mujoco.fleet.planners.base import Planner


class RandomPlanner(Planner):
    name = "random"

    def reset(self, fleet: FleetGrid, seed: int) -> None:
        self._rng = np.random.default_rng(seed)

    def plan(self, fleet: FleetGrid) -> np.ndarray:
        return self._rng.integers(N_FLEET_ACTIONS, size=fleet.n)
