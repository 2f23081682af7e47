"""What the recorder needs from a physical world, read from `world.telemetry()` (`MujocoWorld.telemetry`).

Only worlds with a `telemetry()` method have physical channels; the grid has none and gets its pose from the cell.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

RANGE_ORDER = ("front", "left", "back", "right")
RANGEFINDER_ANGLES = (0.0, math.pi / 2, math.pi, 3 * math.pi / 2)
"""Body-frame bearing of each rangefinder in `RANGE_ORDER`: quarter turns counter-clockwise, evenly spaced as a
`foxglove.LaserScan` needs them.  A world that reports another "range_order" is refused rather than drawn wrong."""


@dataclass(frozen=True)
class Telemetry:
    x: float
    y: float
    yaw: float
    ranges: tuple[float, ...]
    wheel_command: list[float]
    wheel_velocity: list[float]
    sim_time: float

    @property
    def scan_start(self) -> float:
        return RANGEFINDER_ANGLES[0]

    @property
    def scan_end(self) -> float:
        return RANGEFINDER_ANGLES[-1]

    @property
    def scan_ranges(self) -> list[float]:
        """Ranges for a `foxglove.LaserScan`: a miss (negative reading) becomes +inf, which Foxglove leaves out."""
        return [r if r >= 0 else math.inf for r in self.ranges]


def read_telemetry(world: Any) -> Telemetry | None:
    telemetry = getattr(world, "telemetry", None)
    if not callable(telemetry):
        return None
    t = telemetry()
    order = tuple(t.get("range_order", RANGE_ORDER))
    if order != RANGE_ORDER:
        raise ValueError(f"rangefinders in order {order}; the recorder draws them in order {RANGE_ORDER}")
    return Telemetry(
        x=float(t["x"]), y=float(t["y"]), yaw=float(t["yaw"]),
        ranges=tuple(float(r) for r in t["rangefinders"]),
        wheel_command=[float(v) for v in t["wheel_commands"]],
        wheel_velocity=[float(v) for v in t["wheel_velocities"]],
        sim_time=float(t["sim_time"]),
    )
