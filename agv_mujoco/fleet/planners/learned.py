"""The decentralised learned planner: a policy on every AGV, acting on that AGV's own observation.

A *fleet policy* (trained by `agv_mujoco.fleet.training`, its file's ``meta["fleet_observation"]`` naming the
observation) acts on `fleet_heuristic_observations`, which holds the map's distance field (named wherever its figures
appear), and may also wait (a fifth output).  Its AGVs follow `ExecutionRules` around the greedy choice (the right
of way and unjamming, `agv_mujoco.fleet.planners.execution_rules`; `NO_RULES` runs the network alone).  A
*single-AGV policy* acts on the MDP's observation as follows.

Each AGV acts on its own observation, built exactly as in the single-AGV MDP (Eq. 2, the policy's observation kind
and extension), in which another AGV reads as an obstacle: a neighbour value of -1 and, for the LiDAR kinds, a cell
that stops the beams (on the grid an AGV fills its cell, as a shelf does).  There is no communication and no
reservation: two AGVs heading for the same free cell conflict, and the fleet's rule (`agv_mujoco.fleet.conflicts`)
decides.  Acting is greedy over the moves the AGV does not sense as blocked (an AGV boxed in on all four sides
waits); that mask is what the AGV senses, the fleet's `FleetGrid.action_masks`, as an env's ``info["action_mask"]``.
"""

from __future__ import annotations

import numpy as np

from agv_mujoco.agents.runtime import configure_cpu
from agv_mujoco.envs import mdp
from agv_mujoco.envs.memory import EpisodeMemory
from agv_mujoco.fleet.conflicts import WAIT
from agv_mujoco.fleet.grid import FleetGrid
from agv_mujoco.fleet.guidance_graph import GuidedCosts, OneWayStreets
from agv_mujoco.fleet.lanes import cell_lane_features
from agv_mujoco.fleet.observation import (
    LANES_KIND,
    OBSERVATION_DIMS,
    ONE_WAY_KIND,
    fleet_heuristic_observations,
    neighbour_table,
)
from agv_mujoco.fleet.planners.base import Planner
from agv_mujoco.fleet.planners.execution_rules import (
    ExecutionRules,
    ProgressClock,
    RuleCounts,
    right_of_way_mask,
    unjam,
)
from agv_mujoco.maps.scan import Scan, beam_angles, cast_on_grid


def fleet_observations(fleet: FleetGrid, config: mdp.MDPConfig,
                       memories: list[EpisodeMemory | None] | None = None) -> np.ndarray:
    """Every AGV's observation under `config` (its observation kind and extension), the other AGVs as obstacles;
    the "memory" kind adds each AGV's scan to its own `memories[i]` (`TaskMemories`)."""
    obs = fleet.observations()
    if config.observation_extension == "none" and not config.senses_scan:
        return obs
    cells, goals = fleet.rc(fleet.cells).tolist(), fleet.rc(fleet.goals).tolist()
    occupied = fleet.layout.obstacles.copy()
    occupied.ravel()[fleet.cells] = True
    rows = []
    memories = memories or [None] * len(obs)
    for sensed, cell, goal, memory in zip(fleet.sense().tolist(), map(tuple, cells), map(tuple, goals), memories,
                                          strict=True):
        sensing = None
        if config.senses_scan:
            sensing = mdp.sensing_features(cell, goal, _scan(fleet, config, occupied, cell), fleet.layout.cell_size,
                                           fleet.layout.centre(cell), config, memory, fleet.t)
        rows.append(mdp.observation(cell, goal, (fleet.rows, fleet.cols), tuple(sensed), config, sensing))
    return np.stack(rows)


def _scan(fleet: FleetGrid, config: mdp.MDPConfig, occupied: np.ndarray, cell: tuple[int, int]) -> Scan:
    """The LiDAR sweep from `cell` with every other AGV in the way (the grid world's exact casting)."""
    s = fleet.layout.cell_size
    occupied[cell] = False
    ranges = cast_on_grid(occupied, cell, config.lidar_beams, config.lidar_range)
    occupied[cell] = True
    return Scan(fleet.layout.centre(cell), beam_angles(config.lidar_beams), ranges * s, config.lidar_range * s)


def one_way_costs(fleet: FleetGrid) -> GuidedCosts:
    """The one-way streets' costs to every AGV's goal, which the ``fleet-heuristic-one-way`` observation reads."""
    return GuidedCosts(fleet, OneWayStreets().preferences(fleet.layout))


