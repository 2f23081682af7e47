"""`DynamicGridWorld`: the grid world with people and forklifts, who occupy the cells their bodies overlap.

The obstacles move on the AGV's clock: each `move` (or `WAIT`) is one step of `Traffic.step_seconds`. The AGV
senses an occupied neighbour as an obstacle (-1) and its LiDAR stops at occupied cells as at shelves; a move into
a neighbour sensed occupied is refused, as a move into a shelf is. Contacts and near misses are checked at the
crowd's substeps with the AGV gliding from cell centre to cell centre through the step (`events`).
"""

from __future__ import annotations

import numpy as np

from agv_mujoco.maps.dynamic import DynamicConfig
from agv_mujoco.maps.layout import Cell, Layout
from agv_mujoco.maps.planning import ACTION_DELTAS
from agv_mujoco.maps.scan import Scan, beam_angles, cast_on_grid
from agv_mujoco.worlds.base import WAIT, MoveResult, Sensed
from agv_mujoco.worlds.dynamic.events import ContactLedger, StepEvents
from agv_mujoco.worlds.dynamic.geometry import covered_cells, distances
from agv_mujoco.worlds.dynamic.traffic import SUBSTEPS, Traffic
from agv_mujoco.worlds.grid import GridWorld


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
        r, c = self._cell
        rows, cols = self._layout.shape
        for action, (dr, dc) in enumerate(ACTION_DELTAS):
            rr, cc = r + dr, c + dc
            if 0 <= rr < rows and 0 <= cc < cols and self.occupied[rr, cc]:
                values[action] = -1
        return values[0], values[1], values[2], values[3]

    def scan(self, beams: int, max_range: float) -> Scan:
        layout = self._layout
        s = layout.cell_size
        ranges = cast_on_grid(layout.obstacles | self.occupied, self._cell, beams, max_range / s) * s
        self.last_scan = Scan(layout.centre(self._cell), beam_angles(beams), ranges, max_range)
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
