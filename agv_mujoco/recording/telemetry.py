"""What the recorder reads from a physical world.

* At every step, `MujocoWorld.telemetry()`: a dict with keys x, y, yaw (m, rad), rangefinders (4 raw distances in
  the order of `sensors.RANGEFINDER_SITES`, m, -1 = nothing hit), wheel_commands and wheel_velocities (rad/s, left
  then right) and sim_time (s).  At a cell arrival the world has just read its rangefinders for the observation
  (cached), so the rays are drawn where the AGV senses for its next decision.
* Between cell arrivals, at the motion rate, `MujocoWorld.motion_sample()`: the flat tuple `MotionSample`, without
  rays (casting them mid-move at 10 Hz cost a physical evaluation +37 %, scripts/bench/bench_mcap.py) and without the
  dict, which these ~1,240 samples per 8 physical episodes never need.
* Where the AGV's odometry is on, its own pose estimate beside each pose (`estimate_source`), for the profiles
  that record it (ROS 2's ``odom`` frame); where the aisles hold people and forklifts, their poses
  (`obstacle_source`), likewise.

Both are kept as they are until the episode's messages are written: converting them at capture time would cost the
loop more than converting them in the burst at the episode end.  Only worlds with a `telemetry()` method have
physical channels (the grid has none and gets its pose from the cell); only those with `motion_sample()` as well
are sampled mid-move.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

Telemetry = dict[str, Any]

MotionSample = tuple[float, float, float, float, float, float, float, float]
"""(sim time, x, y, yaw, left and right wheel commands, left and right wheel encoders), units as in `Telemetry`."""
SAMPLE_WIDTH = 8
"""Numbers in one `MotionSample` (samples held flat, one after the other: `sink.Sink.motions`)."""


def telemetry_source(world: Any) -> Callable[[], Telemetry] | None:
    source = getattr(world, "telemetry", None)
    return source if callable(source) else None


def motion_source(world: Any) -> Callable[[], MotionSample] | None:
    source = getattr(world, "motion_sample", None)
    return source if callable(source) and telemetry_source(world) is not None else None


def sample_of(telemetry: Telemetry) -> MotionSample:
    """A step's telemetry as a motion sample, so both are written by the same code."""
    t = telemetry
    (left, right), (left_speed, right_speed) = t["wheel_commands"], t["wheel_velocities"]
    return t["sim_time"], t["x"], t["y"], t["yaw"], left, right, left_speed, right_speed


def estimate_source(world: Any) -> Callable[[], tuple[float, float, float]] | None:
    """The AGV's own pose estimate (x, y, yaw) where its odometry is on (`WheelController.estimate`), else None:
    the pose it acts on is then the true one, which the telemetry already holds."""
    estimate = getattr(getattr(world, "controller", None), "estimate", None)
    return None if estimate is None else estimate.pose


def obstacle_source(world: Any) -> Callable[[], tuple[Any, Any]] | None:
    """Where a world has moving obstacles (people, forklifts: `agv_mujoco.worlds.dynamic`), their ((B, 2) positions,
    (B,) yaws) now; None for a world without them."""
    poses = getattr(world, "poses", None)
    return poses if getattr(world, "traffic", None) is not None and callable(poses) else None
