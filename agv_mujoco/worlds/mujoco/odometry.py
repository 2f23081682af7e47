"""Dead reckoning: the AGV's pose from its own sensors, with their noise, instead of read from the simulator.

A real AGV does not know its true pose. With ``PhysicsConfig.odometry`` on, the world reports the cell of this
estimate and the controller steers on it, so sensor noise and any wheel slip (which encoders cannot see) drift the
AGV away from where it believes it is, as on the real vehicle. The estimate is what a warehouse AGV runs:

- **distance from the wheel encoders.** At every control tick each wheel's angle increment (the hinge joint, what
  an encoder counts) is scaled by ``1 + N(0, odometry_noise^2)`` (a relative error per increment: tyre wear,
  encoder quantisation); the travel is ``ds = r (dl + dr) / 2``.
- **heading from the gyro** (`Gyro`, ``odometry_gyro``, on by default): the chassis IMU's yaw rate, sampled once
  per tick and integrated with the trapezoidal rule, with white rate noise, a residual bias and a scale-factor
  error. Encoder heading (``dyaw = r (dr - dl) / track``) is the fallback when the gyro is off: it is poor for an
  AGV that turns in place, because the tyres slip under the combined torsional and braking load in a way the
  encoders do not see (a quarter turn that starts while the AGV still rolls at a few cm/s turns 3-5 degrees more
  than the encoders say; docs/explanation/physics.md), which is why real AGVs carry a gyro.
- **floor codes** (`floor_codes.FloorCodeReader`, ``floor_codes``, off by default): a downward camera reads the
  2-D code at a cell centre when it passes within range; the measured position replaces the estimate's and the
  measured heading is blended into the gyro's (``floor_code_heading_gain``), as Kiva-style AGVs do.
- **map ranging** (`map_ranging.MapRanging`, ``map_ranging``): at cell arrival the rangefinders' readings against
  the shelf faces and walls the map puts along their rays correct the position along each axis (the world that
  owns the rangefinders calls it: the fleet by default, the single-AGV world when asked).

Each tick's step is integrated as an exact circular arc: the chord ``ds sinc(dyaw / 2)`` along the mid-point
heading.

``track`` (used only for encoder heading) is the *effective* track, commissioned as on a real AGV
(`commissioned_track`): the tyres' contact patches scrub when the AGV turns in place.
"""

from __future__ import annotations

import math
from typing import Protocol

import mujoco
import numpy as np

from agv_mujoco.maps.layout import Layout
from agv_mujoco.worlds.mujoco.config import PhysicsConfig
from agv_mujoco.worlds.mujoco.floor_codes import FloorCodeReader

TURN_STEP_DEG = 0.2
"""Yaw change in one control tick (10 deg/s at 50 Hz) above which the AGV counts as turning, not holding a line."""


class PoseFix(Protocol):
    """An absolute pose sensor (floor_codes.FloorCodeReader): a measured (x, y, yaw), or None when it sees nothing."""

    def read(self) -> tuple[float, float, float] | None: ...


def commissioned_track(model: mujoco.MjModel, controller_factory, turns: int = 4, prefix: str = "") -> float:
    """The track that makes encoder-integrated yaw equal the true yaw over `turns` quarter turns in place, run on a
    scratch copy of the world's state (the AGV at its start pose), like a commissioning run on a real AGV.
    `prefix` names the AGV's elements in a model of several (a fleet), as for `WheelOdometry`."""
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    controller = controller_factory(data)
    odometry = WheelOdometry(model, data, controller.wheel_radius, controller.track, 0.0, np.random.default_rng(0),
                             prefix=prefix)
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


class Gyro:
    """The yaw axis of the chassis IMU (the ``imu_gyro`` sensor of agv.xml), read once per control tick.

    A reading is ``(1 + scale) * rate + bias + N(0, (density * sqrt(hz))^2)`` rad/s: white rate noise of the given
    noise density (the sensor's angle random walk), and a scale-factor error and a bias drawn per reset, what
    remains after the factory calibration and the standstill bias estimate an AGV makes when it stops.
    `delta_yaw` integrates two consecutive readings with the trapezoidal rule."""

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData, config: PhysicsConfig, rng: np.random.Generator,
                 prefix: str = "") -> None:
        self.data, self.rng = data, rng
        self._adr = int(model.sensor(f"{prefix}imu_gyro").adr[0]) + 2  # the site's z axis: the chassis yaw rate
        self._dt = config.steps_per_tick * model.opt.timestep
        self._white = math.radians(config.gyro_noise_density) * math.sqrt(1.0 / self._dt)
        self._bias_std, self._scale_std = math.radians(config.gyro_bias), config.gyro_scale_error
        self.bias = self.scale = 0.0
        self._last = 0.0

    def reset(self) -> None:
        self.bias = self._bias_std * float(self.rng.standard_normal())
        self.scale = self._scale_std * float(self.rng.standard_normal())
        self._last = self._read()

    def _read(self) -> float:
        rate = float(self.data.sensordata[self._adr])
        return (1.0 + self.scale) * rate + self.bias + self._white * float(self.rng.standard_normal())

    def delta_yaw(self) -> float:
        """Yaw turned since the last call (rad)."""
        now = self._read()
        delta = 0.5 * (self._last + now) * self._dt
        self._last = now
        return delta


