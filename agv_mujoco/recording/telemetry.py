"""What the recorder needs from a physical world, read from `world.telemetry()` whatever form it takes.

Only worlds with a `telemetry()` method have physical channels; the grid has none and gets its pose from the cell.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

RANGEFINDER_ANGLES = (0.0, math.pi / 2, math.pi, 3 * math.pi / 2)
"""Body-frame bearing of each rangefinder, in the order telemetry reports them (front, left, back, right)."""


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


def _get(source: Any, name: str) -> Any:
    return source[name] if isinstance(source, Mapping) else getattr(source, name)


def read_telemetry(world: Any) -> Telemetry | None:
    telemetry = getattr(world, "telemetry", None)
    if not callable(telemetry):
        return None
    t = telemetry()
    return Telemetry(
        x=float(_get(t, "x")), y=float(_get(t, "y")), yaw=float(_get(t, "yaw")),
        ranges=tuple(float(r) for r in _get(t, "rangefinders")),
        wheel_command=[float(v) for v in _get(t, "wheel_commands")],
        wheel_velocity=[float(v) for v in _get(t, "wheel_velocities")],
        sim_time=float(_get(t, "sim_time")),
    )
