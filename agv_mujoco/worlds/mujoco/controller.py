"""The wheel controller and the two motion primitives every action is made of: turn in place, drive straight.

At each control tick the controller reads the chassis pose, computes a travel speed and a yaw rate, turns them into
the two wheel-speed commands of a differential drive, and lets the physics run one control period in C.  The AGV
moves only because the wheel servos turn the wheels against the floor's friction; nothing here sets a pose.

Speed profiles are braking curves: the commanded speed is the smallest of the top speed, sqrt(2 a d) (what can still
be braked to zero in the remaining distance d) and a proportional term k d for the last centimetres; commands are
also rate-limited to the acceleration.  While driving, heading and cross-track feedback
(w = -k_h e - k_c v c, a Lyapunov-stable line follower for either travel direction) hold the AGV on the line
between cell centres.

With `actuator_latency` the controller knows the commands still on their way to the motors (it holds them in its
queue), so it predicts the pose they will bring the AGV to, integrating them from the current estimate, and steers
and brakes on that predicted pose (``latency_compensation``, on by default: a Smith predictor; the queued
commands are the delay line's model). Braking on the current pose instead starts every stop `actuator_latency`
late: the AGV overshoots and settles back, and each move takes longer (docs/explanation/fleet.md). The end of a
primitive is still judged on the current pose. Without latency the queue is empty and nothing changes.

The physics runs with sensors disabled except on the last step of each control period, so every sensor value read
at a tick (the contact sensor, the wheel encoders) is fresh; the rangefinders are not MuJoCo sensors but rays cast
when the world reads them (rangefinders.py), so stepping never pays for them (docs/explanation/physics.md, Speed).
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable, Generator
from dataclasses import dataclass
from typing import Protocol

import mujoco

from agv_mujoco.worlds.mujoco.config import PhysicsConfig

TAU = 2 * math.pi
_step = mujoco.mj_step


def wrap(angle: float) -> float:
    """An angle in radians brought into [-pi, pi)."""
    return (angle + math.pi) % TAU - math.pi


def profile_time(distance: float, top: float, accel: float) -> float:
    """Seconds a rest-to-rest trapezoidal profile needs for `distance` at speed limit `top` and acceleration
    `accel` (triangular when the distance is too short to reach the top speed): the ideal a timeout scales with."""
    distance = abs(distance)
    if distance >= top * top / accel:
        return distance / top + top / accel
    return 2 * math.sqrt(distance / accel)


@dataclass
class PhaseResult:
    """What one primitive phase did: physics steps run, and whether it gave up at the timeout."""

    steps: int = 0
    timeout: bool = False


Primitive = Generator[tuple[float, float], None, PhaseResult]
"""A motion primitive as a generator: it yields one (v, w) command per control period and returns its result, so one
AGV can run it to the end (`WheelController.run`) or a fleet can interleave many AGVs' primitives tick by tick."""


class PoseEstimate(Protocol):
    """Where the AGV believes it is (odometry.WheelOdometry), updated after every control tick."""

    def update(self) -> None: ...

    def pose(self) -> tuple[float, float, float]: ...