class TaskMemories:
    """Each AGV's own memory for the "memory" observation kind, one `EpisodeMemory` per task: a task is what an
    episode is to the single-AGV MDP (the policy learned to read its visits and scans since the episode began), so
    an AGV that is sent to a new goal starts a new memory.  Other AGVs enter it as the obstacles its scans saw them
    as, and later free passes outvote them once they have moved on."""

    def __init__(self, config: mdp.MDPConfig) -> None:
        self.config = config
        self.memories: list[EpisodeMemory | None] = []
        self.goals: np.ndarray | None = None

    def current(self, fleet: FleetGrid) -> list[EpisodeMemory | None]:
        """The memories for this step, a fresh one for every AGV whose goal changed since the last step."""
        if self.goals is None or len(self.goals) != len(fleet.goals):
            self.memories, self.goals = [None] * len(fleet.goals), np.full(len(fleet.goals), -1)
        for i in np.flatnonzero(fleet.goals != self.goals):
            self.memories[i] = mdp.new_memory((fleet.rows, fleet.cols), self.config)
        self.goals = fleet.goals.copy()
        return self.memories


class LearnedPlanner(Planner):
    name = "learned"

    def __init__(self, policy, rules: ExecutionRules | None = None) -> None:
        """`rules`: what a fleet policy's AGVs do around the greedy choice (default `ExecutionRules()`); a
        single-AGV policy has no fleet channels to read them from and runs without."""
        configure_cpu()  # the network acts every plan step: one torch thread, like every other acting loop
        self.policy = policy
        self.mdp_config = mdp.MDPConfig(**policy.mdp)
        kind = policy.meta.get("fleet_observation")
        if kind is not None and kind not in OBSERVATION_DIMS:
            raise ValueError(f"the policy acts on a fleet observation {kind!r} this version does not know")
        self.fleet_policy = kind is not None
        self.reads_lanes = kind in (LANES_KIND, ONE_WAY_KIND)
        self.reads_one_way = kind == ONE_WAY_KIND
        self.rules = (rules or ExecutionRules()) if self.fleet_policy else None
        self._table: np.ndarray | None = None
        self._lanes: np.ndarray | None = None
        self._guided: GuidedCosts | None = None
        self._memories = TaskMemories(self.mdp_config)
        self.rule_counts = RuleCounts()

    def reset(self, fleet: FleetGrid, seed: int) -> None:
        self._table = neighbour_table(fleet) if self.fleet_policy else None
        self._lanes = cell_lane_features(fleet.layout) if self.reads_lanes else None
        self._guided = one_way_costs(fleet) if self.reads_one_way else None
        self._memories = TaskMemories(self.mdp_config)
        self._clock = ProgressClock()
        self._rng = np.random.default_rng(seed)
        self.rule_counts = RuleCounts()

    def diagnostics(self) -> dict:
        if self.rules is None:
            return {}
        return {"execution_rules": {"right_of_way": self.rules.right_of_way, "patience": self.rules.patience,
                                    "changed_actions": self.rule_counts.as_dict()}}

    def observations(self, fleet: FleetGrid) -> np.ndarray:
        """Every AGV's observation: the fleet observation for a fleet policy, else the policy's own MDP's."""
        if self.fleet_policy:
            return fleet_heuristic_observations(fleet, self._table, self._lanes, self._guided)
        memories = self._memories.current(fleet) if self.mdp_config.remembers else None
        return fleet_observations(fleet, self.mdp_config, memories)

    def values(self, fleet: FleetGrid) -> tuple[np.ndarray, np.ndarray]:
        """Every AGV's observation and the network's Q-values for it (ValueError when the sizes disagree)."""
        obs = self.observations(fleet)
        if obs.shape[1] != self.policy.module.spec.obs_dim:
            raise ValueError(f"the policy takes {self.policy.module.spec.obs_dim}-D observations, the fleet gives "
                             f"{obs.shape[1]}-D")
        return obs, self.policy.q_values(obs)

    def plan(self, fleet: FleetGrid) -> np.ndarray:
        obs, q = self.values(fleet)
        masks = fleet.action_masks().astype(bool)
        allowed = masks[:, :q.shape[1]].copy()  # a fleet policy may also wait, always
        greedy = self.greedy(q, allowed)
        if self.rules is None:
            return greedy
        actions = greedy
        if self.rules.right_of_way:
            allowed[:, :WAIT] &= right_of_way_mask(obs)
            actions = self.greedy(q, allowed)
            self.rule_counts.right_of_way += int((actions != greedy).sum())
        if self.rules.patience is not None:
            stuck = self._clock.tick(fleet.goals, fleet.goal_distances())
            chosen = actions
            actions = unjam(obs, masks[:, :WAIT], chosen, stuck >= self.rules.patience, self._rng)
            self.rule_counts.unjam += int((actions != chosen).sum())
        self.rule_counts.agv_steps += len(actions)
        return actions

    @staticmethod
    def greedy(q: np.ndarray, allowed: np.ndarray) -> np.ndarray:
        """The best allowed action of every row of `q` (waiting where nothing is allowed): the network alone."""
        actions = np.argmax(np.where(allowed, q, -np.inf), axis=1)
        return np.where(allowed.any(axis=1), actions, WAIT)
