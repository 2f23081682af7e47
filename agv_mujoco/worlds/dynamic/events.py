"""What the moving obstacles did to the AGV in a step: contacts begun (and who was at fault), near misses entered,
the closest approach and the distance driven. One ledger rule for both worlds.

- A **contact** begins when an obstacle's outline and the AGV touch that did not touch at the previous check (the
  grid: the outlines of `geometry` overlap; the physical world: MuJoCo reports a contact between their geoms), so a
  long touch is counted once. It is the AGV's fault when the AGV was executing a move in that step, the
  obstacle's when the AGV stood still (it was refused a move, or waited): a person or forklift that walked into a
  standing AGV.
- A **near miss** begins when the closest distance between the AGV's and an obstacle's outlines falls under
  `DynamicConfig.near_miss` (0.5 m), counted once per obstacle until it is out of the zone again.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np


@dataclass
class StepEvents:
    """The events of one step (or, summed, of an episode)."""

    agv_contacts: int = 0
    """Contacts begun while the AGV was moving: the AGV's fault."""
    obstacle_contacts: int = 0
    """Contacts begun while the AGV stood still: an obstacle ran into it."""
    near_misses: int = 0
    min_distance: float = float("inf")
    """Closest distance (m) between the AGV's and any obstacle's outline."""
    driven: float = 0.0
    """Metres the AGV drove."""

    def add(self, other: StepEvents) -> None:
        self.agv_contacts += other.agv_contacts
        self.obstacle_contacts += other.obstacle_contacts
        self.near_misses += other.near_misses
        self.min_distance = min(self.min_distance, other.min_distance)
        self.driven += other.driven

    def to_dict(self) -> dict:
        out = asdict(self)
        out["min_distance"] = None if out["min_distance"] == float("inf") else out["min_distance"]
        return out


class ContactLedger:
    """Tracks, body by body, whether each touches the AGV and whether it is in the near-miss zone."""

    def __init__(self, bodies: int, near_miss: float) -> None:
        self.near_miss = near_miss
        self.touching = np.zeros(bodies, dtype=bool)
        self.near = np.zeros(bodies, dtype=bool)

    def observe(self, events: StepEvents, distance: np.ndarray, touching: np.ndarray,
                agv_moving: bool | np.ndarray) -> None:
        """One check: `distance` (B,) outline distances, `touching` (B,) contacts now, into `events`; `agv_moving`
        for all of them or per entry (a fleet's AGV-body pairs)."""
        began = touching & ~self.touching
        at_fault = int(np.count_nonzero(began & agv_moving))
        events.agv_contacts += at_fault
        events.obstacle_contacts += int(np.count_nonzero(began)) - at_fault
        self.touching = touching
        near = distance < self.near_miss
        events.near_misses += int(np.count_nonzero(near & ~self.near))
        self.near = near
        if len(distance):
            events.min_distance = min(events.min_distance, float(distance.min()))
