"""What the recorder reads from a physical world: `MujocoWorld.telemetry()`, a dict with keys x, y, yaw (m, rad),
rangefinders (4 raw distances in the order of `sensors.RANGEFINDER_SITES`, m, -1 = nothing hit), wheel_commands and
wheel_velocities (rad/s, left then right) and sim_time (s); mid-move samples may leave the rangefinders out
(`motion_source`).  The dict is kept as it is until the episode's messages are written: converting it at capture
time would cost the loop more than converting it in the burst at the episode end.

Only worlds with a `telemetry()` method have physical channels; the grid has none and gets its pose from the cell.
"""

from __future__ import annotations

import functools
import inspect
from collections.abc import Callable
from typing import Any

Telemetry = dict[str, Any]


def telemetry_source(world: Any) -> Callable[[], Telemetry] | None:
    source = getattr(world, "telemetry", None)
    return source if callable(source) else None


def motion_source(world: Any) -> Callable[[], Telemetry] | None:
    """Telemetry for samples between cell arrivals: without the rangefinders where the world can leave them out.

    The physical world casts its rays only when read; at a cell arrival it has just read them for the observation
    (cached), but mid-move, at 10 Hz, casting them cost a physical evaluation +37 % (scripts/bench_mcap.py), so the
    rays are drawn where the AGV senses for its next decision and the pose and wheels at the motion rate."""
    source = telemetry_source(world)
    if source is None:
        return None
    try:
        parameters = inspect.signature(source).parameters
    except (TypeError, ValueError):
        return source
    return functools.partial(source, rangefinders=False) if "rangefinders" in parameters else source
