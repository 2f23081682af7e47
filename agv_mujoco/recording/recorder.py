"""`McapRecorder`: a `RunObserver` that publishes a run as Foxglove channels, to an MCAP file that Foxglove opens as
it is, to a live Foxglove WebSocket view (`live.LiveServer`), or both.

It publishes through foxglove-sdk, which encodes Foxglove's own schemas natively, into a private `foxglove.Context`,
so two recorders, or any other Foxglove logging in the process, never mix their channels; the MCAP writer and the
live server are that context's sinks.

A step only captures what it must (its log time, the event, the physical pose at that moment); the messages are
built and written in one burst when the episode ends.  Written step by step between the learner's updates, the
same work cost ~90 µs a step in training (cold caches), ~3x what the burst costs (docs/reference/recording.md).  While a
live client watches, messages go out as they happen instead; while nobody watches a live-only run, nothing is built.

What makes a log readable from any point: every `/scene` holds the whole world and is re-sent at each episode start
and every `SCENE_EVERY_S` of log time, with the map and the sensors' static frames, so a seek anywhere finds the
shelves, the map, the paths and the frames.

What makes the file survive a crash:

* the writer is flushed at every episode end, which closes the chunk in progress and hands it to the OS, so a
  SIGKILL loses at most the episode in flight (which is also all that is held in memory), and
  `agv inspect --salvage` recovers every episode before it;
* SIGINT and SIGTERM unwind the loop as `agv_mujoco.core.signals.Interrupted` while any recorder is open (the
  one signal path of every command), the loop's own cleanup closes the recorder, and an `atexit` hook closes
  whatever recorder is still open, so the file gets its summary section and index;
* a disk that fills or fails is one `WriteError` naming the log (`mcap_file.McapFile`), never the SDK's own error.
"""

from __future__ import annotations

import atexit
import contextlib
import functools
import io
import json
import math
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

import foxglove
import numpy as np
from foxglove.mcap import MCAPCompression, MCAPWriteOptions
from foxglove.messages import (
    CameraCalibration,
    CompressedImage,
    FrameTransform,
    Grid,
    LaserScan,
    PoseInFrame,
    SceneUpdate,
)

from agv_mujoco.core import signals
from agv_mujoco.envs.observers import EpisodeSummary, StepEvent
from agv_mujoco.maps.layout import Layout
from agv_mujoco.recording import scene, sensors, topics
from agv_mujoco.recording.camera import CameraView, calibration
from agv_mujoco.recording.clock import LogClock
from agv_mujoco.recording.live import Address, LiveServer
from agv_mujoco.recording.mcap_file import McapFile
from agv_mujoco.recording.telemetry import MotionSample, Telemetry, motion_source, sample_of, telemetry_source

if TYPE_CHECKING:
    from agv_mujoco.envs.agv_env import AGVEnv

GRID_STEP_S = 0.25
"""Log time of one grid step: the env's render rate (4 steps/s), so a grid run replays at the speed of its video."""

MAX_PENDING = 20_000
"""Deferred writes held before they are written anyway (without a flush), bounding memory in very long episodes."""

MOTION_HZ = 10.0
"""Pose and wheel samples per simulated second while the physical AGV moves (one move is ~1.3 s): a dozen samples
per move plays back smoothly in Foxglove; 20 Hz doubled the recorder's share of a physical evaluation
(scripts/bench/bench_mcap.py).  Rays are drawn at cell arrivals only (`telemetry.motion_source`)."""

SCENE_EVERY_S = 10.0
"""Log seconds between re-sends of the scene and map within an episode (besides one at every episode start), so
a player that looks back only a little, or a live client that just connected, still finds the world."""
_SCENE_EVERY_NS = round(SCENE_EVERY_S * 1e9)

PATH_EVERY_S = 5.0
"""Log seconds between updates of the driven path (20 grid steps, about four physical moves), and one at the
episode end: the path is one growing line, so updating it every step would cost O(steps^2)."""
_PATH_EVERY_NS = round(PATH_EVERY_S * 1e9)

PATH_SPACING = 0.05
"""New driven-path point only once the AGV moved this many cell sizes from the last (`scene.DrivenPath`)."""

MAX_PATH_POINTS = 1000
"""A longer driven path keeps every other point, so one path message stays small however long an episode runs."""

