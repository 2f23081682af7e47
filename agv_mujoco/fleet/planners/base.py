"""What a fleet planner is: every step it reads the fleet and returns one action per AGV (0..3 moves, 4 wait).

Planners see the whole `FleetGrid` (cells, goals, the map, the shared distance table); a decentralised one reads
only each AGV's own observation from it.  `move_table` is the graph every search planner walks.
"""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np

from agv_mujoco.fleet.grid import FleetGrid
from agv_mujoco.maps.layout import Layout


class Planner(ABC):
    """A fleet planner; `reset` is called once per run before the first `plan`."""

    name: str = "planner"

    def reset(self, fleet: FleetGrid, seed: int) -> None:  # noqa: B027 - stateless planners need nothing
        """Prepare for a run on `fleet`; `seed` drives any tie-breaking."""

    @abstractmethod
    def plan(self, fleet: FleetGrid) -> np.ndarray:
        """(N,) actions for the next step."""

    def diagnostics(self) -> dict:
        """What the planner has to add to a run's report (e.g. how often a rule overrode a policy)."""
        return {}


def move_table(layout: Layout) -> list[list[tuple[int, int]]]:
    """For every flat cell, the (action, neighbour cell) pairs of its free 4-neighbours, in action order."""
    rows, cols = layout.shape
    free = ~layout.obstacles
    table: list[list[tuple[int, int]]] = []
    for r in range(rows):
        for c in range(cols):
            moves = []
            for action, (dr, dc) in enumerate(((-1, 0), (1, 0), (0, -1), (0, 1))):
                nr, nc = r + dr, c + dc
                if 0 <= nr < rows and 0 <= nc < cols and free[nr, nc]:
                    moves.append((action, nr * cols + nc))
            table.append(moves)
    return table


def action_between(here: int, there: int, cols: int) -> int:
    """The fleet action that takes flat cell `here` to its neighbour (or itself) `there`."""
    delta = there - here
    if delta == 0:
        return 4
    return {-cols: 0, cols: 1, -1: 2, 1: 3}[delta]
