"""`McapRecorder`: the `RunObserver` that records a run, in the profile its sink writes: Foxglove's schemas
(`foxglove_sink.FoxgloveSink`, the default, to a file, a live view or both) or ROS 2 messages
(`ros2_sink.Ros2Sink`, ``profile="ros2"``).  The recorder keeps what every profile needs; the sink decides what
the messages look like (`sink`).

A step only captures what it must (when it happened, the event, the physical pose at that moment); the log times
are taken and the messages built and written in one burst when the episode ends.  Written step by step between the
learner's updates, the same work cost ~90 µs a step in training (cold caches), ~3x what the burst costs
(docs/reference/recording.md).  While a live client watches, messages go out as they happen instead; while nobody
watches a live-only run, nothing is built.

What makes the file survive a crash:

* the writer is flushed at every episode end, which closes the chunk in progress and hands it to the OS, so a
  SIGKILL loses at most the episode in flight (which is also all that is held in memory), and
  `agv inspect --salvage` recovers every episode before it;
* SIGINT and SIGTERM unwind the loop as `agv_mujoco.core.signals.Interrupted` while any recorder is open (the
  one signal path of every command), the loop's own cleanup closes the recorder, and an `atexit` hook closes
  whatever recorder is still open, so the file gets its summary section and index;
* a disk that fills or fails is one `WriteError` naming the log (`mcap_file.McapFile`, which both profiles write
  through), never the SDK's own error.
"""

from __future__ import annotations

import atexit
import contextlib
import functools
import io
import math
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from agv_mujoco.core import signals
from agv_mujoco.envs.observers import EpisodeSummary, StepEvent
from agv_mujoco.maps.layout import Layout
from agv_mujoco.recording import scene, sensors, topics
from agv_mujoco.recording.camera import CameraView
from agv_mujoco.recording.clock import LogClock
from agv_mujoco.recording.foxglove_sink import FoxgloveSink  # imports foxglove before `_close_all` is registered
from agv_mujoco.recording.live import Address
from agv_mujoco.recording.sink import SCENE_EVERY_S, EpisodeStart, Sink, episode_record, step_record
from agv_mujoco.recording.telemetry import (
    SAMPLE_WIDTH,
    MotionSample,
    Telemetry,
    estimate_source,
    motion_source,
    obstacle_source,
    sample_of,
    telemetry_source,
)

if TYPE_CHECKING:
    from agv_mujoco.envs.agv_env import AGVEnv

__all__ = ["GRID_STEP_S", "MOTION_HZ", "PROFILES", "SCENE_EVERY_S", "McapRecorder"]

PROFILES = ("foxglove", "ros2")
"""Recording profiles: Foxglove's schemas (the default) and ROS 2 messages (docs/how-to/ros2.md)."""

GRID_STEP_S = 0.25
"""Log time of one grid step: the env's render rate (4 steps/s), so a grid run replays at the speed of its video."""

MAX_PENDING = 20_000
"""Deferred writes held before they are written anyway (without a flush), bounding memory in very long episodes."""

MOTION_HZ = 10.0
"""Pose and wheel samples per simulated second while the physical AGV moves (one move is ~1.3 s): a dozen samples
per move plays back smoothly in Foxglove; 20 Hz doubled the recorder's share of a physical evaluation
(scripts/bench/bench_mcap.py).  Rays are drawn at cell arrivals only (`telemetry.motion_source`)."""


def observation_kind(config: Any) -> str:
    """What the observation holds, for the step schema: the MDP's observation kind and any extension."""
    kind = str(getattr(config, "observation", "paper"))
    extension = getattr(config, "observation_extension", "none")
    return kind if extension in (None, "none") else f"{kind}+{extension}"


def _writes(method: Callable[..., None]) -> Callable[..., None]:
    """A recorder method that may write to the file (a message can close a chunk): a failing disk is raised as the
    `WriteError` naming the log, and a signal that arrived while the SDK wrote a chunk through the file is raised
    once the method is done (`agv_mujoco.core.signals.callback_methods`)."""

    @functools.wraps(method)
    def guarded(self: McapRecorder, *args: Any, **kwargs: Any) -> None:
        try:
            method(self, *args, **kwargs)
        except Exception as exc:
            error = self._sink.failure(exc)
            if error is None or error is exc:
                raise
            raise error from None
        signals.raise_held()

    return guarded


class _Mounts:
    """The sensors of one AGV namespace: the rangefinders read from the compiled model they belong to, and the
    LiDAR's mount once its first scan of the episode placed it."""

    def __init__(self) -> None:
        self.rangefinders: list[sensors.SensorMount] = []
        self.of: Any = None
        """The compiled model `rangefinders` were read from."""
        self.lidar: sensors.SensorMount | None = None