class WheelOdometry:
    """The pose estimate of one AGV, updated once per control tick from its wheel joint angles, its gyro (when it
    has one) and absolute fixes (when a `PoseFix` sensor sees something)."""

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData, wheel_radius: float, track: float, noise: float,
                 rng: np.random.Generator, prefix: str = "", gyro: Gyro | None = None,
                 fixes: PoseFix | None = None, fix_heading_gain: float = 1.0) -> None:
        self.data, self.radius, self.track, self.noise, self.rng = data, wheel_radius, track, noise, rng
        self.gyro, self.fixes = gyro, fixes
        self.fix_heading_gain = fix_heading_gain
        """Share of a fix's heading taken (`PhysicsConfig.floor_code_heading_gain`)."""
        self._adr = [int(model.joint(f"{prefix}wheel_{side}").qposadr[0]) for side in ("left", "right")]
        self.x = self.y = self.yaw = 0.0
        self._angles = (0.0, 0.0)
        self.fix_count = 0
        """Absolute fixes taken since the last reset."""
        self.range_fixes = 0
        """Axes corrected by map ranging (map_ranging.py) since the last reset."""
        self.path = 0.0
        """Distance travelled (m, every increment counted positive) since the last reset."""
        self.turned = 0.0
        """Signed yaw turned (rad) since the last reset, as estimated."""
        self.yaw_scale = 1.0
        """Factor on every yaw increment: 1 unless map ranging has calibrated the gyro's scale factor
        (map_ranging.py)."""
        self.path_at_turn = 0.0
        """`path` when the AGV last turned (more than `TURN_STEP_DEG` in one tick): map ranging tells a straight
        drive from one with turns by it."""

    def reset(self, x: float, y: float, yaw: float) -> None:
        """Start from a known pose (the AGV is placed on a cell centre at a known heading)."""
        self.x, self.y, self.yaw = x, y, yaw
        self._angles = self._read()
        self.fix_count = self.range_fixes = 0
        self.path = self.path_at_turn = self.turned = 0.0
        if self.gyro is not None:
            self.gyro.reset()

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
        dyaw = self.gyro.delta_yaw() if self.gyro is not None else self.radius * (dr - dl) / self.track
        dyaw *= self.yaw_scale
        chord = ds if abs(dyaw) < 1e-9 else ds * math.sin(dyaw / 2) / (dyaw / 2)
        mid = self.yaw + dyaw / 2
        self.x += chord * math.cos(mid)
        self.y += chord * math.sin(mid)
        self.yaw = math.remainder(self.yaw + dyaw, 2 * math.pi)
        self.path += abs(ds)
        self.turned += dyaw
        if abs(dyaw) > math.radians(TURN_STEP_DEG):
            self.path_at_turn = self.path
        fix = self.fixes.read() if self.fixes is not None else None
        if fix is not None:
            # The code's position replaces the estimate's (2 mm); its heading (0.2 degrees of noise per frame) is
            # blended into the gyro's, which drifts far less between two codes: a complementary filter.
            self.x, self.y = fix[0], fix[1]
            self.yaw = math.remainder(self.yaw + self.fix_heading_gain * math.remainder(fix[2] - self.yaw, 2 * math.pi),
                                      2 * math.pi)
            self.fix_count += 1

    def pose(self) -> tuple[float, float, float]:
        return self.x, self.y, self.yaw


def dead_reckoning(model: mujoco.MjModel, data: mujoco.MjData, layout: Layout, config: PhysicsConfig,
                   wheel_radius: float, track: float, seed: int, prefix: str = "") -> WheelOdometry:
    """The estimate the odometry options of `config` ask for, its sensors' noise drawn from `seed`: encoders always,
    the gyro for heading (else the encoders' difference over `track`), floor codes if on.  `prefix` names one AGV's
    elements in a model of several (a fleet)."""
    gyro = Gyro(model, data, config, np.random.default_rng([seed, 1]), prefix) if config.odometry_gyro else None
    codes = None
    if config.reads_floor_codes:
        codes = FloorCodeReader(model, data, layout, config, np.random.default_rng([seed, 2]), prefix)
    return WheelOdometry(model, data, wheel_radius, track, config.odometry_noise, np.random.default_rng(seed), prefix,
                         gyro=gyro, fixes=codes,
                         fix_heading_gain=config.floor_code_heading_gain if config.odometry_gyro else 1.0)
