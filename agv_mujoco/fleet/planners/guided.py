"""PIBT on a guidance graph: every move has a cost, and each AGV ranks its candidate cells by their least cost to its
goal over that graph instead of by their distance.

A guidance graph (Zhang et al., "Guidance Graph Optimization for Lifelong Multi-Agent Path Finding", IJCAI 2024)
steers the fleet's traffic without planning it: when moving against a lane's direction costs more, AGVs heading
opposite ways take different lanes, and PIBT, which only ever looks one step ahead, stops meeting head-on in the
aisles.  Here a guidance graph comes from each free cell's two *preferences*, a horizontal one (none, left or
right) and a vertical one (none, up or down): leaving the cell against a preference costs `STRENGTH`, every other
move 1.  With no preference anywhere every cost is the distance, and the planner is PIBT move for move.

Where the preferences come from:

- `OneWayStreets`: the hand-made classic, rows alternately right and left, columns alternately down and up (a
  Manhattan grid of one-way streets), the same on every map.
- `LearnedGuidance`: a Q-network of the project's DQN core chooses each cell's two preferences, one decision per
  axis, from what the cell sees along and across it (`lane_features`: the parity of its line, which cells one and
  two steps away are free), trained on generated warehouses (`agv_mujoco.fleet.guidance_training`); a policy file
  with ``meta["guidance"]``.

`STRENGTH` 3 was chosen on generated warehouses (one-way streets with 2, 3 and 4 gave the same throughput within
1-4 %, 3 and 4 the best).  The fleet's own figures (progress, deadlocks, task times) still use true distances, and
so does a stuck AGV (`agv_mujoco.fleet.planners.pibt`): it leaves the guidance until it gets closer to its goal.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from agv_mujoco.agents.policy import Policy
from agv_mujoco.fleet.distances import DistanceTable
from agv_mujoco.fleet.grid import FleetGrid
from agv_mujoco.fleet.lanes import free_cells, lane_features
from agv_mujoco.fleet.planners.pibt import STALL_STEPS, PIBTPlanner
from agv_mujoco.maps.layout import Layout

STRENGTH = 3
"""Cost of a move against a cell's preference (every other move costs 1)."""
NO_PREFERENCE, FIRST, SECOND = 0, 1, 2
"""A preference along one axis, a learned guidance's three actions: none, left or up, right or down."""
CHOICES = 3
GUIDANCE_KIND = "lane-parity-reach2"
"""What `lane_features` computes, named in a learned guidance's file so a changed feature set is refused."""


def move_costs(preferences: np.ndarray, strength: int = STRENGTH) -> np.ndarray:
    """(free cells, 4) cost of leaving each free cell by action up, down, left, right, from its (horizontal,
    vertical) preferences: `strength` against a preference, 1 otherwise."""
    horizontal, vertical = preferences[:, 0], preferences[:, 1]
    against = np.stack([vertical == SECOND, vertical == FIRST, horizontal == SECOND, horizontal == FIRST], axis=1)
    return np.where(against, strength, 1).astype(np.int64)


def preferences_of(choices: np.ndarray) -> np.ndarray:
    """The choices of `lane_features`' rows (horizontal decisions, then vertical) -> (free cells, 2) preferences."""
    choices = np.asarray(choices, dtype=np.int64)
    return choices.reshape(2, -1).T.copy()


class OneWayStreets:
    """Rows alternately right (even rows) and left, columns alternately down (even columns) and up."""

    name = "one-way-pibt"

    def preferences(self, layout: Layout) -> np.ndarray:
        r, c = np.divmod(free_cells(layout), layout.cols)
        return np.stack([np.where(r % 2 == 0, SECOND, FIRST), np.where(c % 2 == 0, SECOND, FIRST)], axis=1)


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
        self.costs = move_costs(self.guidance.preferences(fleet.layout))
        self._table = DistanceTable(fleet.layout, costs=self.costs)
        self._table.reserve(fleet.n)
        self._pinned = fleet.goals.copy()
        self._rows = np.array([self._table.pin(g) for g in self._pinned.tolist()], dtype=np.int64)

    def distances(self, fleet: FleetGrid, stuck: np.ndarray) -> Callable[[np.ndarray], np.ndarray]:
        for agv in np.flatnonzero(fleet.goals != self._pinned).tolist():
            self._table.unpin(int(self._pinned[agv]))
            self._pinned[agv] = fleet.goals[agv]
            self._rows[agv] = self._table.pin(int(self._pinned[agv]))
        rows = self._rows[:, None]
        if not stuck.any():
            return lambda cells: self._table.lookup(rows, cells)
        escaping = stuck[:, None]
        return lambda cells: np.where(escaping, fleet.goal_distances_at(cells), self._table.lookup(rows, cells))
