"""What a fleet planner is: every step it reads the fleet and returns one action per AGV (0..3 moves, 4 wait).

Planners see the whole `FleetGrid` (cells, goals, the map, the shared distance table); a decentralised one reads
only each AGV's own observation from it.  `neighbour_cells` is the graph every search planner walks.
"""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np

from agv_mujoco.fleet.conflicts import WAIT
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


def neighbour_cells(layout: Layout) -> list[list[int]]:
    """For every flat cell, its free 4-neighbours (flat cells) in action order (up, down, left, right)."""
    rows, cols = layout.shape
    free = ~layout.obstacles
    padded = np.pad(free, 1)
    flat = np.arange(rows * cols).reshape(rows, cols)
    found = []
    for dr, dc in ((-1, 0), (1, 0), (0, -1), (0, 1)):
        ok = padded[1 + dr:1 + dr + rows, 1 + dc:1 + dc + cols]
        found.append(np.where(ok, flat + dr * cols + dc, -1).ravel())
    return [[v for v in around if v >= 0] for around in np.stack(found, axis=1).tolist()]


def actions_between(here: np.ndarray, there: np.ndarray, cols: int) -> np.ndarray:
    """(N,) the fleet actions that take flat cells `here` to their neighbours (or themselves) `there`."""
    delta = np.asarray(there, dtype=np.int64) - np.asarray(here, dtype=np.int64)
    actions = np.full(len(delta), WAIT, dtype=np.int64)
    known = delta == 0
    for action, step in enumerate((-cols, cols, -1, 1)):
        actions[delta == step] = action
        known |= delta == step
    if not known.all():
        raise ValueError(f"cells {np.flatnonzero(~known)[:5].tolist()} are not next to where their AGVs stand")
    return actions
