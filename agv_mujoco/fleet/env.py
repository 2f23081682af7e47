"""The fleet as environments: a PettingZoo `ParallelEnv` for all AGVs, and a gymnasium view of one AGV among others.

Both keep the single-AGV MDP per AGV: the observation is Eq. 2 (other AGVs read as obstacles in the four neighbour
values), the reward Eq. 3 with `MDPConfig`'s settings.  The action space adds a fifth action, wait (4), that a fleet
needs and the single-AGV MDP does not; a single-AGV policy simply never takes it.

Every agent's info holds ``action_mask``, its moves not sensed as blocked (another AGV counts) and wait, always
(`FleetGrid.action_masks`).

- `FleetParallelEnv`: agents ``agv_0 .. agv_{N-1}``, all acting at once.  Tasks are lifelong (an AGV that arrives gets
  its next goal and carries on), so no agent terminates; every agent is truncated after `max_steps`.
- `FleetAgentEnv`: AGV 0 is yours; the others follow a named planner (PIBT by default) that plans for the whole fleet
  without knowing what AGV 0 will do, and conflicts are settled by the fleet's rule (the lowest id, AGV 0, wins a
  contested cell).  An episode is one task: it ends when AGV 0 reaches its goal, or is truncated at the single-AGV
  episode cap of the map (`mdp.episode_cap`).
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from pettingzoo import ParallelEnv

from agv_mujoco.envs import mdp
from agv_mujoco.fleet.conflicts import N_FLEET_ACTIONS
from agv_mujoco.fleet.grid import FleetGrid
from agv_mujoco.fleet.planners import make_planner
from agv_mujoco.fleet.tasks import TaskKind
from agv_mujoco.maps.layout import Layout
from agv_mujoco.maps.specs import resolve


def _layout(map: str | Layout) -> Layout:
    return map if isinstance(map, Layout) else resolve(map).sample(np.random.default_rng(0))


def _spaces() -> tuple[gym.spaces.Box, gym.spaces.Discrete]:
    return gym.spaces.Box(-1.0, 1.0, shape=(mdp.OBS_DIM,), dtype=np.float32), gym.spaces.Discrete(N_FLEET_ACTIONS)


def _info(fleet: FleetGrid, agv: int, masks: np.ndarray) -> dict[str, Any]:
    """AGV `agv`'s info: its cell, goal, tasks done and ``action_mask`` (row `agv` of `FleetGrid.action_masks`)."""
    cell, goal = divmod(int(fleet.cells[agv]), fleet.cols), divmod(int(fleet.goals[agv]), fleet.cols)
    return {"cell": cell, "goal": goal, "tasks_completed": int(fleet.streams.legs[agv] - 1),
            "action_mask": masks[agv]}