class WheelController:
    """Drives the AGV of a compiled warehouse model through its two wheel velocity actuators.

    `prefix` names the AGV's elements when a model holds several (a fleet: ``agv3_wheel_left``, ...)."""

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData, config: PhysicsConfig, prefix: str = "") -> None:
        self.model, self.data, self.config = model, data, config
        self.wheel_radius = float(model.geom(prefix + "wheel_left").size[0])
        self.track = float(abs(model.body(prefix + "wheel_left").pos[1])
                           + abs(model.body(prefix + "wheel_right").pos[1]))
        root = model.joint(prefix + "agv_root")
        qpos, qvel = int(root.qposadr[0]), int(root.dofadr[0])
        left, right = model.actuator(prefix + "wheel_left"), model.actuator(prefix + "wheel_right")
        self._ctrl_left, self._ctrl_right = left.id, right.id
        self._max_wheel = float(min(left.ctrlrange[1], right.ctrlrange[1]))
        self._touch_adr = int(model.sensor(prefix + "touch").adr[0])
        self._n = config.steps_per_tick
        self._dt = self._n * model.opt.timestep
        self._flags = int(model.opt.disableflags)
        self._flags_fast = self._flags | int(mujoco.mjtDisableBit.mjDSBL_SENSOR)
        self._opt = model.opt
        # Views into MjData stay valid for its lifetime; binding them once keeps attribute lookups and slicing off
        # the tick, which runs ~30 Python lines per four physics steps (scripts/bench/bench_physics.py).
        self._root_pose, self._root_velocity = data.qpos[qpos:qpos + 7], data.qvel[qvel:qvel + 6]
        self._ctrl, self._sensordata = data.ctrl, data.sensordata
        self.touching = False
        self.touches = 0
        """Contacts begun with shelves or walls since `reset_counters` (sampled once per control tick)."""
        self.tick_hooks: list[Callable[[], None]] = []
        """Called after every control tick (the video renderer samples frames here)."""
        self._samplers: list[list] = []
        """[hook, every, the tick it is next due] of each hook called every few ticks (`sample_every`)."""
        self._ticks = 0
        """Control ticks run so far."""
        self._next_sample = -1
        """The tick the next sampler is due at (the least of theirs; -1, never reached, while there are none): a tick
        without one due costs an increment and a comparison rather than a Python call."""
        self.estimate: PoseEstimate | None = None
        """With odometry on, the pose the primitives steer on and the world reports the cell of."""
        latency = round(config.actuator_latency * config.control_hz)
        self._pending: deque[tuple[float, float]] = deque([(0.0, 0.0)] * latency)
        """Wheel commands on their way to the motors: `actuator_latency` holds each back that many ticks."""
        self._predict = bool(latency) and config.latency_compensation
        """Steer on the pose the queued commands will reach (module doc)."""

    def reset_counters(self) -> None:
        self.touching = self._sensordata[self._touch_adr] > 0
        self.touches = 0

    # -- state --------------------------------------------------------------------------------------------------
    def pose(self) -> tuple[float, float, float]:
        """Chassis (x, y, yaw) in the world frame, yaw in radians."""
        x, y, _, w, qx, qy, qz = self._root_pose.tolist()
        return x, y, math.atan2(2 * (w * qz + qx * qy), 1 - 2 * (qy * qy + qz * qz))

    def believed_pose(self) -> tuple[float, float, float]:
        """The pose the AGV acts on: its odometry estimate when it has one, else the true `pose`."""
        return self.pose() if self.estimate is None else self.estimate.pose()

    def _predicted(self, x: float, y: float, yaw: float) -> tuple[float, float, float]:
        """(x, y, yaw) advanced through the wheel commands still queued for the motors, one control period each:
        where the AGV will be when the command computed now reaches them (module doc)."""
        r, dt = self.wheel_radius, self._dt
        for left, right in self._pending:
            v, w = r * (left + right) / 2, r * (right - left) / self.track
            mid = yaw + w * dt / 2
            x, y, yaw = x + v * dt * math.cos(mid), y + v * dt * math.sin(mid), yaw + w * dt
        return x, y, yaw

    def _speeds(self) -> tuple[float, float]:
        """Planar speed (m/s) and yaw rate (rad/s); a free joint's angular velocity is in the body frame, and the
        body's z stays vertical on a flat floor."""
        vx, vy, _, _, _, wz = self._root_velocity.tolist()
        return math.hypot(vx, vy), wz

    def wheel_commands(self) -> tuple[float, float]:
        """The wheel speed commands (rad/s, left then right) the actuators hold now (for recorders)."""
        return float(self._ctrl[self._ctrl_left]), float(self._ctrl[self._ctrl_right])

    # -- actuation ----------------------------------------------------------------------------------------------
    def command(self, v: float, w: float) -> None:
        """Set the wheel speeds for travel speed v (m/s, body +x) and yaw rate w (rad/s), without stepping."""
        half = 0.5 * w * self.track
        left, right = (v - half) / self.wheel_radius, (v + half) / self.wheel_radius
        peak = max(abs(left), abs(right))
        if peak > self._max_wheel:  # scale both wheels: keeps the curvature, so the path stays the planned one
            left, right = left * self._max_wheel / peak, right * self._max_wheel / peak
        if self._pending:
            self._pending.append((left, right))
            left, right = self._pending.popleft()
        ctrl = self._ctrl
        ctrl[self._ctrl_left] = left
        ctrl[self._ctrl_right] = right

    def tick(self, v: float, w: float) -> None:
        """Command travel speed v (m/s, body +x) and yaw rate w (rad/s), then run one control period."""
        self.command(v, w)
        if self._n > 1:
            opt = self._opt
            opt.disableflags = self._flags_fast
            _step(self.model, self.data, self._n - 1)
            opt.disableflags = self._flags
        _step(self.model, self.data)
        touching = self._sensordata[self._touch_adr] > 0
        if touching and not self.touching:
            self.touches += 1
        self.touching = touching
        if self.estimate is not None:
            self.estimate.update()
        for hook in self.tick_hooks:
            hook()
        self._ticks += 1
        if self._ticks == self._next_sample:
            self._run_samplers()

    def sample_every(self, ticks: int, hook: Callable[[], None]) -> None:
        """Call `hook` after every `ticks`-th control tick from now on, until `stop_sampling(hook)` (a recorder's
        pose samples: ~6,200 ticks per 8 physical episodes, one in five of them sampled at 10 Hz, where a hook
        called at every tick to count them down cost the recording ~2 ms; scripts/bench/bench_mcap.py)."""
        if ticks < 1:
            raise ValueError(f"a sampler runs every tick at most, not every {ticks}")
        self._samplers.append([hook, ticks, self._ticks + ticks])
        self._schedule()

    def stop_sampling(self, hook: Callable[[], None]) -> None:
        """Stop calling a hook that `sample_every` scheduled (a ValueError if it is not scheduled)."""
        for i, (scheduled, _, _) in enumerate(self._samplers):
            if scheduled == hook:
                del self._samplers[i]
                self._schedule()
                return
        raise ValueError(f"{hook!r} is not sampling")

    def _schedule(self) -> None:
        self._next_sample = min([sampler[2] for sampler in self._samplers]) if self._samplers else -1

    def _run_samplers(self) -> None:
        if len(self._samplers) == 1:  # the usual case, one recorder: no copy, no search (0.6 of 1.5 µs a sample)
            sampler = self._samplers[0]
            sampler[2] = self._next_sample = self._ticks + sampler[1]
            sampler[0]()  # which may stop or add samplers: both schedule anew
            return
        for sampler in list(self._samplers):  # a hook may stop its own sampling
            if sampler[2] == self._ticks:
                sampler[2] += sampler[1]
                sampler[0]()
        self._schedule()

    def stop(self) -> None:
        """Zero both wheel commands now, and any still on their way to the motors."""
        self._ctrl[self._ctrl_left] = self._ctrl[self._ctrl_right] = 0.0
        for i in range(len(self._pending)):
            self._pending[i] = (0.0, 0.0)

    # -- primitives ---------------------------------------------------------------------------------------------
    def _timeout_ticks(self, ideal: float) -> int:
        """Control ticks a primitive whose ideal profile takes `ideal` seconds may run before it gives up: the
        timeout follows the cell size and the speed limits (a fixed 4 s timed out every move on 4.5 m cells)."""
        return math.ceil((self.config.timeout_factor * ideal + self.config.timeout_slack) / self._dt)

    def run(self, primitive: Primitive) -> PhaseResult:
        """Run a primitive to its end, one control tick per command."""
        while True:
            try:
                v, w = next(primitive)
            except StopIteration as done:
                return done.value
            self.tick(v, w)

    def turn(self, target_yaw: float) -> PhaseResult:
        """Rotate in place to `target_yaw` (rad): trapezoidal yaw rate, proportional in the last degrees."""
        return self.run(self.turning(target_yaw))

    def drive(self, tx: float, ty: float, axis_yaw: float, body_yaw: float) -> PhaseResult:
        """Drive to (tx, ty) along the line of direction `axis_yaw`, the chassis held at `body_yaw` (the axis for
        forward travel, the axis + pi for reverse)."""
        return self.run(self.driving(tx, ty, axis_yaw, body_yaw))

    def turning(self, target_yaw: float) -> Primitive:
        """`turn` as a primitive: the commands of each control period."""
        cfg = self.config
        w_max, alpha = math.radians(cfg.max_turn_rate_deg), math.radians(cfg.max_turn_accel_deg)
        tol, settle, settle_rate = math.radians(cfg.heading_tolerance_deg), cfg.settle_speed, math.radians(
            cfg.settle_rate_deg)
        dw = alpha * self._dt
        ticks = self._timeout_ticks(profile_time(wrap(target_yaw - self.believed_pose()[2]), w_max, alpha))
        w_cmd = 0.0
        for i in range(ticks):
            x, y, yaw = self.believed_pose()
            e = wrap(target_yaw - yaw)
            speed, w_now = self._speeds()
            if abs(e) < tol and abs(w_now) < settle_rate and speed < settle:
                self.stop()
                return PhaseResult(i * self._n)
            # Brake on the angle left after this control period: a command acts one period late, and braking on
            # the angle left now overshoots by degrees, then takes longer to come back than the turn itself took.
            # With latency, on the angle left once the queued commands have run, at the rate they end on.
            left = (wrap(target_yaw - self._predicted(x, y, yaw)[2]) - w_cmd * self._dt if self._predict
                    else e - w_now * self._dt)
            mag = min(w_max, math.sqrt(2 * alpha * abs(left)), cfg.turn_gain * abs(left))
            w_ref = math.copysign(mag, left)
            w_cmd = min(max(w_ref, w_cmd - dw), w_cmd + dw)
            yield 0.0, w_cmd
        self.stop()
        return PhaseResult(ticks * self._n, timeout=True)

    def driving(self, tx: float, ty: float, axis_yaw: float, body_yaw: float) -> Primitive:
        """`drive` as a primitive: the commands of each control period."""
        cfg = self.config
        ux, uy = math.cos(axis_yaw), math.sin(axis_yaw)
        sign = 1.0 if abs(wrap(body_yaw - axis_yaw)) < math.pi / 2 else -1.0
        v_max, a = cfg.max_speed, cfg.max_accel
        w_max = math.radians(cfg.max_turn_rate_deg)
        tol_p, tol_h, settle = cfg.position_tolerance, math.radians(cfg.heading_tolerance_deg), cfg.settle_speed
        settle_rate = math.radians(cfg.settle_rate_deg)
        dv = a * self._dt
        x, y, _ = self.believed_pose()
        ticks = self._timeout_ticks(profile_time(math.hypot(tx - x, ty - y), v_max, a))
        v_cmd = 0.0
        for i in range(ticks):
            x, y, yaw = self.believed_pose()
            dx, dy = tx - x, ty - y
            along = dx * ux + dy * uy  # distance still to go along the line
            cross = dy * ux - dx * uy  # the AGV's offset to the left of the line, negated
            e = wrap(yaw - body_yaw)
            speed, w_now = self._speeds()
            if math.hypot(dx, dy) < tol_p and abs(e) < tol_h and speed < settle and abs(w_now) < settle_rate:
                self.stop()
                return PhaseResult(i * self._n)
            if self._predict:  # steer and brake on where the queued commands will have taken the AGV
                x, y, yaw = self._predicted(x, y, yaw)
                dx, dy = tx - x, ty - y
                along, cross, e = dx * ux + dy * uy, dy * ux - dx * uy, wrap(yaw - body_yaw)
            left = along - v_cmd * self._dt  # as in `turn`: brake on what is left after this period
            mag = min(v_max, math.sqrt(2 * a * abs(left)), cfg.approach_gain * abs(left))
            v_ref = math.copysign(mag, left)
            v_cmd = min(max(v_ref, v_cmd - dv), v_cmd + dv)
            w = -cfg.heading_gain * e + cfg.cross_track_gain * v_cmd * cross
            w = min(max(w, -w_max), w_max)
            yield sign * v_cmd, w
        self.stop()
        return PhaseResult(ticks * self._n, timeout=True)
