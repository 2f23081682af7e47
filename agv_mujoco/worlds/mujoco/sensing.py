"""From four body-fixed rangefinders to the paper's four neighbour values in world order (up, down, left, right).

The rangefinders look front, left, back and right of the chassis; which of them faces world "up" depends on the
heading, so readings are rotated by the heading (snapped to the nearest quarter turn, which the primitives keep
within 2 degrees).  A reading shorter than the threshold is a shelf or wall in the neighbour cell: the threshold
is the cell size less the sensor's offset from the chassis centre, midway between an obstacle in the adjacent cell
(half a cell away) and one in the cell beyond (a cell and a half away), so it tolerates pose errors of almost half
a cell.  The goal is not something a rangefinder can see: a free neighbour reads 1 when it is the known goal cell.
"""

from __future__ import annotations

import math

from agv_mujoco.maps.layout import FREE, GOAL, OBSTACLE, Cell
from agv_mujoco.maps.planning import ACTION_DELTAS
from agv_mujoco.worlds.base import Sensed

BODY_ORDER = ("front", "left", "back", "right")
"""Order of the rangefinders in the model; each faces a quarter turn counter-clockwise from the one before."""

_ACTION_AT_QUARTER = (3, 0, 2, 1)
"""Action whose direction is k quarter turns counter-clockwise from world +x: right, up, left, down."""


def quarter_turns(yaw: float) -> int:
    """The heading as the nearest multiple of 90 degrees: 0 faces +x (right), 1 +y (up), 2 left, 3 down."""
    return round(yaw / (math.pi / 2)) % 4


def neighbour_values(ranges: list[float], thresholds: list[float], yaw: float, cell: Cell, goal: Cell) -> Sensed:
    """The four neighbour values in action order from `ranges` (body order; negative = nothing hit)."""
    k = quarter_turns(yaw)
    out = [FREE] * 4
    for j, (distance, threshold) in enumerate(zip(ranges, thresholds, strict=True)):
        action = _ACTION_AT_QUARTER[(k + j) % 4]
        if 0 <= distance < threshold:
            out[action] = OBSTACLE
        else:
            dr, dc = ACTION_DELTAS[action]
            out[action] = GOAL if (cell[0] + dr, cell[1] + dc) == goal else FREE
    return out[0], out[1], out[2], out[3]
