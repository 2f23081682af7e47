"""The decentralised learned planner: a single-AGV policy on every AGV, the others only obstacles in its view.

Each AGV acts on its own observation, built exactly as in the single-AGV MDP (Eq. 2, plus the policy's observation
extension), in which a neighbouring AGV reads as an obstacle.  There is no communication and no reservation: two
AGVs heading for the same free cell conflict, and the fleet's rule (`agv_mujoco.fleet.conflicts`) decides.  Acting is
greedy over the moves the AGV does not sense as blocked (an AGV boxed in on all four sides waits); that mask uses
nothing beyond the observation.
"""

from __future__ import annotations

import numpy as np

from agv_mujoco import mdp
from agv_mujoco.fleet.conflicts import WAIT
from agv_mujoco.fleet.grid import FleetGrid
from agv_mujoco.fleet.planners.base import Planner


class LearnedPlanner(Planner):
    name = "learned"

    def __init__(self, policy) -> None:
        self.policy = policy
        self.mdp_config = mdp.MDPConfig(**policy.mdp)

    def observations(self, fleet: FleetGrid) -> np.ndarray:
        """Every AGV's observation in the policy's own MDP settings."""
        obs = fleet.observations()
        if self.mdp_config.observation_extension == "none":
            return obs
        cells, goals = fleet.rc(fleet.cells).tolist(), fleet.rc(fleet.goals).tolist()
        return np.stack([mdp.extended_observation(o, tuple(c), tuple(g), fleet.rows, fleet.cols, self.mdp_config)
                         for o, c, g in zip(obs, cells, goals, strict=True)])

    def plan(self, fleet: FleetGrid) -> np.ndarray:
        obs = self.observations(fleet)
        if obs.shape[1] != self.policy.network.spec.obs_dim:
            raise ValueError(f"the policy takes {self.policy.network.spec.obs_dim}-D observations, the fleet gives "
                             f"{obs.shape[1]}-D")
        q = self.policy.q_values(obs)
        free = obs[:, 2:6] != -1
        actions = np.argmax(np.where(free, q, -np.inf), axis=1)
        return np.where(free.any(axis=1), actions, WAIT)
