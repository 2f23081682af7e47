"""People and forklifts among a fleet on the grid: the same `Traffic` as the single AGV's worlds, on the fleet's clock
(one fleet step = one move's duration), the cells they cover, what the AGVs sense of them, and the contacts and
near misses between them and every AGV.

- **Occupancy**: at each step the cells the obstacles' outlines overlap are not free: an AGV ordered into one is
  bumped and stays, like an AGV ordered into a shelf (`conflicts.resolve_moves` keeps AGV-AGV moves conflict-free
  as before).
- **Sensing**: the fleet shares what its AGVs' LiDARs see: an occupied cell within `DynamicConfig`'s sensing range
  (`SENSE_RANGE` cells, the AGV's 8 m LiDAR) of some AGV is sensed (line of sight is not modelled here: the fleet
  figures name this). The classical planners treat every sensed cell as blocked for the next
  `DynamicConfig.horizon` steps (`blocked_horizon`); the AGVs' own observations see them as obstacles (-1).
- **Events**: contacts (an AGV's and an obstacle's outlines overlapping, at the crowd's substeps with each AGV
  gliding from cell to cell) begun while that AGV moved are its fault, while it stood the obstacle's; near misses
  under `DynamicConfig.near_miss`; per AGV, with `events.ContactLedger`.

Without a ``+dynamic`` map spec nothing here runs. The obstacles do not react to the AGVs in the fleet
(`reactive` applies to a single AGV); the fleet command refuses ``reactive=true``.
"""

from __future__ import annotations

import numpy as np

from agv_mujoco.maps.dynamic import DynamicConfig
from agv_mujoco.maps.layout import Layout
from agv_mujoco.worlds.dynamic.events import ContactLedger, StepEvents
from agv_mujoco.worlds.dynamic.geometry import covered_cells, distances
from agv_mujoco.worlds.dynamic.traffic import SUBSTEPS, Traffic

SENSE_RANGE = 8.0
"""Cells around an AGV in which the fleet senses an obstacle (the LiDAR's range on 1 m cells)."""


class FleetTraffic:
    """The moving obstacles of one fleet run on `layout`, drawn from `seed`; AGVs start on flat cells `starts`."""

    def __init__(self, layout: Layout, config: DynamicConfig, seed: int, starts: np.ndarray) -> None:
        if config.reactive:
            raise ValueError("the fleet's moving obstacles do not react to the AGVs: use reactive=false")
        self.layout, self.config = layout, config
        cols = layout.cols
        first = (int(starts[0]) // cols, int(starts[0]) % cols)
        self.traffic = Traffic(layout, config, int(np.random.default_rng([seed, 29]).integers(2 ** 63)), first)
        self.steps = 0
        self.ledger: ContactLedger | None = None
        self.events = StepEvents()
        self._rows, self._cols = layout.shape
        self._centres = np.array([layout.centre((r, c)) for r in range(self._rows) for c in range(cols)])
        self.occupied = self._covered(0.0)
        """(rows * cols,) bool: the cells the obstacles' outlines overlap now."""

    def _covered(self, tau: float) -> np.ndarray:
        xy, yaw = self.traffic.poses(tau)
        return covered_cells(self.layout, self.traffic.kinds, xy, yaw, self.traffic.half).ravel()

    def poses(self) -> tuple[np.ndarray, np.ndarray]:
        return self.traffic.poses(self.steps)

    def sensed(self, cells: np.ndarray) -> np.ndarray:
        """(rows * cols,) bool: occupied cells within `SENSE_RANGE` of an AGV at flat `cells` (an AGV's own cell
        too: no other AGV may follow it into a cell a person stands in; the planners let an AGV stay in its own)."""
        occupied = np.flatnonzero(self.occupied)
        out = np.zeros(self._rows * self._cols, dtype=bool)
        if len(occupied) == 0:
            return out
        oc, ac = self._centres[occupied], self._centres[cells]
        near = (np.hypot(oc[:, None, 0] - ac[None, :, 0], oc[:, None, 1] - ac[None, :, 1])
                <= SENSE_RANGE * self.layout.cell_size).any(axis=1)
        out[occupied[near]] = True
        return out

    def blocked_horizon(self, cells: np.ndarray) -> list[int]:
        """Flat cells a classical planner keeps out of for the next `horizon` steps: the sensed ones now."""
        return np.flatnonzero(self.sensed(cells)).tolist()

    def step(self, before: np.ndarray, after: np.ndarray) -> StepEvents:
        """Advance one step with the AGVs moving from flat `before` to `after`; the step's events (all AGVs)."""
        if self.ledger is None:  # one entry per (AGV, body) pair
            self.ledger = ContactLedger(len(before) * self.traffic.bodies, self.config.near_miss)
        events = StepEvents()
        a, b = self._centres[before], self._centres[after]
        moving = before != after
        events.driven = float(np.count_nonzero(moving)) * self.layout.cell_size
        per_pair = np.repeat(moving, self.traffic.bodies)
        for j in range(1, SUBSTEPS + 1):
            f = j / SUBSTEPS
            xy, yaw = self.traffic.poses(self.steps + f)
            gap = distances(a + f * (b - a), self.traffic.kinds, xy, yaw, self.traffic.half).ravel()
            self.ledger.observe(events, gap, gap <= 0, per_pair)
        self.steps += 1
        self.occupied = self._covered(self.steps)
        self.events.add(events)
        return events

    def report(self) -> dict:
        """The run's obstacle figures for the fleet report."""
        e = self.events
        return {"people": self.config.people, "forklifts": int((self.traffic.kinds == 1).sum()),
                "horizon": self.config.horizon, "agv_contacts": e.agv_contacts,
                "obstacle_contacts": e.obstacle_contacts, "near_misses": e.near_misses,
                "near_misses_per_100m": 100.0 * e.near_misses / e.driven if e.driven else None,
                "closest_m": None if e.min_distance == float("inf") else e.min_distance, "driven_m": e.driven}