_WRITE_OPTIONS = MCAPWriteOptions(compression=MCAPCompression.Zstd, compression_level=1, compression_threads=0)
"""zstd on the calling thread: the default spawns a compression thread per core, which competes with the training
loop on a small machine; an episode's chunk is small, so compressing it inline is cheap.  Level 1 rather than the
default 3: compressing 8 physical episodes took 1.7 instead of 3.7 ms of CPU for a file 1.3 % larger (318 vs
314 kB; lz4 0.8 ms but 400 kB)."""

_SCHEMAS = {f"foxglove.{message.__name__}": message.get_schema() for message in (
    Grid, SceneUpdate, FrameTransform, PoseInFrame, LaserScan, CompressedImage, CameraCalibration)}
"""The official Foxglove schema (protobuf, as foxglove-sdk's typed channels carry it) of each schema name."""


def _jsonable(value: Any) -> Any:
    """`json.dumps` fallback for what loops put in summaries: numpy scalars and arrays, tuples, dataclasses."""
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    if hasattr(value, "to_dict"):
        return value.to_dict()
    return str(value)


_ENCODER = json.JSONEncoder(separators=(",", ":"), default=_jsonable)
"""One encoder for every record: `json.dumps` with any non-default option builds a new encoder per call (11 µs
instead of 7 µs for a step record)."""


_WHEELS_JSON = b'{"command":[%.9g,%.9g],"velocity":[%.9g,%.9g],"sim_time":%.9g}'
"""The wheel record (`topics.WHEELS_JSON_SCHEMA`) formatted directly, as it goes out at every motion sample: the
JSON encoder took 4x as long for these five floats (finite always: servo commands, encoder speeds, time), and
`%r`'s shortest round-trip repr still 6x as long as 9 significant digits (3.8 vs 0.6 µs), which is finer than the
encoders resolve and keeps sim_time to 0.1 ms for a day.  `%g` also formats numpy floats, which `%r` does not as
JSON."""


def _dumps(record: Mapping[str, Any]) -> bytes:
    return _ENCODER.encode(record).encode()


def _floats(values: Any) -> list[float] | None:
    if values is None:
        return None
    return values.tolist() if isinstance(values, np.ndarray) else [float(v) for v in values]


def observation_kind(config: Any) -> str:
    """What the observation holds, for the step schema: the MDP's observation kind and any extension."""
    kind = str(getattr(config, "observation", "paper"))
    extension = getattr(config, "observation_extension", "none")
    return kind if extension in (None, "none") else f"{kind}+{extension}"


class _AgvTrack:
    """What the recorder keeps per AGV namespace: its sensor mounts, the path driven this episode, the encoder of
    its poses, and the `log` methods of the channels written at every pose sample, looked up once here rather than
    per message."""

    def __init__(self, agv: topics.AgvNamespace, channel: Callable[[str], Any]) -> None:
        self.agv = agv
        self.poses = scene.PoseMessages(agv)
        self.static: list[FrameTransform] = []
        self.rangefinders: list[sensors.SensorMount] = []
        self.mounts_of: Any = None
        """The compiled model `rangefinders` were read from."""
        self.lidar: sensors.SensorMount | None = None
        self.path: scene.DrivenPath | None = None
        self.path_due = 0
        """Log time (ns) from which the next pose sample also re-sends the driven path."""
        self.log_tf, self.log_pose, self.log_path = (channel(topic).log for topic in (agv.tf, agv.pose, agv.path))
        self.log_wheels: Callable[..., None] | None = None
        """The bytes-only `log` of the wheels' JSON channel, set once the channel is opened (physical worlds)."""


def _writes(method: Callable[..., None]) -> Callable[..., None]:
    """A recorder method that may write to the file (a message can close a chunk): a failing disk is raised as the
    `WriteError` naming the log."""

    @functools.wraps(method)
    def guarded(self: McapRecorder, *args: Any, **kwargs: Any) -> None:
        try:
            return method(self, *args, **kwargs)
        except Exception as exc:
            error = None if self._file is None else self._file.failure(exc)
            if error is None or error is exc:
                raise
            raise error from None

    return guarded