class FleetParallelEnv(ParallelEnv):
    """N AGVs on one map with lifelong task streams (`agv_mujoco.fleet.tasks`), as a PettingZoo parallel env."""

    metadata = {"name": "agv_fleet_v0", "render_modes": []}

    def __init__(self, map: str | Layout = "warehouse-20x30", agvs: int = 8, tasks: TaskKind = "shelves",
                 max_steps: int = 1000, mdp_config: mdp.MDPConfig | None = None) -> None:
        if max_steps < 1:
            raise ValueError(f"max_steps must be at least 1, got {max_steps}")
        self.layout = _layout(map)
        self.n, self.tasks, self.max_steps = agvs, tasks, max_steps
        self.mdp_config = mdp_config or mdp.MDPConfig()
        self.possible_agents = [f"agv_{i}" for i in range(agvs)]
        self.agents: list[str] = []
        self._obs_space, self._act_space = _spaces()
        self.fleet = FleetGrid(self.layout, agvs, tasks, 0, mdp_config=self.mdp_config)  # validates the fleet size

    def observation_space(self, agent: str) -> gym.spaces.Box:
        return self._obs_space

    def action_space(self, agent: str) -> gym.spaces.Discrete:
        return self._act_space

    def reset(self, seed: int | None = None, options: dict | None = None):
        if seed is None:
            seed = int(np.random.SeedSequence().entropy % (2 ** 31))
        self.fleet = FleetGrid(self.layout, self.n, self.tasks, seed, mdp_config=self.mdp_config)
        self.agents = list(self.possible_agents)
        obs, masks = self.fleet.observations(), self.fleet.action_masks()
        return ({a: obs[i] for i, a in enumerate(self.agents)},
                {a: _info(self.fleet, i, masks) for i, a in enumerate(self.agents)})

    def step(self, actions: dict[str, int]):
        if not self.agents:
            raise RuntimeError("every agent is done: call reset() first")
        joint = np.array([int(actions.get(a, 4)) for a in self.possible_agents], dtype=np.int64)
        result = self.fleet.step(joint)
        obs, masks = self.fleet.observations(), self.fleet.action_masks()
        truncated = self.fleet.t >= self.max_steps
        ids = range(self.n)
        infos = {a: {**_info(self.fleet, i, masks), "arrived": bool(result.arrived[i]),
                     "conflict": bool(result.resolution.conflicts[i]), "bumped": bool(result.resolution.bumped[i])}
                 for a, i in zip(self.possible_agents, ids, strict=True)}
        out = (
            {a: obs[i] for a, i in zip(self.possible_agents, ids, strict=True)},
            {a: float(result.rewards[i]) for a, i in zip(self.possible_agents, ids, strict=True)},
            dict.fromkeys(self.possible_agents, False),
            dict.fromkeys(self.possible_agents, truncated),
            infos,
        )
        if truncated:
            self.agents = []
        return out


class FleetAgentEnv(gym.Env):
    """AGV 0 of a fleet as a gymnasium env; the other AGVs follow `planner` (see the module doc)."""

    metadata = {"render_modes": []}

    def __init__(self, map: str | Layout = "warehouse-20x30", agvs: int = 8, planner: str = "pibt",
                 tasks: TaskKind = "shelves", mdp_config: mdp.MDPConfig | None = None) -> None:
        self.layout = _layout(map)
        self.n, self.tasks = agvs, tasks
        self.planner = make_planner(planner)
        self.mdp_config = mdp_config or mdp.MDPConfig()
        self.observation_space, self.action_space = _spaces()
        self.max_steps = mdp.episode_cap(self.layout, self.mdp_config)
        self.fleet = FleetGrid(self.layout, agvs, tasks, 0, mdp_config=self.mdp_config)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        fleet_seed = int(self.np_random.integers(2 ** 31))
        self.fleet = FleetGrid(self.layout, self.n, self.tasks, fleet_seed, mdp_config=self.mdp_config)
        self.planner.reset(self.fleet, fleet_seed)
        self._steps = 0
        return self.fleet.observations()[0], _info(self.fleet, 0, self.fleet.action_masks())

    def step(self, action):
        action = int(action)
        if not 0 <= action < N_FLEET_ACTIONS:
            raise ValueError(f"action must be 0..4 (up, down, left, right, wait), got {action}")
        joint = self.planner.plan(self.fleet)
        joint[0] = action
        result = self.fleet.step(joint)
        self._steps += 1
        terminated = bool(result.arrived[0])
        truncated = bool(mdp.truncated(self._steps, self.max_steps, terminated))
        info = {**_info(self.fleet, 0, self.fleet.action_masks()), "conflict": bool(result.resolution.conflicts[0]),
                "bumped": bool(result.resolution.bumped[0]), "step": self._steps}
        return self.fleet.observations()[0], float(result.rewards[0]), terminated, truncated, info

    def action_masks(self) -> np.ndarray:
        """AGV 0's allowed actions now, (5,) bool (as ``info["action_mask"]``)."""
        return self.fleet.action_masks()[0]
