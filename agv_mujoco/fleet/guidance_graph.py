"""A guidance graph: a cost for every move of the map, and every AGV's least cost to its goal over it.

A guidance graph (Zhang et al., "Guidance Graph Optimization for Lifelong Multi-Agent Path Finding", IJCAI 2024)
steers a fleet's traffic without planning it: when moving against a lane's direction costs more, AGVs heading
opposite ways take different lanes.  Here it comes from each free cell's two *preferences*, a horizontal one (none,
left or right) and a vertical one (none, up or down): leaving the cell against a preference costs `STRENGTH`, every
other move 1.  With no preference anywhere every cost is the distance.

Two users read it: PIBT on the graph (`agv_mujoco.fleet.planners.guided`, which ranks each AGV's candidates by their
cost) and the fleet policy on the ``fleet-heuristic-one-way`` observation (`agv_mujoco.fleet.observation`, which
shows each move's change of that cost), both through `GuidedCosts`, so both see the same costs.
"""

from __future__ import annotations

import numpy as np

from agv_mujoco.fleet.distances import DistanceTable
from agv_mujoco.fleet.grid import FleetGrid
from agv_mujoco.fleet.lanes import free_cells
from agv_mujoco.maps.layout import Layout

STRENGTH = 3
"""Cost of a move against a cell's preference (every other move costs 1).  Chosen on generated warehouses (one-way
streets with 2, 3 and 4 gave the same throughput within 1-4 %, 3 and 4 the best)."""
NO_PREFERENCE, FIRST, SECOND = 0, 1, 2
"""A preference along one axis: none, left or up, right or down."""


def move_costs(preferences: np.ndarray, strength: int = STRENGTH) -> np.ndarray:
    """(free cells, 4) cost of leaving each free cell by action up, down, left, right, from its (horizontal,
    vertical) preferences: `strength` against a preference, 1 otherwise."""
    horizontal, vertical = preferences[:, 0], preferences[:, 1]
    against = np.stack([vertical == SECOND, vertical == FIRST, horizontal == SECOND, horizontal == FIRST], axis=1)
    return np.where(against, strength, 1).astype(np.int64)


class OneWayStreets:
    """The hand-made classic: rows alternately right (even rows) and left, columns alternately down (even columns)
    and up, a Manhattan grid of one-way streets, the same on every map."""

    name = "one-way-pibt"

    def preferences(self, layout: Layout) -> np.ndarray:
        r, c = np.divmod(free_cells(layout), layout.cols)
        return np.stack([np.where(r % 2 == 0, SECOND, FIRST), np.where(c % 2 == 0, SECOND, FIRST)], axis=1)


class GuidedCosts:
    """Every AGV's least cost to its current goal over a guidance graph (`move_costs` of `preferences`): one cost
    field per goal (`DistanceTable` with costs), pinned while some AGV heads for it, re-pinned when a goal changes."""

    def __init__(self, fleet: FleetGrid, preferences: np.ndarray) -> None:
        self.costs = move_costs(preferences)
        self._table = DistanceTable(fleet.layout, costs=self.costs)
        self._table.reserve(fleet.n)
        self._pinned = fleet.goals.copy()
        self._rows = np.array([self._table.pin(g) for g in self._pinned.tolist()], dtype=np.int64)

    def at(self, fleet: FleetGrid, cells: np.ndarray) -> np.ndarray:
        """(N, k) least cost from `cells[i, j]` (flat cells) to AGV i's current goal, -1 where unreachable."""
        for agv in np.flatnonzero(fleet.goals != self._pinned).tolist():
            self._table.unpin(int(self._pinned[agv]))
            self._pinned[agv] = fleet.goals[agv]
            self._rows[agv] = self._table.pin(int(self._pinned[agv]))
        return self._table.lookup(self._rows[:, None], cells)