class McapRecorder:
    """Record a run (episodes of steps) through a recording profile's sink.

    Args:
        path: the .mcap file to write (replaced when `overwrite`, the default, as a rerun should); None for a
            live view only.
        metadata: MCAP metadata records, name -> {key: value}; values that are not strings are stored as JSON.
        grid_step_s: log time per step where the world has no clock of its own (the grid).
        motion_hz: samples per simulated second during a physical move, taken from the wheel controller's tick
            hooks; 0 logs the physical channels once per step only.
        start_time_ns: log time of the first record; the wall clock by default, so Foxglove shows when it ran.
        live: serve the channels over the Foxglove WebSocket protocol at this address as well (Foxglove profile).
        world_namespaces: put each world's AGV under its own namespace (`/grid/...`, `/mujoco/...`), for logs
            that hold episodes of both worlds (a transfer).
        profile: "foxglove" (Foxglove's schemas) or "ros2" (ROS 2 messages a ROS 2 player replays).
    """

    def __init__(
        self,
        path: str | Path | None,
        *,
        metadata: Mapping[str, Mapping[str, Any]] | None = None,
        grid_step_s: float = GRID_STEP_S,
        motion_hz: float = MOTION_HZ,
        start_time_ns: int | None = None,
        overwrite: bool = True,
        live: Address | None = None,
        world_namespaces: bool = False,
        profile: str = "foxglove",
    ) -> None:
        self.path = None if path is None else Path(path)
        self.profile = profile
        self._sink = _open_sink(profile, self.path, overwrite, live)
        self._clock = LogClock(start_time_ns)
        self._grid_step_s = grid_step_s
        self._motion_period = 1.0 / motion_hz if motion_hz > 0 else 0.0
        self._world_namespaces = world_namespaces
        self._sampled: tuple[Any, Callable[[], None]] | None = None
        """(the wheel controller, the hook it calls) while the AGV is sampled mid-move."""
        self._rows: list[float] = []
        """Motion samples not written yet, flat, a `MotionSample` each (`_sampler`), captured by `_seal`."""
        self._row_estimates: list[float] = []
        """The estimate (x, y, yaw) beside each of `_rows`, flat, where it is sampled."""
        self._sealed = 0
        """Samples of `_rows` captured so far (`_seal`)."""
        self._env: AGVEnv | None = None
        self._episode = 0
        self._layout: Layout | None = None
        self._agvs: dict[topics.AgvNamespace, _Mounts] = {}
        self._mounts: _Mounts | None = None
        self._state_dim: int | None = None
        self._world_kind: type | None = None
        self._mjcf_hash: int | None = None
        self._sim_start = 0.0
        self._sources_of: Any = None
        """The world `_telemetry` and `_motion` were taken from."""
        self._telemetry: Callable[[], Telemetry] | None = None
        self._motion: Callable[[], MotionSample] | None = None
        self._estimate: Callable[[], tuple[float, float, float]] | None = None
        """The AGV's own pose estimate, sampled beside each pose while the sink wants it and odometry is on."""
        self._obstacles: Callable[[], tuple[Any, Any]] | None = None
        """The moving obstacles' poses, sampled beside each pose where the world has them."""
        self._camera: CameraView | None = None
        self._pending: list[tuple[Callable[..., None], float | None, tuple[Any, ...]]] = []
        """Captured writes: (write, when it happened (`_capture`), its arguments)."""
        self._closed = False
        try:
            for name, values in (metadata or {}).items():
                self.write_metadata(name, values)
        except BaseException:
            self._sink.close()
            if self.path is not None:  # a log that could not even take its metadata holds nothing: not kept
                self.path.unlink(missing_ok=True)
            raise
        _register(self)

    @property
    def live(self) -> Any:
        """The live server (Foxglove profile with `live`), else None."""
        return self._sink.live

    # -- RunObserver -----------------------------------------------------------------------------------------------
    @_writes
    def on_episode_start(self, episode: int, env: AGVEnv) -> None:
        """Called after `env.reset()`: the env holds the new episode's layout and the AGV at its start."""
        self._env = getattr(env, "unwrapped", env)
        self._episode = episode
        self._open_episode()

    @_writes
    def on_step(self, event: StepEvent) -> None:
        if self._env is None:
            raise RuntimeError("on_step before on_episode_start: the recorder needs the env to place the AGV")
        if not self._sink.publishing():
            return
        self._seal()
        if self._telemetry is not None:
            telemetry = self._telemetry()
            when = telemetry["sim_time"] - self._sim_start
        else:
            telemetry, when = None, event.step * self._grid_step_s
        estimate = None if self._estimate is None else self._estimate()
        self._capture(self._write_step, when, (event, telemetry, estimate, getattr(self._env.world, "last_scan", None)))
        self._capture_obstacles()

    @_writes
    def on_episode_end(self, summary: EpisodeSummary) -> None:
        self._detach_motion()
        self._drain()
        self._sink.end_episode(self._clock.last, episode_record(summary))
        self.flush()

    def close(self) -> None:
        """Finish the file (summary section, indexes) and stop the live server. Safe to call twice, and called at
        exit if forgotten."""
        if self._closed:
            return
        with signals.deferred():
            self._closed = True
            try:
                self._detach_motion()
                if not self._sink.failed:
                    self._drain()
            finally:
                self._pending = []
                self._clear_rows()
                self._sink.close()
                _unregister(self)

    # -- extras for loops that have more to say ----------------------------------------------------------------------
    @_writes
    def write_metadata(self, name: str, values: Mapping[str, Any]) -> None:
        self._sink.write_metadata(name, values)

    @_writes
    def on_frame(self, rgb: np.ndarray, quality: int = 85) -> None:
        """A camera frame (H x W x 3 uint8) of the world's camera, JPEG-compressed (0.8 ms at 320x240), for renderers
        to pass on, with the camera's pose and calibration.

        It is stamped with the physical world's simulated time when there is one (a renderer samples frames
        mid-move), else with the time of the last step."""
        if not self._sink.publishing():
            return
        from PIL import Image

        buffer = io.BytesIO()
        frame = np.asarray(rgb, dtype=np.uint8)
        Image.fromarray(frame).save(buffer, format="JPEG", quality=quality)
        world = getattr(self._env, "world", None)
        data = getattr(world, "data", None)
        self._seal()
        when = None if data is None else data.time - self._sim_start
        if self._camera is None and data is not None:
            self._camera = CameraView(world, world.camera)
        camera = None if self._camera is None else self._camera.pose()
        self._capture(self._sink.frame, when, (buffer.getvalue(), frame.shape[1], frame.shape[0], camera))

    def flush(self) -> None:
        """Close the chunk in progress and hand it to the OS: what is written so far survives a SIGKILL."""
        if not self._closed:
            self._sink.flush()

    def __enter__(self) -> McapRecorder:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- internals ---------------------------------------------------------------------------------------------------
    def _namespace(self) -> topics.AgvNamespace:
        return topics.AgvNamespace(world=self._env.world.name) if self._world_namespaces else topics.ROOT

    def _open_rl_channels(self) -> None:
        """The step schema follows this run's observation, which may not change within one log."""
        env = self._env
        state_dim = int(env.observation_space.shape[0])
        if self._state_dim is None:
            self._sink.open_rl_channels(state_dim, observation_kind(env.config))
            self._state_dim = state_dim
        elif state_dim != self._state_dim:
            raise ValueError(f"the observation changed from {self._state_dim} to {state_dim} values within one log")

    def _open_episode(self) -> None:
        """Start the episode's stretch of log time; publish the world; attach the MJCF when the model is new."""
        self._detach_motion()
        self._drain()  # a loop that skipped on_episode_end still gets the last episode written
        ns = self._clock.begin_episode()
        env = self._env
        layout = env.layout
        previous = self._layout
        new_layout = layout != previous
        new_map = previous is None or previous.cell_size != layout.cell_size or not np.array_equal(
            previous.obstacles, layout.obstacles) or type(self._env.world) is not self._world_kind
        self._layout, self._world_kind = layout, type(self._env.world)
        agv = self._namespace()
        mounts = self._agvs.get(agv)
        if mounts is None:
            mounts = self._agvs[agv] = _Mounts()
        self._mounts = mounts
        if env.world is not self._sources_of:  # the same world object across tasks: inspect its methods once
            self._sources_of = env.world
            self._telemetry, self._motion = telemetry_source(env.world), motion_source(env.world)
        self._estimate = estimate_source(env.world) if self._sink.wants_estimate else None
        self._obstacles = obstacle_source(env.world)
        self._camera = None
        self._open_rl_channels()
        self._attach_mjcf(ns, new_map)
        telemetry = None
        if self._telemetry is None:
            pose = (*scene.cell_centre(layout.start, layout), 0.0)
        else:
            telemetry = self._telemetry()
            self._sim_start = telemetry["sim_time"]
            pose = (telemetry["x"], telemetry["y"], telemetry["yaw"])
        model = getattr(env.world, "model", None)
        if self._telemetry is None:
            mounts.rangefinders, mounts.of = [], None
        elif model is not mounts.of:  # a new map compiles a new model; a new task on it keeps the model
            mounts.rangefinders, mounts.of = sensors.rangefinder_mounts(env.world), model
        mounts.lidar = None
        controller = getattr(env.world, "controller", None)
        wheels = (controller.wheel_radius, controller.track) if hasattr(controller, "wheel_radius") else None
        self._sink.begin_episode(ns, EpisodeStart(
            episode=self._episode, layout=layout, new_layout=new_layout, agv=agv, agvs=list(self._agvs), pose=pose,
            telemetry=telemetry, estimate=None if self._estimate is None else self._estimate(),
            rangefinders=mounts.rangefinders, wheels=wheels,
            rangefinder_range=getattr(getattr(env.world, "config", None), "rangefinder_range", None),
            obstacles=None if self._obstacles is None else (env.world.traffic.kinds, env.world.traffic.half)))
        self._capture_obstacles()
        if self._telemetry is not None:
            self._attach_motion()

    def _attach_mjcf(self, ns: int, new_map: bool) -> None:
        """The world's MJCF as an attachment, once per map: writing the XML costs ~1-2 ms on paper-10 (~8 ms on
        paper-30; `MujocoWorld.mjcf_xml`), and a new task on the same map compiles a model that differs only in
        where the AGV starts, which the log's poses say."""
        mjcf = getattr(self._env.world, "mjcf_xml", None)
        if self.path is None or not callable(mjcf) or not new_map:
            return
        xml = mjcf()
        if hash(xml) != self._mjcf_hash:
            self._mjcf_hash = hash(xml)
            self._sink.attach(ns, f"episode-{self._episode}.xml", topics.MJCF_MEDIA_TYPE, xml.encode())

    def _attach_motion(self) -> None:
        """Sample the AGV every few control ticks (`WheelController.sample_every`): the motion period in ticks of
        the world's controller, rounded up as a schedule on its simulated time would be."""
        self._detach_motion()
        controller = getattr(self._env.world, "controller", None)
        if self._motion_period and self._motion is not None and callable(getattr(controller, "sample_every", None)):
            tick_s = controller.config.steps_per_tick * controller.model.opt.timestep
            hook = self._sampler()
            controller.sample_every(max(1, math.ceil(self._motion_period / tick_s - 1e-6)), hook)
            self._sampled = (controller, hook)

    def _detach_motion(self) -> None:
        if self._sampled is not None:
            controller, hook = self._sampled
            controller.stop_sampling(hook)
            self._sampled = None

    def _sampler(self) -> Callable[[], None]:
        """The hook that takes a motion sample.  Where nothing else needs the sample's log time at once (a file
        without a live view, a world without moving obstacles), it only keeps the sample's numbers (`_rows`):
        ~1,300 samples per 8 physical episodes, each taken between physics steps that leave the caches cold, where
        its log time, a tuple or two and a deferred call per sample cost more than the sample itself and made the
        garbage collector run; `_seal` captures them as one batch before the next event, and they reach the sink
        as flat lists (`Sink.motions`).  Otherwise `_on_sample`."""
        if self._sink.live is not None or self._obstacles is not None:
            return self._on_sample
        keep, motion, estimate = self._rows.extend, self._motion, self._estimate
        if estimate is None:
            sampler = getattr(self._env.world, "motion_sampler", None)  # `MujocoWorld.motion_sampler`: a frame less
            return sampler(keep) if callable(sampler) else lambda: keep(motion())
        keep_estimate = self._row_estimates.extend

        def sample() -> None:
            keep(motion())
            keep_estimate(estimate())

        return sample

    def _seal(self) -> None:
        """The samples kept since the last event (`_sampler`), captured as one batch in their place, before the
        next event is captured."""
        first, stop = self._sealed, len(self._rows) // SAMPLE_WIDTH
        if stop > first:
            self._sealed = stop
            self._capture(self._write_motions, None, (first, stop))

    def _write_motions(self, ns: int, first: int, stop: int) -> None:
        """Samples [first, stop) of `_rows` to the sink (`Sink.motions`), each stamped with its own simulated time
        (`ns`, the time before them, is not theirs)."""
        estimates = self._row_estimates
        stamps = self._clock.at_each(self._rows[first * SAMPLE_WIDTH:stop * SAMPLE_WIDTH:SAMPLE_WIDTH],
                                     self._sim_start)
        self._sink.motions(stamps, self._rows[first * SAMPLE_WIDTH:stop * SAMPLE_WIDTH],
                           estimates[first * 3:stop * 3] if estimates else None)

    def _clear_rows(self) -> None:
        self._rows.clear()
        self._row_estimates.clear()
        self._sealed = 0

    def _on_sample(self) -> None:
        """A motion sample is due (50 control ticks per simulated second by default, one in five sampled at 10 Hz),
        taken with its log time at once: a live client may be watching, or the moving obstacles are sampled with
        it.  The controller keeps the schedule, so a sample nobody takes (a live view without a client) still keeps
        it."""
        if self._sink.publishing():
            sample = self._motion()
            estimate = None if self._estimate is None else self._estimate()
            self._capture(self._sink.motion, sample[0] - self._sim_start, (sample, estimate))
            if self._obstacles is not None:
                self._capture_obstacles()

    # -- captured writes: deferred to the episode's end, or written at once while a live client watches ----------------
    # A capture keeps `when` it happened, in seconds into the episode (None: at the time of the capture before it),
    # and takes its log time from the clock when it is written: in capture order, so the log times are what they
    # would be if taken at once, and a step taken between physics steps, where the caches are cold, does not pay.
    def _capture(self, write: Callable[..., None], when: float | None, args: tuple[Any, ...]) -> None:
        if self._sink.watched:
            self._drain()
            write(self._stamp(when), *args)
            return
        self._pending.append((write, when, args))
        if len(self._pending) >= MAX_PENDING:
            self._drain()

    def _stamp(self, when: float | None) -> int:
        return self._clock.last if when is None else self._clock.at(when)

    def _capture_obstacles(self) -> None:
        """The moving obstacles now, at the log time of the capture just before (a step, a pose sample, a start)."""
        if self._obstacles is not None:
            xy, yaw = self._obstacles()
            self._capture(self._sink.obstacles, None, (xy.copy(), yaw.copy()))

    def _drain(self) -> None:
        self._seal()
        pending, self._pending = self._pending, []
        stamp = self._stamp
        try:
            for write, when, args in pending:
                write(stamp(when), *args)
        finally:
            self._clear_rows()

    def _write_step(self, ns: int, event: StepEvent, telemetry: Telemetry | None,
                    estimate: tuple[float, float, float] | None, lidar: Any) -> None:
        if telemetry is None:
            x, y = scene.cell_centre(event.info["cell"], self._layout)
            yaw = scene.ACTION_YAWS[event.action]
        else:
            x, y, yaw = telemetry["x"], telemetry["y"], telemetry["yaw"]
        sink, mounts = self._sink, self._mounts
        if lidar is not None and mounts.lidar is None:  # the LiDAR's frame goes out before its first scan
            mounts.lidar = sensors.lidar_mount(x, y, yaw, lidar)
            sink.lidar_mount(ns, mounts.lidar)
        if telemetry is None:
            sink.pose(ns, x, y, yaw)
        else:
            sink.motion(ns, sample_of(telemetry), estimate)
            if mounts.rangefinders and "rangefinders" in telemetry:
                sink.rays(ns, telemetry["rangefinders"])
        if lidar is not None:
            sink.scan(ns, lidar, yaw)
        sink.step(ns, step_record(event))


