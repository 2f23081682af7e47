"""What the recorder reads from a physical world: `MujocoWorld.telemetry()`, a dict with keys x, y, yaw (m, rad),
rangefinders (4 raw distances in the order of `sensors.RANGEFINDER_SITES`, m, -1 = nothing hit), wheel_commands and
wheel_velocities (rad/s, left then right) and sim_time (s).  The dict is kept as it is until the episode's messages
are written: converting it at capture time would cost the loop more than converting it in the burst at the episode
end.

Only worlds with a `telemetry()` method have physical channels; the grid has none and gets its pose from the cell.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

Telemetry = dict[str, Any]


def telemetry_source(world: Any) -> Callable[[], Telemetry] | None:
    source = getattr(world, "telemetry", None)
    return source if callable(source) else None