class McapRecorder:
    """Publish a run (episodes of steps) as Foxglove channels, JSON RL records, metadata and attachments.

    Args:
        path: the .mcap file to write (replaced when `overwrite`, the default, as a rerun should); None for a
            live view only.
        metadata: MCAP metadata records, name -> {key: value}; values that are not strings are stored as JSON.
        grid_step_s: log time per step where the world has no clock of its own (the grid).
        motion_hz: samples per simulated second during a physical move, taken from the wheel controller's tick
            hooks; 0 logs the physical channels once per step only.
        start_time_ns: log time of the first record; the wall clock by default, so Foxglove shows when it ran.
        live: serve the channels over the Foxglove WebSocket protocol at this address as well.
        world_namespaces: put each world's AGV under its own namespace (`/grid/...`, `/mujoco/...`), for logs
            that hold episodes of both worlds (a transfer).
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
    ) -> None:
        if path is None and live is None:
            raise ValueError("a recorder needs a file, a live address or both")
        self.path = None if path is None else Path(path)
        self._context = foxglove.Context()
        self._file = None if path is None else McapFile(self.path, self._context, _WRITE_OPTIONS, overwrite)
        self.live = None if live is None else LiveServer(live, self._context)
        self._channels: dict[str, Any] = {}
        self._clock = LogClock(start_time_ns)
        self._grid_step_s = grid_step_s
        self._motion_period = 1.0 / motion_hz if motion_hz > 0 else 0.0
        self._world_namespaces = world_namespaces
        self._hooks: list[Any] | None = None
        self._ticks_per_sample = self._ticks_left = 0
        self._env: AGVEnv | None = None
        self._episode = 0
        self._layout: Layout | None = None
        self._world: scene.WorldScene | None = None
        self._tracks: dict[topics.AgvNamespace, _AgvTrack] = {}
        self._track: _AgvTrack | None = None
        self._scene_due = 0
        self._world_kind: type | None = None
        self._mjcf_hash: int | None = None
        self._sim_start = 0.0
        self._sources_of: Any = None
        """The world `_telemetry` and `_motion` were taken from."""
        self._telemetry: Callable[[], Telemetry] | None = None
        self._motion: Callable[[], MotionSample] | None = None
        self._camera: CameraView | None = None
        self._pending: list[tuple[Callable[..., None], int, tuple[Any, ...]]] = []
        self._closed = False
        try:
            for name, values in (metadata or {}).items():
                self.write_metadata(name, values)
        except BaseException:
            if self._file is not None:
                self._file.close()
            if self.live is not None:
                self.live.stop()
            raise
        _register(self)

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
        if not self._publishing():
            return
        if self._telemetry is not None:
            telemetry = self._telemetry()
            ns = self._clock.at(telemetry["sim_time"] - self._sim_start)
        else:
            telemetry, ns = None, self._clock.at(event.step * self._grid_step_s)
        self._capture(self._write_step, ns, (event, telemetry, getattr(self._env.world, "last_scan", None)))

    @_writes
    def on_episode_end(self, summary: EpisodeSummary) -> None:
        self._detach_motion()
        self._drain()
        ns = self._clock.last
        if self._track is not None and self._publishing():
            self._track.log_path(self._track.path.message(ns).encode(), log_time=ns)
        self._log_json(topics.EPISODE, {
            "episode": summary.episode,
            "return": float(summary.episode_return),
            "steps": int(summary.steps),
            "success": bool(summary.success),
            "optimal_length": summary.optimal_length,
            "collisions": int(summary.collisions),
            "extra": summary.extra,
        }, ns)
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
                if self._file is None or not self._file.failed:
                    self._drain()
            finally:
                self._pending = []
                if self._file is not None:
                    self._file.close()
                if self.live is not None:
                    self.live.stop()
                _unregister(self)

    # -- extras for loops that have more to say ----------------------------------------------------------------------
    @_writes
    def write_metadata(self, name: str, values: Mapping[str, Any]) -> None:
        if self._file is not None:
            self._file.write_metadata(name, {str(k): v if isinstance(v, str) else json.dumps(v, default=_jsonable)
                                               for k, v in values.items()})

    @_writes
    def on_frame(self, rgb: np.ndarray, quality: int = 85) -> None:
        """A camera frame (H x W x 3 uint8) of the world's camera, JPEG-compressed (0.8 ms at 320x240), for renderers
        to pass on, with the camera's pose and calibration.

        It is stamped with the physical world's simulated time when there is one (a renderer samples frames
        mid-move), else with the time of the last step."""
        if not self._publishing():
            return
        from PIL import Image

        buffer = io.BytesIO()
        frame = np.asarray(rgb, dtype=np.uint8)
        Image.fromarray(frame).save(buffer, format="JPEG", quality=quality)
        world = getattr(self._env, "world", None)
        data = getattr(world, "data", None)
        ns = self._clock.last if data is None else self._clock.at(data.time - self._sim_start)
        if self._camera is None and data is not None:
            self._camera = CameraView(world, world.camera)
        pose = None if self._camera is None else self._camera.transform(ns)
        self._capture(self._write_frame, ns, (buffer.getvalue(), frame.shape[1], frame.shape[0], pose))

    def flush(self) -> None:
        """Close the chunk in progress and hand it to the OS: what is written so far survives a SIGKILL."""
        if not self._closed and self._file is not None:
            self._file.flush()

    def __enter__(self) -> McapRecorder:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- internals ---------------------------------------------------------------------------------------------------
    def _publishing(self) -> bool:
        """Whether messages are wanted at all: always with a file, only while a client watches a live-only run."""
        return self._file is not None or self.live.watched

    def _channel(self, topic: str) -> Any:
        """A Foxglove topic's channel, opened on first use with the schema its topic carries (`topics`)."""
        channel = self._channels.get(topic)
        if channel is None:
            schema = topics.foxglove_schema(topic)
            if schema is None:
                raise KeyError(f"{topic}: a JSON channel must be opened with its schema first")
            channel = self._open(topic, _SCHEMAS[schema], "protobuf")
        return channel

    def _open(self, topic: str, schema: foxglove.Schema, encoding: str) -> Any:
        """A channel that logs ready bytes, kept in `_channels` as its bytes-only `log`: `foxglove.Channel.log`
        first checks in Python whether it was handed a dict to encode, which doubled the cost of logging a ready
        JSON record (1.8 vs 0.9 µs), and a typed channel (`foxglove.channels.FrameTransformChannel`, ...) took
        0.99 µs to log a message that encodes in 0.09 µs and logs as bytes in 0.44 µs."""
        channel = foxglove.Channel(topic, schema=schema, message_encoding=encoding, context=self._context)
        self._channels[topic] = channel.base
        return channel.base

    def _open_json(self, topic: str, name: str, schema: dict[str, Any]) -> None:
        if topic not in self._channels:
            self._open(topic, foxglove.Schema(name=name, encoding="jsonschema", data=topics.schema_bytes(schema)),
                       "json")

    def _log(self, topic: str, message: Any, ns: int) -> None:
        self._channel(topic).log(message.encode(), log_time=ns)

    def _log_json(self, topic: str, record: Mapping[str, Any], ns: int) -> None:
        self._channels[topic].log(_dumps(record), log_time=ns)

    def _namespace(self) -> topics.AgvNamespace:
        return topics.AgvNamespace(world=self._env.world.name) if self._world_namespaces else topics.ROOT

    def _open_channels(self, track: _AgvTrack) -> None:
        """Every channel of the episode exists before its first message, so a live client can subscribe to all of
        them from the start; the step schema follows this run's observation."""
        env, agv = self._env, track.agv
        state_dim = int(env.observation_space.shape[0])
        step = self._channels.get(topics.STEP)
        if step is None:
            self._open_json(topics.STEP, topics.STEP_SCHEMA, topics.step_schema(state_dim,
                                                                                observation_kind(env.config)))
            self._state_dim = state_dim
        elif state_dim != self._state_dim:
            raise ValueError(f"the observation changed from {self._state_dim} to {state_dim} values within one log")
        self._open_json(topics.EPISODE, topics.EPISODE_SCHEMA, topics.EPISODE_JSON_SCHEMA)
        for topic in (topics.MAP, topics.SCENE, agv.tf, agv.pose, agv.path):
            self._channel(topic)
        if self._telemetry is not None:
            self._channel(agv.rays)
            self._open_json(agv.wheels, topics.WHEELS_SCHEMA, topics.WHEELS_JSON_SCHEMA)
            track.log_wheels = self._channels[agv.wheels].log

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
        if new_layout:
            self._world = scene.WorldScene(layout, self._world)
        agv = self._namespace()
        track = self._tracks.get(agv)
        if track is None:
            track = self._tracks[agv] = _AgvTrack(agv, self._channel)
        self._track = track
        if env.world is not self._sources_of:  # the same world object across tasks: inspect its methods once
            self._sources_of = env.world
            self._telemetry, self._motion = telemetry_source(env.world), motion_source(env.world)
        self._camera = None
        self._open_channels(track)
        self._attach_mjcf(ns, new_map)
        if self._telemetry is None:
            x, y = scene.cell_centre(layout.start, layout)
            yaw = 0.0
        else:
            telemetry = self._telemetry()
            self._sim_start = telemetry["sim_time"]
            x, y, yaw = telemetry["x"], telemetry["y"], telemetry["yaw"]
        model = getattr(env.world, "model", None)
        if self._telemetry is None:
            track.rangefinders, track.mounts_of = [], None
        elif model is not track.mounts_of:  # a new map compiles a new model; a new task on it keeps the model
            track.rangefinders, track.mounts_of = sensors.rangefinder_mounts(env.world), model
        track.lidar = None
        track.static = sensors.mount_transforms(agv, track.rangefinders, ns)
        track.path, track.path_due = self._new_path(agv), ns + _PATH_EVERY_NS
        track.path.add(x, y)
        if self._publishing():
            self._write_world(ns)
            stale = self._tracks.values() if new_layout else [track]
            for other in stale:  # paths driven on another map, or in this world's previous episode
                self._log(other.agv.path, (track.path if other is track else self._new_path(other.agv)).message(ns),
                          ns)
            if self._telemetry is None:
                self._log_pose(x, y, yaw, ns)
            else:
                self._write_sample(ns, telemetry)
        if self._telemetry is not None:
            self._attach_motion()

    def _log_static(self, track: _AgvTrack, ns: int) -> None:
        """The AGV's sensor frames, one `FrameTransform` each (a `FrameTransforms` message cost ~8x as much to log,
        which mattered for the moving transform at every sample)."""
        for static in track.static:
            self._log(track.agv.tf, static, ns)

    def _new_path(self, agv: topics.AgvNamespace) -> scene.DrivenPath:
        return scene.DrivenPath(agv, self._layout.cell_size, PATH_SPACING, MAX_PATH_POINTS)

    def _attach_mjcf(self, ns: int, new_map: bool) -> None:
        """The world's MJCF as an attachment, once per map: writing the XML costs ~3 ms on paper-10 (~25 ms on
        paper-30; `MujocoWorld.mjcf_xml`), and a new task on the same map compiles a model that differs only in
        where the AGV starts, which the log's poses say."""
        mjcf = getattr(self._env.world, "mjcf_xml", None)
        if self._file is None or not callable(mjcf) or not new_map:
            return
        xml = mjcf()
        if hash(xml) != self._mjcf_hash:
            self._mjcf_hash = hash(xml)
            self._file.attach(log_time=ns, create_time=ns, name=f"episode-{self._episode}.xml",
                                media_type=topics.MJCF_MEDIA_TYPE, data=xml.encode())

    def _write_world(self, ns: int) -> None:
        """The map, the whole scene (every AGV seen so far gets its box) and the AGV's static sensor frames."""
        self._scene_due = ns + _SCENE_EVERY_NS
        self._log(topics.MAP, self._world.grid(ns), ns)
        self._log(topics.SCENE, self._world.update(list(self._tracks), ns), ns)
        track = self._track
        if track.static:
            self._log_static(track, ns)

    def _attach_motion(self) -> None:
        """Sample the AGV every `_ticks_per_sample` control ticks: the motion period in ticks of the world's
        controller, rounded up as a schedule on its simulated time would be."""
        self._detach_motion()
        controller = getattr(self._env.world, "controller", None)
        hooks = getattr(controller, "tick_hooks", None)
        if self._motion_period and self._motion is not None and isinstance(hooks, list):
            hooks.append(self._on_tick)
            self._hooks = hooks
            tick_s = controller.config.steps_per_tick * controller.model.opt.timestep
            self._ticks_per_sample = self._ticks_left = max(1, math.ceil(self._motion_period / tick_s - 1e-6))

    def _detach_motion(self) -> None:
        if self._hooks is not None:
            self._hooks.remove(self._on_tick)
            self._hooks = None

    def _on_tick(self) -> None:
        """A wheel-controller tick mid-move (50 per simulated second by default): sample the AGV when one is due.
        A countdown rather than a comparison with the simulated time (one MjData attribute read per tick, ~6,200
        ticks per 8 physical episodes); it restarts even when nobody takes this sample (a live view without a
        client), so the ticks in between stay one subtraction each."""
        self._ticks_left -= 1
        if self._ticks_left:
            return
        self._ticks_left = self._ticks_per_sample
        if self._publishing():
            sample = self._motion()
            self._capture(self._write_motion, self._clock.at(sample[0] - self._sim_start), sample)

    # -- captured writes: deferred to the episode's end, or written at once while a live client watches ----------------
    def _capture(self, write: Callable[..., None], ns: int, args: tuple[Any, ...]) -> None:
        if self.live is not None and self.live.watched:
            self._drain()
            write(ns, *args)
            return
        self._pending.append((write, ns, args))
        if len(self._pending) >= MAX_PENDING:
            self._drain()

    def _drain(self) -> None:
        pending, self._pending = self._pending, []
        for write, ns, args in pending:
            write(ns, *args)

    def _write_step(self, ns: int, event: StepEvent, telemetry: Telemetry | None, lidar: Any) -> None:
        if telemetry is None:
            x, y = scene.cell_centre(event.info["cell"], self._layout)
            yaw = scene.ACTION_YAWS[event.action]
        else:
            x, y, yaw = telemetry["x"], telemetry["y"], telemetry["yaw"]
        track = self._track
        if lidar is not None and track.lidar is None:  # the LiDAR's frame goes out before its first scan
            track.lidar = sensors.lidar_mount(x, y, yaw, lidar)
            track.static = [*track.static, *sensors.mount_transforms(track.agv, [track.lidar], ns)]
            self._log_static(track, ns)
        if telemetry is None:
            self._log_pose(x, y, yaw, ns)
        else:
            self._write_sample(ns, telemetry)
        if lidar is not None:
            self._log(track.agv.lidar, sensors.laser_scan(track.agv, lidar, yaw, ns), ns)
        terms = event.terms  # read field by field: dataclasses.asdict deep-copies and costs 6 µs a step
        up, down, left, right = np.asarray(event.next_obs)[2:6].tolist()
        self._log_json(topics.STEP, {
            "episode": event.episode,
            "step": event.step,
            "state": _floats(event.obs),
            "action": int(event.action),
            "q_values": _floats(event.q_values),
            "reward": float(event.reward),
            "terms": {"r1": terms.r1, "r2": terms.r2, "r3": terms.r3, "r4": terms.r4, "rho": terms.rho},
            "epsilon": event.epsilon,
            "tau": event.tau,
            "terminated": bool(event.terminated),
            "truncated": bool(event.truncated),
            "done": bool(event.terminated or event.truncated),
            "cell": list(event.info["cell"]),
            "neighbours": {"up": up, "down": down, "left": left, "right": right},
            "blocked": bool(event.info.get("blocked", False)),
        }, ns)

    def _write_sample(self, ns: int, telemetry: Telemetry) -> None:
        """The physical AGV at a step: pose, wheels, and the rangefinder rays (from each sensor's frame)."""
        self._write_motion(ns, *sample_of(telemetry))
        track = self._track
        if track.rangefinders and "rangefinders" in telemetry:
            self._log(track.agv.rays, sensors.rays(track.agv, track.rangefinders, telemetry["rangefinders"], ns), ns)

    def _write_motion(self, ns: int, sim_time: float, x: float, y: float, yaw: float, left: float, right: float,
                      left_speed: float, right_speed: float) -> None:
        """The physical AGV at one moment (a `MotionSample`): its pose and its wheels."""
        self._log_pose(x, y, yaw, ns)
        self._track.log_wheels(_WHEELS_JSON % (left, right, left_speed, right_speed, sim_time), log_time=ns)

    def _write_frame(self, ns: int, jpeg: bytes, width: int, height: int, pose: FrameTransform | None) -> None:
        if pose is not None:
            self._log(topics.CAMERA_TF, pose, ns)
            self._log(topics.CAMERA_CALIBRATION, calibration(self._camera.fovy, width, height, ns), ns)
        self._log(topics.CAMERA, CompressedImage(timestamp=scene.stamp(ns), frame_id=topics.CAMERA_FRAME, data=jpeg,
                                                 format="jpeg"), ns)

    def _log_pose(self, x: float, y: float, yaw: float, ns: int) -> None:
        """The AGV's pose (with its static sensor frames), the driven path when due, the world when due."""
        track = self._track
        moving, pose = track.poses.encode(x, y, yaw, ns)
        track.log_tf(moving, log_time=ns)
        track.log_pose(pose, log_time=ns)
        track.path.add(x, y)
        if ns >= track.path_due:
            track.path_due = ns + _PATH_EVERY_NS
            track.log_path(track.path.message(ns).encode(), log_time=ns)
        if ns >= self._scene_due or (self.live is not None and self.live.take_new_subscription()):
            self._write_world(ns)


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
    # Registered after foxglove's own shutdown hook (imported above), so it runs first: atexit is last-in first-out.
    for recorder in list(_OPEN):
        with contextlib.suppress(Exception):  # the error that stopped the run has been raised already
            recorder.close()
