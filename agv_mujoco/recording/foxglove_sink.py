"""`FoxgloveSink`: the default recording profile, a run as Foxglove channels, to an MCAP file that Foxglove opens as
it is, to a live Foxglove WebSocket view (`live.LiveServer`), or both.

It publishes through foxglove-sdk, which encodes Foxglove's own schemas natively, into a private `foxglove.Context`,
so two recorders, or any other Foxglove logging in the process, never mix their channels; the MCAP writer and the
live server are that context's sinks.

What makes a log readable from any point: every `/scene` holds the whole world and is re-sent at each episode start
and every `SCENE_EVERY_S` of log time, with the map and the sensors' static frames, so a seek anywhere finds the
shelves, the map, the paths and the frames.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import foxglove
from foxglove.mcap import MCAPCompression, MCAPWriteOptions
from foxglove.messages import (
    CameraCalibration,
    CompressedImage,
    FrameTransform,
    Grid,
    LaserScan,
    PoseInFrame,
    Quaternion,
    SceneUpdate,
)

from agv_mujoco.recording import scene, sensors, topics
from agv_mujoco.recording.camera import CameraPose, intrinsics
from agv_mujoco.recording.live import Address, LiveServer
from agv_mujoco.recording.mcap_file import McapFile
from agv_mujoco.recording.sink import SCENE_EVERY_S, EpisodeStart, Pose2D, Sink, dumps, metadata_values
from agv_mujoco.recording.telemetry import MotionSample, sample_of

_SCENE_EVERY_NS = round(SCENE_EVERY_S * 1e9)

PATH_EVERY_S = 5.0
"""Log seconds between updates of the driven path (20 grid steps, about four physical moves), and one at the
episode end: the path is one growing line, so updating it every step would cost O(steps^2)."""
_PATH_EVERY_NS = round(PATH_EVERY_S * 1e9)

PATH_SPACING = 0.05
"""New driven-path point only once the AGV moved this many cell sizes from the last (`scene.DrivenPath`)."""

MAX_PATH_POINTS = 1000
"""A longer driven path keeps every other point, so one path message stays small however long an episode runs."""

_WRITE_OPTIONS = MCAPWriteOptions(compression=MCAPCompression.Zstd, compression_level=1, compression_threads=0,
                                  disable_seeking=True)
"""zstd on the calling thread: the default spawns a compression thread per core, which competes with the training
loop on a small machine; an episode's chunk is small, so compressing it inline is cheap.  Level 1 rather than the
default 3: compressing 8 physical episodes took 1.7 instead of 3.7 ms of CPU for a file 1.3 % larger (318 vs
314 kB; lz4 0.8 ms but 400 kB).  Without seeking (`mcap_file` says why)."""

_SCHEMAS = {f"foxglove.{message.__name__}": message.get_schema() for message in (
    Grid, SceneUpdate, FrameTransform, PoseInFrame, LaserScan, CompressedImage, CameraCalibration)}
"""The official Foxglove schema (protobuf, as foxglove-sdk's typed channels carry it) of each schema name."""


_WHEELS_JSON = b'{"command":[%.9g,%.9g],"velocity":[%.9g,%.9g],"sim_time":%.9g}'
"""The wheel record (`topics.WHEELS_JSON_SCHEMA`) formatted directly, as it goes out at every motion sample: the
JSON encoder took 4x as long for these five floats (finite always: servo commands, encoder speeds, time), and
`%r`'s shortest round-trip repr still 6x as long as 9 significant digits (3.8 vs 0.6 µs), which is finer than the
encoders resolve and keeps sim_time to 0.1 ms for a day.  `%g` also formats numpy floats, which `%r` does not as
JSON."""


class _AgvTrack:
    """What the sink keeps per AGV namespace: its sensor frames, the path driven this episode, the encoder of its
    poses, and the `log` methods of the channels written at every pose sample, looked up once here rather than
    per message."""

    def __init__(self, agv: topics.AgvNamespace, channel: Callable[[str], Any]) -> None:
        self.agv = agv
        self.poses = scene.PoseMessages(agv)
        self.static: list[FrameTransform] = []
        self.rangefinders: Sequence[sensors.SensorMount] = []
        self.path: scene.DrivenPath | None = None
        self.path_due = 0
        """Log time (ns) from which the next pose sample also re-sends the driven path."""
        self.log_tf, self.log_pose, self.log_path = (channel(topic).log for topic in (agv.tf, agv.pose, agv.path))
        self.log_wheels: Callable[..., None] | None = None
        """The bytes-only `log` of the wheels' JSON channel, set once the channel is opened (physical worlds)."""


class FoxgloveSink(Sink):
    """Foxglove channels, JSON RL records, metadata and attachments (module doc); `path` None is a live view only.

    `overwrite` replaces an existing file (a rerun should)."""

    def __init__(self, path: Path | None, *, overwrite: bool = True, live: Address | None = None) -> None:
        if path is None and live is None:
            raise ValueError("a recorder needs a file, a live address or both")
        self._context = foxglove.Context()
        self._file = None if path is None else McapFile(path, self._context, _WRITE_OPTIONS, overwrite)
        try:
            self.live = None if live is None else LiveServer(live, self._context)
        except BaseException:
            if self._file is not None:
                self._file.close()
            raise
        self._channels: dict[str, Any] = {}
        self._world: scene.WorldScene | None = None
        self._tracks: dict[topics.AgvNamespace, _AgvTrack] = {}
        self._track: _AgvTrack | None = None
        self._scene_due = 0
        self._obstacle_shapes: tuple[Any, Any] | None = None

    @property
    def watched(self) -> bool:
        return self.live is not None and self.live.watched

    def publishing(self) -> bool:
        return self._file is not None or self.live.watched

    @property
    def failed(self) -> bool:
        return self._file is not None and self._file.failed

    def failure(self, exc: BaseException) -> Exception | None:
        return None if self._file is None else self._file.failure(exc)

    def write_metadata(self, name: str, values: Mapping[str, Any]) -> None:
        if self._file is not None:
            self._file.write_metadata(name, metadata_values(values))

    def attach(self, ns: int, name: str, media_type: str, data: bytes) -> None:
        if self._file is not None:
            self._file.attach(log_time=ns, create_time=ns, name=name, media_type=media_type, data=data)

    def open_rl_channels(self, state_dim: int, observation: str) -> None:
        """The step and episode channels with their JSON schemas (the step schema follows the observation)."""
        self._open_json(topics.STEP, topics.STEP_SCHEMA, topics.step_schema(state_dim, observation))
        self._open_json(topics.EPISODE, topics.EPISODE_SCHEMA, topics.EPISODE_JSON_SCHEMA)

    def begin_episode(self, ns: int, start: EpisodeStart) -> None:
        if start.new_layout or self._world is None:
            self._world = scene.WorldScene(start.layout, self._world)
        agv = start.agv
        track = self._tracks.get(agv)
        if track is None:
            track = self._tracks[agv] = _AgvTrack(agv, self._channel)
        self._track = track
        for topic in (topics.MAP, topics.SCENE):
            self._channel(topic)
        physical = start.telemetry is not None
        if physical:
            self._channel(agv.rays)
            self._open_json(agv.wheels, topics.WHEELS_SCHEMA, topics.WHEELS_JSON_SCHEMA)
            track.log_wheels = self._channels[agv.wheels].log
        self._obstacle_shapes = start.obstacles
        if start.obstacles is not None:
            self._channel(topics.OBSTACLES)
        track.rangefinders = start.rangefinders
        track.static = sensors.mount_transforms(agv, start.rangefinders, ns)
        track.path, track.path_due = self._new_path(agv), ns + _PATH_EVERY_NS
        x, y, yaw = start.pose
        track.path.add(x, y)
        if not self.publishing():
            return
        self._write_world(ns)
        stale = self._tracks.values() if start.new_layout else [track]
        for other in stale:  # paths driven on another map, or in this world's previous episode
            path = track.path if other is track else self._new_path(other.agv)
            self._log(other.agv.path, path.message(ns), ns)
        if not physical:
            self.pose(ns, x, y, yaw)
        else:
            self.motion(ns, sample_of(start.telemetry), None)
            if "rangefinders" in start.telemetry:
                self.rays(ns, start.telemetry["rangefinders"])

    def pose(self, ns: int, x: float, y: float, yaw: float) -> None:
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

    def motion(self, ns: int, sample: MotionSample, estimate: Pose2D | None) -> None:
        sim_time, x, y, yaw, left, right, left_speed, right_speed = sample
        self.pose(ns, x, y, yaw)
        self._track.log_wheels(_WHEELS_JSON % (left, right, left_speed, right_speed, sim_time), log_time=ns)

    def rays(self, ns: int, ranges: Sequence[float]) -> None:
        track = self._track
        if track.rangefinders:
            self._log(track.agv.rays, sensors.rays(track.agv, track.rangefinders, ranges, ns), ns)

    def lidar_mount(self, ns: int, mount: sensors.SensorMount) -> None:
        track = self._track
        track.static = [*track.static, *sensors.mount_transforms(track.agv, [mount], ns)]
        self._log_static(track, ns)

    def scan(self, ns: int, scan: Any, yaw: float) -> None:
        self._log(self._track.agv.lidar, sensors.laser_scan(self._track.agv, scan, yaw, ns), ns)

    def obstacles(self, ns: int, xy: Any, yaw: Any) -> None:
        kinds, half = self._obstacle_shapes
        self._log(topics.OBSTACLES, scene.obstacles_update(kinds, half, xy, yaw, ns), ns)

    def step(self, ns: int, record: Mapping[str, Any]) -> None:
        self._channels[topics.STEP].log(dumps(record), log_time=ns)

    def end_episode(self, ns: int, record: Mapping[str, Any]) -> None:
        track = self._track
        if track is not None and self.publishing():
            track.log_path(track.path.message(ns).encode(), log_time=ns)
        self._channels[topics.EPISODE].log(dumps(record), log_time=ns)

    def frame(self, ns: int, jpeg: bytes, width: int, height: int, camera: CameraPose | None) -> None:
        if camera is not None:
            rotation = Quaternion(x=camera.qx, y=camera.qy, z=camera.qz, w=camera.qw)
            self._log(topics.CAMERA_TF, scene.transform(topics.WORLD_FRAME, topics.CAMERA_FRAME, camera.x, camera.y,
                                                        camera.z, rotation, ns), ns)
            k, p = intrinsics(camera.fovy, width, height)
            self._log(topics.CAMERA_CALIBRATION, CameraCalibration(
                timestamp=scene.stamp(ns), frame_id=topics.CAMERA_FRAME, width=width, height=height,
                distortion_model="plumb_bob", D=[0.0] * 5, K=k, R=[1, 0, 0, 0, 1, 0, 0, 0, 1], P=p), ns)
        self._log(topics.CAMERA, CompressedImage(timestamp=scene.stamp(ns), frame_id=topics.CAMERA_FRAME, data=jpeg,
                                                 format="jpeg"), ns)

    def flush(self) -> None:
        if self._file is not None:
            self._file.flush()

    def close(self) -> None:
        try:
            if self._file is not None:
                self._file.close()
        finally:
            if self.live is not None:
                self.live.stop()

    # -- internals ---------------------------------------------------------------------------------------------------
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

    def _log_static(self, track: _AgvTrack, ns: int) -> None:
        """The AGV's sensor frames, one `FrameTransform` each (a `FrameTransforms` message cost ~8x as much to log,
        which mattered for the moving transform at every sample)."""
        for static in track.static:
            self._log(track.agv.tf, static, ns)

    def _new_path(self, agv: topics.AgvNamespace) -> scene.DrivenPath:
        return scene.DrivenPath(agv, self._world.layout.cell_size, PATH_SPACING, MAX_PATH_POINTS)

    def _write_world(self, ns: int) -> None:
        """The map, the whole scene (every AGV seen so far gets its box) and the AGV's static sensor frames."""
        self._scene_due = ns + _SCENE_EVERY_NS
        self._log(topics.MAP, self._world.grid(ns), ns)
        self._log(topics.SCENE, self._world.update(list(self._tracks), ns), ns)
        track = self._track
        if track.static:
            self._log_static(track, ns)