def _open_sink(profile: str, path: Path | None, overwrite: bool, live: Address | None) -> Sink:
    if profile == "foxglove":
        return FoxgloveSink(path, overwrite=overwrite, live=live)
    if profile == "ros2":
        if live is not None:
            raise ValueError("the live view streams the Foxglove profile; record ROS 2 to a file without --live")
        if path is None:
            raise ValueError("the ROS 2 profile records to a file")
        from agv_mujoco.recording.ros2_sink import Ros2Sink

        return Ros2Sink(path, overwrite=overwrite)
    raise ValueError(f"unknown recording profile {profile!r}; profiles: {', '.join(PROFILES)}")


# -- process-wide safety net -----------------------------------------------------------------------------------------
_OPEN: set[McapRecorder] = set()
"""Open recorders, held strongly: one its owner forgot still gets its last episode written and closed at exit."""


def _register(recorder: McapRecorder) -> None:
    signals.install()  # SIGINT and SIGTERM unwind the loop that records, whoever runs it
    _OPEN.add(recorder)


def _unregister(recorder: McapRecorder) -> None:
    if recorder in _OPEN:
        _OPEN.discard(recorder)
        signals.uninstall()


@atexit.register
def _close_all() -> None:
    # Registered after foxglove's own shutdown hook (imported by the sinks), so it runs first: atexit is last-in
    # first-out.
    for recorder in list(_OPEN):
        with contextlib.suppress(Exception):  # the error that stopped the run has been raised already
            recorder.close()
