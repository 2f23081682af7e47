"""What the recorder reads from a physical world: `MujocoWorld.telemetry()`, a dict with keys x, y, yaw (m, rad),
rangefinders (4 raw distances, m, -1 = nothing hit), wheel_commands and wheel_velocities (rad/s, left then right)
and sim_time (s).  The dict is kept as it is until the episode's messages are written: converting it at capture
time would cost the loop more than converting it in the burst at the episode end.

Only worlds with a `telemetry()` method have physical channels; the grid has none and gets its pose from the cell.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any

Telemetry = dict[str, Any]

RANGEFINDER_ANGLES = (0.0, math.pi / 2, math.pi, 3 * math.pi / 2)
"""Body-frame bearing of each rangefinder in the world's order (front, left, back, right): quarter turns
counter-clockwise, evenly spaced as a `foxglove.LaserScan` needs them."""


def telemetry_source(world: Any) -> Callable[[], Telemetry] | None:
    source = getattr(world, "telemetry", None)
    return source if callable(source) else None


def scan_ranges(ranges: Sequence[float]) -> list[float]:
    """Ranges for a `foxglove.LaserScan`: a miss (negative reading) becomes +inf, which Foxglove leaves out."""
    return [r if r >= 0 else math.inf for r in ranges]
