"""`DynamicGridWorld`: the grid world with people and forklifts, who occupy the cells their bodies overlap.

The obstacles move on the AGV's clock: each `move` (or `WAIT`) is one step of `Traffic.step_seconds`. `occupied`
holds the cells their outlines overlap (what the fleet plans around and the drawings show). The AGV senses them
as the physical AGV's sensors do, by rays against their outlines (`geometry.ray_hits`), so that both worlds give
the same observations: a neighbour reads -1 when the ray from the cell centre along that axis meets a body
between the rangefinder (`SENSOR_OFFSET` out) and the next cell's far side (the physical rangefinders' threshold),
and the LiDAR's beams stop at the first outline or shelf. A move towards a neighbour sensed as an obstacle is
refused, as a move into a shelf is. Contacts and near misses are checked at the crowd's substeps with the AGV
gliding from cell centre to cell centre through the step (`events`).
"""

from __future__ import annotations

import numpy as np

from agv_mujoco.maps.dynamic import DynamicConfig
from agv_mujoco.maps.layout import WAIT, Cell, Layout
from agv_mujoco.maps.planning import ACTION_DELTAS
from agv_mujoco.maps.scan import Scan, beam_angles, cast_on_grid
from agv_mujoco.worlds.base import MoveResult, Sensed
from agv_mujoco.worlds.dynamic.events import ContactLedger, StepEvents
from agv_mujoco.worlds.dynamic.geometry import covered_cells, distances, ray_hits
from agv_mujoco.worlds.dynamic.traffic import SUBSTEPS, Traffic
from agv_mujoco.worlds.grid import GridWorld

SENSOR_OFFSET = 0.18
"""How far from the chassis centre the physical AGV's nearest rangefinders sit (agv.xml: 0.25 m front and back,
0.18 m left and right); a body closer than that is inside the AGV's outline, in contact."""
AXIS_ANGLES = np.array([np.pi / 2, -np.pi / 2, np.pi, 0.0])
"""World direction of each action (up, down, left, right)."""


class DynamicGridWorld(GridWorld):
    """A `GridWorld` whose aisles hold the moving obstacles of `config`, drawn anew at every reset."""

    def __init__(self, config: DynamicConfig) -> None:
        super().__init__()
        self.dynamic = config
        self.traffic: Traffic | None = None
        self.steps = 0

    def reset(self, layout: Layout, start: Cell, rng: np.random.Generator) -> None:
        seed = int(rng.integers(2 ** 63))  # first, as the physical world draws it: both get the same traffic
        super().reset(layout, start, rng)
        self.traffic = Traffic(layout, self.dynamic, seed, start)
        self.ledger = ContactLedger(self.traffic.bodies, self.dynamic.near_miss)
        self.steps = 0
        self._occupy()

    def _occupy(self) -> None:
        xy, yaw = self.traffic.poses(self.steps, self._agv_state(self._cell, self._cell, 0.0))
        self.occupied = covered_cells(self._layout, self.traffic.kinds, xy, yaw, self.traffic.half)

    def poses(self) -> tuple[np.ndarray, np.ndarray]:
        """Every body's (x, y) and yaw now (for recorders and drawings)."""
        return self.traffic.poses(self.steps)

    def sense(self) -> Sensed:
        values = list(super().sense())
        xy, yaw = self.poses()
        hits = ray_hits(self._layout.centre(self._cell), AXIS_ANGLES, self.traffic.kinds, xy, yaw,
                        self.traffic.half, SENSOR_OFFSET)
        for action, distance in enumerate(hits):
            if distance < self._layout.cell_size:
                values[action] = -1
        return values[0], values[1], values[2], values[3]

    def scan(self, beams: int, max_range: float) -> Scan:
        layout = self._layout
        s = layout.cell_size
        angles = beam_angles(beams)
        centre = layout.centre(self._cell)
        ranges = cast_on_grid(layout.obstacles, self._cell, beams, max_range / s) * s
        xy, yaw = self.poses()
        ranges = np.minimum(ranges, ray_hits(centre, angles, self.traffic.kinds, xy, yaw, self.traffic.half))
        self.last_scan = Scan(centre, angles, ranges, max_range)
        return self.last_scan

    def move(self, action: int) -> MoveResult:
        here = self._cell
        if action == WAIT:
            result = MoveResult(here, False, {"waited": True})
        elif self.sense()[action] == -1:
            result = MoveResult(here, True)
        else:
            dr, dc = ACTION_DELTAS[action]
            result = MoveResult((here[0] + dr, here[1] + dc), False)
        moving = result.cell != here
        events = StepEvents(driven=self._layout.cell_size if moving else 0.0)
        for j in range(1, SUBSTEPS + 1):
            f = j / SUBSTEPS
            agv = self._agv_state(here, result.cell, f)
            xy, yaw = self.traffic.poses(self.steps + f, agv)
            gap = distances(agv[:2], self.traffic.kinds, xy, yaw, self.traffic.half)
            self.ledger.observe(events, gap, gap <= 0, moving)
        self._cell = result.cell
        self.steps += 1
        self._occupy()
        return MoveResult(result.cell, result.blocked, {**result.details, "dynamic": events})

    def _agv_state(self, a: Cell, b: Cell, f: float) -> tuple[float, float, float, float]:
        """The AGV's (x, y, vx, vy) a fraction `f` through a step from cell `a` to `b`."""
        (xa, ya), (xb, yb) = self._layout.centre(a), self._layout.centre(b)
        t = self.traffic.step_seconds
        return xa + f * (xb - xa), ya + f * (yb - ya), (xb - xa) / t, (yb - ya) / t
