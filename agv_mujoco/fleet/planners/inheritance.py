"""The execution rules alone, as a planner: every AGV decides by priority inheritance on its fleet observation.

This is the baseline a learned fleet policy with `ExecutionRules` has to be set beside: the same decentralised
acting and the same observation (the map's distance field, the neighbours' wanted moves and precedence), but no
network.  Every step each AGV takes a free step toward its goal that no AGV of precedence is next to; failing that,
when an AGV of precedence wants its cell or it is pushed, it steps out of the way into such a cell (drawn from its
own seeded stream, aside rather than ahead of a neighbour of precedence); otherwise it waits.  That is the unjam
rule of `execution_rules` applied at every step instead of after the AGV's patience.
"""

from __future__ import annotations

import numpy as np

from agv_mujoco.fleet.conflicts import WAIT
from agv_mujoco.fleet.grid import FleetGrid
from agv_mujoco.fleet.observation import fleet_heuristic_observations, neighbour_table
from agv_mujoco.fleet.planners.base import Planner
from agv_mujoco.fleet.planners.execution_rules import unjam


class InheritancePlanner(Planner):
    name = "inheritance"

    def reset(self, fleet: FleetGrid, seed: int) -> None:
        self._table = neighbour_table(fleet)
        self._rng = np.random.default_rng(seed)

    def plan(self, fleet: FleetGrid) -> np.ndarray:
        obs = fleet_heuristic_observations(fleet, self._table)
        open_moves = fleet.action_masks()[:, :WAIT].astype(bool)
        return unjam(obs, open_moves, np.full(fleet.n, WAIT), np.ones(fleet.n, dtype=bool), self._rng)
