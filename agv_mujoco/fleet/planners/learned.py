"""The decentralised learned planner: a single-AGV policy on every AGV, the others only obstacles in its view.

Each AGV acts on its own observation, built exactly as in the single-AGV MDP (Eq. 2, the policy's observation kind
and extension), in which another AGV reads as an obstacle: a neighbour value of -1 and, for the LiDAR kinds, a cell
that stops the beams (on the grid an AGV fills its cell, as a shelf does).  There is no communication and no
reservation: two AGVs heading for the same free cell conflict, and the fleet's rule (`agv_mujoco.fleet.conflicts`)
decides.  Acting is greedy over the moves the AGV does not sense as blocked (an AGV boxed in on all four sides
waits); that mask uses nothing beyond the observation.
"""

from __future__ import annotations

import numpy as np

from agv_mujoco import mdp
from agv_mujoco.fleet.conflicts import WAIT
from agv_mujoco.fleet.grid import FleetGrid
from agv_mujoco.fleet.planners.base import Planner
from agv_mujoco.scan import Scan, beam_angles, cast_on_grid


def fleet_observations(fleet: FleetGrid, config: mdp.MDPConfig) -> np.ndarray:
    """Every AGV's observation under `config` (its observation kind and extension), the other AGVs as obstacles."""
    obs = fleet.observations()
    if config.observation_extension == "none" and not config.senses_scan:
        return obs
    cells, goals = fleet.rc(fleet.cells).tolist(), fleet.rc(fleet.goals).tolist()
    occupied = fleet.layout.obstacles.copy()
    occupied.ravel()[fleet.cells] = True
    rows = []
    for o, cell, goal in zip(obs, map(tuple, cells), map(tuple, goals), strict=True):
        sensing = None
        if config.senses_scan:
            sensing = mdp.sensing_features(cell, goal, _scan(fleet, config, occupied, cell), fleet.layout.cell_size,
                                           fleet.layout.centre(cell), config)
        rows.append(mdp.observation(cell, goal, (fleet.rows, fleet.cols), tuple(o[2:6]), config, sensing))
    return np.stack(rows)


def _scan(fleet: FleetGrid, config: mdp.MDPConfig, occupied: np.ndarray, cell: tuple[int, int]) -> Scan:
    """The LiDAR sweep from `cell` with every other AGV in the way (the grid world's exact casting)."""
    s = fleet.layout.cell_size
    occupied[cell] = False
    ranges = cast_on_grid(occupied, cell, config.lidar_beams, config.lidar_range)
    occupied[cell] = True
    return Scan(fleet.layout.centre(cell), beam_angles(config.lidar_beams), ranges * s, config.lidar_range * s)


class LearnedPlanner(Planner):
    name = "learned"

    def __init__(self, policy) -> None:
        self.policy = policy
        self.mdp_config = mdp.MDPConfig(**policy.mdp)

    def observations(self, fleet: FleetGrid) -> np.ndarray:
        """Every AGV's observation in the policy's own MDP settings."""
        return fleet_observations(fleet, self.mdp_config)

    def plan(self, fleet: FleetGrid) -> np.ndarray:
        obs = self.observations(fleet)
        if obs.shape[1] != self.policy.module.spec.obs_dim:
            raise ValueError(f"the policy takes {self.policy.module.spec.obs_dim}-D observations, the fleet gives "
                             f"{obs.shape[1]}-D")
        q = self.policy.q_values(obs)
        free = obs[:, 2:6] != -1
        actions = np.argmax(np.where(free, q, -np.inf), axis=1)
        return np.where(free.any(axis=1), actions, WAIT)
