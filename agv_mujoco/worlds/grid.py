"""`GridWorld`: the paper's simulation, instant cell-to-cell moves with neighbours read straight from the map.

Its AGV knows its cell exactly unless the **pose error model** is on (`pose_error`, `heading_error_deg`; off by
default): then after every move the AGV's belief is its true cell centre plus a Gaussian error, drawn from a stream
seeded by the reset rng, so a policy can be trained on the localisation errors the physical AGV meets
(docs/explanation/localisation.md).  What the AGV decides on follows the belief, as on the physical AGV: the cell
it reports (`cell`, clamped to the map), and the LiDAR scan, cast from the true cell centre in the directions the
AGV believes (turned by the heading error) and registered from the believed position.  Moves, what the neighbours
physically are, and `true_cell` stay the truth.
"""

from __future__ import annotations

import math

import numpy as np

from agv_mujoco.maps.layout import Cell, Layout
from agv_mujoco.maps.planning import ACTION_DELTAS
from agv_mujoco.maps.scan import Scan, beam_angles, cast_on_grid, cast_rays
from agv_mujoco.worlds.base import Belief, MoveResult, Sensed, World, locate


class GridWorld(World):
    """Moves are instant and exact; a move into an obstacle or off the map is refused and the AGV stays.

    Args:
        pose_error: std (cells) of the believed position's error per axis, redrawn after every move; 0 (default)
            is an AGV that knows its cell.
        heading_error_deg: std (deg) of the believed heading's error (the grid AGV's true heading is 0), likewise.
    """

    name = "grid"

    def __init__(self, pose_error: float = 0.0, heading_error_deg: float = 0.0) -> None:
        if not (pose_error >= 0 and heading_error_deg >= 0):
            raise ValueError(f"pose_error and heading_error_deg must be >= 0, got {pose_error}, {heading_error_deg}")
        self._layout: Layout | None = None
        self._values: list[list[int]] = []
        self._cell: Cell = (0, 0)
        self.pose_error, self.heading_error = pose_error, math.radians(heading_error_deg)
        self.erring = pose_error > 0 or heading_error_deg > 0
        """Whether the pose error model is on."""
        self._errors: np.random.Generator | None = None
        self._offset = (0.0, 0.0, 0.0)
        """The belief's error: x, y (cells, x right, y up) and heading (rad)."""
        self.last_scan: Scan | None = None

    def reset(self, layout: Layout, start: Cell, rng: np.random.Generator) -> None:
        if layout is not self._layout:
            # Pad the value map by one obstacle ring so that sensing needs no bounds checks.
            # Nested lists: indexing them is several times cheaper than indexing numpy scalars, and a step is hot.
            self._values = np.pad(layout.values(), 1, constant_values=-1).tolist()
            self._layout = layout
        self._cell = start
        self._offset = (0.0, 0.0, 0.0)  # the AGV starts from a known pose, as the physical one
        if self.erring:  # its own stream, drawn from the reset rng only when the model is on
            self._errors = np.random.default_rng(int(rng.integers(2 ** 63)))

    @property
    def cell(self) -> Cell:
        if not self.erring:
            return self._cell
        return self._belief()[0]

    @property
    def true_cell(self) -> Cell:
        return self._cell

    @property
    def belief(self) -> Belief:
        return self._belief()[1] if self.erring else "ok"

    def _belief(self) -> tuple[Cell, Belief]:
        dx, dy, _ = self._offset
        believed = (self._cell[0] - math.floor(dy + 0.5), self._cell[1] + math.floor(dx + 0.5))
        return locate(self._layout, believed)

    def believed_pose(self) -> tuple[float, float, float]:
        """The belief in metres and radians, the world frame (x = col, y = rows - row, in cells times the size)."""
        s, (x, y) = self._layout.cell_size, self._layout.centre(self._cell)
        dx, dy, yaw = self._offset
        return x + dx * s, y + dy * s, yaw

    def sense(self) -> Sensed:
        r, c = self._cell[0] + 1, self._cell[1] + 1
        v = self._values
        sensed = v[r - 1][c], v[r + 1][c], v[r][c - 1], v[r][c + 1]
        if not self.erring:
            return sensed
        # The neighbours are what is physically there; the goal is recognised from the believed cell.
        here, goal = self.cell, self._layout.goal
        return tuple(-1 if value == -1 else int((here[0] + dr, here[1] + dc) == goal)
                     for value, (dr, dc) in zip(sensed, ACTION_DELTAS, strict=True))

    def scan(self, beams: int, max_range: float) -> Scan:
        if not self.erring:
            self.last_scan = grid_scan(self._layout, self._cell, beams, max_range)
            return self.last_scan
        layout, s = self._layout, self._layout.cell_size
        angles = beam_angles(beams)
        true_directions = angles - self._offset[2]  # the AGV believes heading e: its beams point e less far round
        centre = (self._cell[1] + 0.5, layout.rows - self._cell[0] - 0.5)
        ranges = cast_rays(layout.obstacles, centre, true_directions, max_range / s) * s
        x, y = layout.centre(self._cell)
        self.last_scan = Scan((x, y), true_directions, ranges, max_range)
        bx, by, yaw = self.believed_pose()
        return Scan((bx, by), angles, ranges, max_range, yaw)

    def move(self, action: int) -> MoveResult:
        dr, dc = ACTION_DELTAS[action]
        target = (self._cell[0] + dr, self._cell[1] + dc)
        blocked = self._values[target[0] + 1][target[1] + 1] == -1
        if not blocked:
            self._cell = target
        if not self.erring:
            return MoveResult(self._cell, blocked)
        e = self._errors.standard_normal(3)
        self._offset = (self.pose_error * float(e[0]), self.pose_error * float(e[1]), self.heading_error * float(e[2]))
        return MoveResult(self.cell, blocked)


def grid_scan(layout: Layout, cell: Cell, beams: int, max_range: float) -> Scan:
    """The grid's LiDAR (`GridWorld.scan`, `GridVectorEnv`): exact ray casting from the cell centre against the
    shelf cells and the walls around the map; `max_range` in metres."""
    s = layout.cell_size
    ranges = cast_on_grid(layout.obstacles, cell, beams, max_range / s) * s
    return Scan(layout.centre(cell), beam_angles(beams), ranges, max_range)
