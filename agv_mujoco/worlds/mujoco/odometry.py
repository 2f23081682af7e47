"""Wheel odometry: the AGV's pose integrated from its wheel encoders, with noise, instead of read from the simulator.

A real AGV does not know its true pose; it integrates its encoders.  With ``PhysicsConfig.odometry`` on, the world
reports the cell of this estimate and the controller steers on it, so encoder noise (and any wheel slip, which the
encoders cannot see) drifts the AGV away from where it believes it is, as on the real vehicle.

At every control tick each wheel's angle increment (the hinge joint, what an encoder counts) is scaled by
``1 + N(0, odometry_noise^2)`` (a relative error per increment: tyre wear, encoder quantisation), and the
differential-drive model turns the two increments into a pose step: ``ds = r (dl + dr) / 2``,
``dyaw = r (dr - dl) / track``, integrated at the mid-point heading.

``track`` is the *effective* track, commissioned as on a real AGV (`commissioned_track`): the tyres' contact patches
scrub when the AGV turns in place, so it turns about 2 % less than its wheel centres' 0.30 m track implies; an
uncalibrated estimate would gain ~2 degrees of heading error per quarter turn.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np


def commissioned_track(model: mujoco.MjModel, controller_factory, turns: int = 4) -> float:
    """The track that makes encoder-integrated yaw equal the true yaw over `turns` quarter turns in place, run on a
    scratch copy of the world's state (the AGV at its start pose), like a commissioning run on a real AGV."""
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    controller = controller_factory(data)
    odometry = WheelOdometry(model, data, controller.wheel_radius, controller.track, 0.0, np.random.default_rng(0))
    odometry.reset(*controller.pose())
    controller.estimate = None
    true_turn = encoder_turn = 0.0
    for _ in range(turns):
        before, encoded = controller.pose()[2], odometry.yaw
        controller.turn(before + math.pi / 2)
        odometry.update()
        true_turn += math.remainder(controller.pose()[2] - before, 2 * math.pi)
        encoder_turn += math.remainder(odometry.yaw - encoded, 2 * math.pi)
    return controller.track * encoder_turn / true_turn


class WheelOdometry:
    """The pose estimate of one AGV, updated once per control tick from its wheel joint angles."""

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData, wheel_radius: float, track: float, noise: float,
                 rng: np.random.Generator, prefix: str = "") -> None:
        self.data, self.radius, self.track, self.noise, self.rng = data, wheel_radius, track, noise, rng
        self._adr = [int(model.joint(f"{prefix}wheel_{side}").qposadr[0]) for side in ("left", "right")]
        self.x = self.y = self.yaw = 0.0
        self._angles = (0.0, 0.0)

    def reset(self, x: float, y: float, yaw: float) -> None:
        """Start from a known pose (the AGV is placed on a cell centre at a known heading)."""
        self.x, self.y, self.yaw = x, y, yaw
        self._angles = self._read()

    def _read(self) -> tuple[float, float]:
        q = self.data.qpos
        return float(q[self._adr[0]]), float(q[self._adr[1]])

    def update(self) -> None:
        left, right = self._read()
        dl, dr = left - self._angles[0], right - self._angles[1]
        self._angles = (left, right)
        if self.noise > 0:
            dl, dr = (d * (1.0 + self.noise * float(e)) for d, e in zip((dl, dr), self.rng.standard_normal(2),
                                                                         strict=True))
        ds = self.radius * (dl + dr) / 2
        dyaw = self.radius * (dr - dl) / self.track
        mid = self.yaw + dyaw / 2
        self.x += ds * math.cos(mid)
        self.y += ds * math.sin(mid)
        self.yaw = math.remainder(self.yaw + dyaw, 2 * math.pi)

    def pose(self) -> tuple[float, float, float]:
        return self.x, self.y, self.yaw
