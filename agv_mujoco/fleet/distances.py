"""Distances to goals, computed once per goal cell and shared by the metrics and every planner of a run.

A lifelong run sends AGVs to the same shelf faces and docks again and again, so a breadth-first field per goal
(`agv_mujoco.maps.planning.distance_field`) is computed on first use and kept: on a 60x60 warehouse every field costs
about a millisecond once, and a lookup afterwards is a list index.
"""

from __future__ import annotations

import numpy as np

from agv_mujoco.maps.layout import Layout
from agv_mujoco.maps.planning import distance_field


class DistanceTable:
    """`field(goal)`: moves from every cell to flat cell `goal` as a flat int32 array (-1 where unreachable);
    `row(goal)`: the same as a Python list, which planners index in their inner loops."""

    def __init__(self, layout: Layout) -> None:
        self.layout = layout
        self._fields: dict[int, np.ndarray] = {}
        self._rows: dict[int, list[int]] = {}

    def field(self, goal: int) -> np.ndarray:
        found = self._fields.get(goal)
        if found is None:
            found = distance_field(self.layout.obstacles, divmod(goal, self.layout.cols)).ravel()
            self._fields[goal] = found
        return found

    def row(self, goal: int) -> list[int]:
        found = self._rows.get(goal)
        if found is None:
            found = self._rows[goal] = self.field(goal).tolist()
        return found
