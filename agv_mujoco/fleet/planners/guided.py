"""PIBT on a guidance graph (`agv_mujoco.fleet.guidance_graph`): every move has a cost, and each AGV ranks its
candidate cells by their least cost to its goal over that graph instead of by their distance.  PIBT only ever looks
one step ahead; on a graph whose lanes have directions AGVs heading opposite ways take different lanes and stop
meeting head-on in the aisles.  With no preference anywhere every cost is the distance, and the planner is PIBT move
for move.

Where the preferences come from:

- `OneWayStreets` (`agv_mujoco.fleet.guidance_graph`): rows and columns alternately one way and the other, the same
  on every map.
- `LearnedGuidance`: a Q-network of the project's DQN core chooses each cell's two preferences, one decision per
  axis, from what the cell sees along and across it (`lane_features`: the parity of its line, which cells one and
  two steps away are free), trained on generated warehouses (`agv_mujoco.fleet.guidance_training`); a policy file
  with ``meta["guidance"]``.

The fleet's own figures (progress, deadlocks, task times) still use true distances, and so does a stuck AGV
(`agv_mujoco.fleet.planners.pibt`): it leaves the guidance until it gets closer to its goal.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from agv_mujoco.agents.policy import Policy
from agv_mujoco.fleet.grid import FleetGrid
from agv_mujoco.fleet.guidance_graph import GuidedCosts, OneWayStreets
from agv_mujoco.fleet.lanes import free_cells, lane_features
from agv_mujoco.fleet.planners.pibt import STALL_STEPS, PIBTPlanner
from agv_mujoco.maps.layout import Layout

CHOICES = 3
"""A learned guidance's actions per decision: the three preferences of `agv_mujoco.fleet.guidance_graph`."""
GUIDANCE_KIND = "lane-parity-reach2"
"""What `lane_features` computes, named in a learned guidance's file so a changed feature set is refused."""


def preferences_of(choices: np.ndarray) -> np.ndarray:
    """The choices of `lane_features`' rows (horizontal decisions, then vertical) -> (free cells, 2) preferences."""
    choices = np.asarray(choices, dtype=np.int64)
    return choices.reshape(2, -1).T.copy()


class LearnedGuidance:
    """Each decision (a cell's horizontal or vertical preference) is the argmax of a guidance Q-network over its
    `lane_features` row."""

    name = "guided-pibt"

    def __init__(self, policy: Policy) -> None:
        kind = policy.meta.get("guidance")
        if kind != GUIDANCE_KIND:
            raise ValueError(f"not a guidance policy for these features (its meta names {kind!r}, the planner "
                             f"computes {GUIDANCE_KIND!r})")
        self.policy = policy

    def preferences(self, layout: Layout) -> np.ndarray:
        return preferences_of(np.argmax(self.policy.q_values(lane_features(layout)), axis=1))


class GivenPreferences:
    """Preferences decided elsewhere (a training run's draws; zeros: none anywhere, plain PIBT), for a map with
    as many free cells."""

    name = "guided-pibt"

    def __init__(self, preferences: np.ndarray) -> None:
        self._preferences = np.asarray(preferences, dtype=np.int64)

    def preferences(self, layout: Layout) -> np.ndarray:
        if len(self._preferences) != len(free_cells(layout)):
            raise ValueError(f"{len(self._preferences)} preference pairs for {len(free_cells(layout))} free cells")
        return self._preferences


class GuidedPIBTPlanner(PIBTPlanner):
    """PIBT whose candidates are ranked by their least cost to the goal over `guidance`'s graph."""

    def __init__(self, guidance: OneWayStreets | LearnedGuidance | GivenPreferences,
                 stall_steps: int = STALL_STEPS) -> None:
        super().__init__(stall_steps)
        self.guidance = guidance
        self.name = guidance.name

    def reset(self, fleet: FleetGrid, seed: int) -> None:
        super().reset(fleet, seed)
        self._costs = GuidedCosts(fleet, self.guidance.preferences(fleet.layout))

    def distances(self, fleet: FleetGrid, stuck: np.ndarray) -> Callable[[np.ndarray], np.ndarray]:
        costs = self._costs
        if not stuck.any():
            return lambda cells: costs.at(fleet, cells)
        escaping = stuck[:, None]
        return lambda cells: np.where(escaping, fleet.goal_distances_at(cells), costs.at(fleet, cells))
