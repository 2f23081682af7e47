"""`Ros2Sink`: the ``--profile ros2`` recording profile, a run as the topics a Nav2 user expects (docs/how-to/ros2.md).

Per log: ``/map`` (nav_msgs/OccupancyGrid, transient-local), ``/tf_static`` (every static transform so far, as tf2's
static broadcaster sends them, transient-local), ``/tf``, ``/clock`` (the log time, for ``use_sim_time``),
``/markers`` (visualization_msgs/MarkerArray: shelves, start and goal pads, one box per AGV locked to its
``base_link``; transient-local), and the RL records as JSON in std_msgs/String on ``/rl/step`` and ``/rl/episode``
(the Foxglove profile's records, the same keys).  Per AGV (`ros2_messages.Ros2Names`): ``odom`` (nav_msgs/Odometry:
the pose the AGV believes in ``odom`` and the wheel encoders' body twist), ``ground_truth`` (the true pose in
``map``), ``cmd_vel`` (geometry_msgs/Twist: the wheel commands as a body twist), ``plan`` (nav_msgs/Path: a shortest
path from start to goal), ``scan`` (the LiDAR, when the observation has one) and ``range/front|left|back|right``
(each rangefinder as a one-beam LaserScan from its own frame).  The camera, when a renderer passes frames:
``/camera/image/compressed`` and ``/camera/camera_info`` in frame ``camera_optical``.

As in the Foxglove profile the map, the markers and the static transforms are re-sent at every episode start and
every `SCENE_EVERY_S` of log time, so a player that seeks finds them.  A re-send is the message first sent, the
same bytes: a latched topic's message as its publisher sent it (Nav2's map server stamps the map once, when it
loads it; tf2 ignores the stamps of static transforms), serialised once instead of at every re-send; likewise the
plan of a task that the next episode repeats.
"""

from __future__ import annotations

import bisect
import collections
import math
import operator
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from agv_mujoco.maps.layout import Cell, Layout
from agv_mujoco.recording import scene, topics
from agv_mujoco.recording.camera import CameraPose, intrinsics
from agv_mujoco.recording.ros2_log import CLOCK, LATCHED, RELIABLE, SENSOR, TF, PackedMessage, Ros2Log, encoder
from agv_mujoco.recording.ros2_messages import (
    CAMERA_FRAME,
    CAMERA_IMAGE,
    CAMERA_INFO,
    CAMERA_INFO_MSG,
    CLOCK_MSG,
    COMPRESSED_IMAGE,
    EPISODE,
    LASER_SCAN,
    MAP,
    MAP_FRAME,
    MARKER_ARRAY,
    MARKERS,
    OCCUPANCY_GRID,
    ODOMETRY,
    PATH,
    STEP,
    STRING,
    TF_MESSAGE,
    TF_STATIC,
    TWIST,
    Messages,
    RangeMessages,
    Ros2Names,
    plan_messages,
    pose_messages,
    range_messages,
)
from agv_mujoco.recording.ros2_messages import CLOCK as CLOCK_TOPIC
from agv_mujoco.recording.ros2_messages import TF as TF_TOPIC
from agv_mujoco.recording.sensors import SensorMount
from agv_mujoco.recording.sink import SCENE_EVERY_S, EpisodeStart, Pose2D, Sink, dumps, metadata_values
from agv_mujoco.recording.telemetry import SAMPLE_WIDTH, MotionSample, sample_of
from agv_mujoco.worlds.dynamic.geometry import KIND_NAMES, PERSON

_SCENE_EVERY_NS = round(SCENE_EVERY_S * 1e9)
_UNKNOWN_POSE = [math.nan] * 3
MAX_SAMPLES = 4096
"""Pose samples held before they are written even mid-episode (about 7 minutes of simulated driving at 10 Hz)."""

OBSTACLES = topics.OBSTACLES
"""visualization_msgs/MarkerArray of the moving obstacles (people, forklifts), with every pose sample."""

SHELF_RGBA, GOAL_RGBA, START_RGBA = (0.55, 0.4, 0.25, 1.0), (0.1, 0.8, 0.2, 0.6), (0.2, 0.4, 0.9, 0.6)
AGV_RGBA = {"": (0.95, 0.6, 0.1, 1.0), "mujoco": (0.95, 0.6, 0.1, 1.0), "grid": (0.6, 0.3, 0.9, 0.7)}
"""The Foxglove profile's colours (`scene`), so both profiles look alike."""


def pad_cells(layout: Layout) -> dict[str, Cell]:
    """The task's pad markers by namespace, each at its cell: the goal's and the start's."""
    return {"goal": layout.goal, "start": layout.start}


def world_markers(m: Messages, layout: Layout, ns: int, agvs: Sequence[tuple[Ros2Names, tuple]],
                  pads: bool = True) -> list[Any]:
    """Shelves (one CUBE_LIST one cell high), the task's start and goal pads (`pads`), and a box per AGV locked to
    its base_link.  Moving obstacles (people, forklifts) belong here too, each namespace its own, so a player that
    shows this topic shows the whole world."""
    s = layout.cell_size
    kinds = m.t["visualization_msgs/msg/Marker"]
    shelves = [(*layout.centre((int(r), int(c))), s / 2) for r, c in zip(*layout.obstacles.nonzero(), strict=True)]
    out = [m.marker(ns, MAP_FRAME, "shelves", 0, kinds.CUBE_LIST, m.pose(0.0, 0.0, 0.0), (s, s, s), SHELF_RGBA,
                    shelves)]
    if pads:
        out += [m.marker(ns, MAP_FRAME, name, 0, kinds.CUBE, m.pose(*layout.centre(cell), 0.0, 0.01 * s),
                         (0.8 * s, 0.8 * s, 0.02 * s), rgba)
                for (name, cell), rgba in zip(pad_cells(layout).items(), (GOAL_RGBA, START_RGBA), strict=True)]
    for i, (names, rgba) in enumerate(agvs):
        out.append(m.marker(ns, names.base_frame, "agv", i, kinds.CUBE, m.pose(0.0, 0.0, 0.0, 0.15 * s),
                            (0.6 * s, 0.45 * s, 0.3 * s), rgba, frame_locked=True))
    return out


def _call_each(calls: Sequence[Callable[[bytes, int], None]], messages: Sequence[bytes], times: Sequence[int]) -> None:
    """``calls[i](messages[i], times[i])`` for every i in order, with no Python step per call (itertools' consume
    recipe): ~6,500 channel writes per 8 physical episodes, whose Python loop, slicing each message out of the rows,
    cost ~40 % as much as the writes themselves (8 episodes' samples written alone: 7.4-7.8 ms against 9.0-9.9)."""
    collections.deque(map(operator.call, calls, messages, times), maxlen=0)


def body_twist(left: Any, right: Any, wheels: tuple[float, float]) -> tuple[Any, Any]:
    """Wheel speeds (rad/s) of a differential drive as its body twist (v m/s, w rad/s); numbers or arrays."""
    radius, track = wheels
    return radius * (left + right) / 2, radius * (right - left) / track


class _Agv:
    """What the sink keeps per AGV: its names, its pose and rangefinder messages, its wheel geometry."""

    def __init__(self, names: Ros2Names, rgba: tuple) -> None:
        self.names, self.rgba = names, rgba
        self.poses = pose_messages(names)
        self.rangefinders: _Rangefinders | None = None
        self.ranges_of: tuple[Any, ...] = ()
        """The rangefinders and their range that `rangefinders` were built for."""
        self.wheels: tuple[float, float] | None = None


class _Rangefinders:
    """An AGV's rangefinders: their opened topics, in the order of the world's readings, their messages, and the
    write of one step's scans, packed together (`RangeMessages`)."""

    def __init__(self, log: Ros2Log, topics_: Sequence[str], messages: RangeMessages) -> None:
        self.opened = [log.opened(topic) for topic in topics_]
        self.messages = messages
        cuts = messages.cuts
        self._parts = [(opened.log, start, end) for opened, start, end in zip(self.opened, cuts, cuts[1:],
                                                                              strict=False)]

    def write(self, data: bytes, ns: int) -> None:
        """The scans of one step (`RangeMessages.set`), each to its topic."""
        for log, start, end in self._parts:
            log(data[start:end], ns)


class _Held:
    """The sink's messages while pose samples wait (`Ros2Sink._write_samples`), each kept in its place among them
    (an int: the number of samples held up to that place), so the file stays in log time order."""

    def __init__(self, log: Ros2Log) -> None:
        self.log = log
        self.entries: list[int | tuple[Callable[..., None], bytes, int]] = []
        """Sample counts, and messages as (their channel's log, CDR, log time), counted as they are held."""

    def write(self, topic: str, ns: int, message: Any) -> None:
        self.write_cdr(topic, ns, self.log.encode(topic, message))

    def write_cdr(self, topic: str, ns: int, data: bytes) -> None:
        opened = self.log.opened(topic)
        opened.count += 1
        self.entries.append((opened.log, data, ns))


class Ros2Sink(Sink):
    """ROS 2 topics of a run (module doc), written to `path` by a `Ros2Log`."""

    wants_estimate = True

    def __init__(self, path: Path, overwrite: bool = True) -> None:
        self.log = Ros2Log(path, overwrite)
        self.m = Messages()
        self._layout: Layout | None = None
        self._agvs: dict[topics.AgvNamespace, _Agv] = {}
        self._agv: _Agv | None = None
        self._static: dict[str, tuple[Any, Any]] = {}
        """child frame -> (where it is, its static transform): /tf_static always carries all of them (a latched
        topic keeps one)."""
        self._static_cdr: bytes | None = None
        self._map_cdr: tuple[Any, bytes] | None = None
        """(what the map depends on, its OccupancyGrid's CDR)."""
        self._markers_cdr: bytes | None = None
        self._markers_template: tuple[Any, PackedMessage, dict[int, str], int] | None = None
        """(the map and the AGVs it was made for, the markers' packed message, pad marker -> its name, markers)."""
        self._plan_cdr: tuple[Layout, bytes] | None = None
        """(the task, a shortest path's CDR): the plan of a task stays the plan of the same task."""
        self._world_due = 0
        self._obstacle_shapes: tuple[Any, Any] | None = None
        self._stamps: list[int] = []
        """Log times of the pose samples of the current AGV not written yet (`_write_samples` writes them)."""
        self._samples: list[float] = []
        """Those samples, flat (`Sink.motions`)."""
        self._estimates: list[float] = []
        """Their estimates, flat, NaN where a sample came without one (`_estimated` says which); both empty while
        none of them came with one (a world without odometry)."""
        self._estimated: list[bool] = []
        self._out: Ros2Log | _Held = self.log
        """Where the sink's messages go: the log, or while samples wait, the queue that keeps their places."""
        for name, msgtype, qos in ((MAP, OCCUPANCY_GRID, LATCHED), (TF_STATIC, TF_MESSAGE, LATCHED),
                                   (TF_TOPIC, TF_MESSAGE, TF), (CLOCK_TOPIC, CLOCK_MSG, CLOCK),
                                   (MARKERS, MARKER_ARRAY, LATCHED)):
            self.log.topic(name, msgtype, qos)

    @property
    def failed(self) -> bool:
        return self.log.failed

    def failure(self, exc: BaseException) -> Exception | None:
        return self.log.failure(exc)

    def write_metadata(self, name: str, values: Mapping[str, Any]) -> None:
        self.log.metadata(name, metadata_values(values))

    def attach(self, ns: int, name: str, media_type: str, data: bytes) -> None:
        self.log.attach(ns, name, media_type, data)

    def open_rl_channels(self, state_dim: int, observation: str) -> None:
        for name in (STEP, EPISODE):
            self.log.topic(name, STRING, RELIABLE)
        self.write_metadata("rl_schemas", {STEP: topics.step_schema(state_dim, observation),
                                           EPISODE: topics.EPISODE_JSON_SCHEMA})

    def begin_episode(self, ns: int, start: EpisodeStart) -> None:
        self._write_samples()  # the last AGV's, before the world is re-sent and the AGV changes
        layout = self._layout = start.layout
        if start.new_layout:
            self._markers_cdr = None
        agv = self._agvs.get(start.agv)
        if agv is None:
            names = Ros2Names(start.agv.world)
            agv = self._agvs[start.agv] = _Agv(names, AGV_RGBA.get(start.agv.world, AGV_RGBA[""]))
            self._markers_cdr = None  # one more AGV box
            for topic, msgtype, qos in ((names.odom, ODOMETRY, RELIABLE), (names.ground_truth, ODOMETRY, RELIABLE),
                                        (names.plan, PATH, RELIABLE)):
                self.log.topic(topic, msgtype, qos)
        self._agv = agv
        agv.wheels = start.wheels
        names = agv.names
        self._static_transform(ns, MAP_FRAME, names.odom_frame, 0.0, 0.0, 0.0, 0.0)
        range_max = start.rangefinder_range or math.inf
        for mount in start.rangefinders:
            self._mount(ns, mount)
        if agv.ranges_of != (*start.rangefinders, range_max):
            agv.ranges_of, agv.rangefinders = (*start.rangefinders, range_max), None
            range_topics = [names.range(mount.name.removeprefix("range_")) for mount in start.rangefinders]
            for topic in range_topics:
                self.log.topic(topic, LASER_SCAN, SENSOR)
            if range_topics:
                agv.rangefinders = _Rangefinders(self.log, range_topics, range_messages(
                    tuple(names.sensor_frame(mount.name) for mount in start.rangefinders), range_max))
        if start.wheels is not None:
            self.log.topic(names.cmd_vel, TWIST, RELIABLE)
        self._obstacle_shapes = start.obstacles
        if start.obstacles is not None:
            self.log.topic(OBSTACLES, MARKER_ARRAY, RELIABLE)
        map_key = (layout.cell_size, layout.obstacles.shape, layout.obstacles.tobytes())
        if self._map_cdr is None or self._map_cdr[0] != map_key:
            self._map_cdr = (map_key, encoder(OCCUPANCY_GRID)(self.m.occupancy_grid(layout, ns)))
        self._write_world(ns)
        if self._plan_cdr is None or self._plan_cdr[0] != layout:
            self._plan_cdr = (layout, plan_messages().cdr(ns, scene.shortest_path_points(layout)))
        self._out.write_cdr(names.plan, ns, self._plan_cdr[1])
        if start.telemetry is None:
            self.pose(ns, *start.pose)
        else:
            self.motion(ns, sample_of(start.telemetry), start.estimate)
            if "rangefinders" in start.telemetry:
                self.rays(ns, start.telemetry["rangefinders"])

    def pose(self, ns: int, x: float, y: float, yaw: float) -> None:
        """A pose from the step's cell: a world without telemetry (the grid), whose AGV has no wheels
        (`EpisodeStart.wheels` None), so `_write_samples` marks its twist unmeasured and sends no wheel command."""
        self.motion(ns, (0.0, x, y, yaw, 0.0, 0.0, 0.0, 0.0), None)

    def motion(self, ns: int, sample: MotionSample, estimate: Pose2D | None) -> None:
        self.motions((ns,), sample, estimate)

    def motions(self, ns: Sequence[int], samples: Sequence[float], estimates: Sequence[float] | None) -> None:
        """Keep pose samples as they came, and from the first one on, every other message in its place among them
        (`_write_samples` writes them)."""
        if not self._stamps:
            self._out = _Held(self.log)
        if estimates is not None or self._estimated:
            if not self._estimated:  # the first estimate of these samples: those before it had none
                self._estimates += _UNKNOWN_POSE * len(self._stamps)
                self._estimated += [False] * len(self._stamps)
            self._estimates += _UNKNOWN_POSE * len(ns) if estimates is None else estimates
            self._estimated += [estimates is not None] * len(ns)
        self._stamps += ns
        self._samples += samples
        self._out.entries.append(len(self._stamps))
        if len(self._stamps) >= MAX_SAMPLES:
            self._write_samples()

    def rays(self, ns: int, ranges: Sequence[float]) -> None:
        rangefinders = self._agv.rangefinders
        if rangefinders is None:  # a world with readings but no model to place them (tests' stand-ins)
            return
        data = rangefinders.messages.set(ns, ranges)
        for opened in rangefinders.opened:
            opened.count += 1
        out = self._out
        if out is self.log:
            rangefinders.write(data, ns)
        else:
            out.entries.append((rangefinders.write, data, ns))

    def lidar_mount(self, ns: int, mount: SensorMount) -> None:
        self._mount(ns, mount)
        self.log.topic(self._agv.names.scan, LASER_SCAN, SENSOR)
        self._write_static(ns)

    def scan(self, ns: int, scan: Any, yaw: float) -> None:
        """Bearings are the world angles less the AGV's published yaw, evenly spaced; a beam that reached the
        range without a hit is +inf (REP-117)."""
        names = self._agv.names
        angles = np.asarray(scan.angles, dtype=float)
        ranges = np.asarray(scan.ranges, dtype=float)
        increment = float((angles[-1] - angles[0]) / (len(angles) - 1)) if len(angles) > 1 else 0.0
        shown = np.where(ranges >= scan.max_range, math.inf, ranges)
        self._out.write(names.scan, ns, self.m.laser_scan(ns, names.sensor_frame(topics.LIDAR),
                                                         float(angles[0] - yaw), increment, shown, scan.max_range))

    def obstacles(self, ns: int, xy: Any, yaw: Any) -> None:
        """People as cylinders, forklifts as boxes, in `map`, one marker each (namespaces person, forklift)."""
        if self._obstacle_shapes is None:
            return
        m, (kinds, half) = self.m, self._obstacle_shapes
        marker = m.t["visualization_msgs/msg/Marker"]
        markers = []
        for i, (kind, (hx, hy), (x, y), heading) in enumerate(zip(kinds, half, xy, yaw, strict=True)):
            person = int(kind) == PERSON
            height = scene.OBSTACLE_HEIGHTS[int(kind)]
            markers.append(m.marker(ns, MAP_FRAME, KIND_NAMES[int(kind)], i,
                                    marker.CYLINDER if person else marker.CUBE,
                                    m.pose(float(x), float(y), float(heading), height / 2),
                                    (2 * float(hx), 2 * float(hy), height), scene.OBSTACLE_RGBA[int(kind)]))
        self._out.write(OBSTACLES, ns, m.marker_array(markers))

    def step(self, ns: int, record: Mapping[str, Any]) -> None:
        self._out.write(STEP, ns, self.m.string(dumps(record).decode()))

    def end_episode(self, ns: int, record: Mapping[str, Any]) -> None:
        self._out.write(EPISODE, ns, self.m.string(dumps(record).decode()))

    def frame(self, ns: int, jpeg: bytes, width: int, height: int, camera: CameraPose | None) -> None:
        if not self.log.has(CAMERA_IMAGE):
            self.log.topic(CAMERA_IMAGE, COMPRESSED_IMAGE, SENSOR)
            self.log.topic(CAMERA_INFO, CAMERA_INFO_MSG, SENSOR)
        if camera is not None:
            rotation = self.m.t["geometry_msgs/msg/Quaternion"](x=camera.qx, y=camera.qy, z=camera.qz, w=camera.qw)
            self._out.write(TF_TOPIC, ns, self.m.tf([self.m.transform(ns, MAP_FRAME, CAMERA_FRAME, camera.x,
                                                                      camera.y, camera.z, rotation)]))
            k, p = intrinsics(camera.fovy, width, height)
            self._out.write(CAMERA_INFO, ns, self.m.camera_info(ns, width, height, k, p))
        self._out.write(CAMERA_IMAGE, ns, self.m.compressed_image(ns, jpeg))

    def flush(self) -> None:
        self._write_samples()
        self.log.flush()

    def close(self) -> None:
        try:
            if not self.log.failed:
                self._write_samples()
        finally:
            self.log.close()

    # -- internals ---------------------------------------------------------------------------------------------------
    def _mount(self, ns: int, mount: SensorMount) -> None:
        names = self._agv.names
        self._static_transform(ns, names.base_frame, names.sensor_frame(mount.name), mount.x, mount.y, mount.z,
                               mount.bearing)

    def _static_transform(self, ns: int, parent: str, child: str, x: float, y: float, z: float, yaw: float) -> None:
        """`child`'s place on `parent`, kept as first stamped until it moves (a new world's sensors)."""
        place = (parent, x, y, z, yaw)
        if child in self._static and self._static[child][0] == place:
            return
        self._static[child] = (place, self.m.transform(ns, parent, child, x, y, z, self.m.yaw(yaw)))
        self._static_cdr = None

    def _write_samples(self) -> None:
        """The held pose samples of the current AGV and the messages held among them, in the order they came (log
        time).  Per sample: odom -> base_link on /tf (what the AGV believes), its odometry, its ground truth, the
        clock, the world when its re-send is due, its wheel command.  Serialised together (`PoseMessages.rows`),
        the samples cost a fraction of what serialising each did."""
        stamps, held = self._stamps, self._out
        if not stamps:
            return
        values = np.array(self._samples).reshape(-1, SAMPLE_WIDTH)  # (sim time, x, y, yaw, commands, encoders)
        truth, estimated = values[:, 1:4], self._estimated
        believed = truth if not estimated else np.array(self._estimates).reshape(-1, 3)
        if estimated and not all(estimated):
            believed = np.where(np.array(estimated)[:, None], believed, truth)
        self._stamps, self._samples, self._estimates, self._estimated, self._out = [], [], [], [], self.log
        agv, log = self._agv, self.log
        names, wheels = agv.names, agv.wheels
        twist = command = None
        if wheels is not None:  # commands and encoders at once: columns (command, encoders) of v and of w
            v, w = body_twist(values[:, 4::2], values[:, 5::2], wheels)
            command, twist = (v[:, 0], w[:, 0]), (v[:, 1], w[:, 1])
        kinds = agv.poses.rows(stamps, believed, truth, twist, command)
        width = len(kinds)
        sample_topics = (TF_TOPIC, names.odom, names.ground_truth, CLOCK_TOPIC, names.cmd_vel)[:width]
        opened = [log.opened(topic) for topic in sample_topics]
        world_at = sample_topics.index(CLOCK_TOPIC) + 1  # a due re-send of the world goes after a sample's clock
        messages: list[bytes] = [b""] * (width * len(stamps))
        times = [0] * len(messages)
        for k, data in enumerate(kinds):  # sample after sample, each one's messages in the order of `kinds`
            messages[k::width] = data
            times[k::width] = stamps
        calls = [topic.log for topic in opened] * len(stamps)
        written = checked = 0  # messages written so far, samples checked for a due re-send of the world

        def write_through(samples: int) -> None:
            """The messages of every sample up to `samples`, with the world after the clock of each sample at which
            its re-send is due (found by bisection: an AGV's sample stamps rise)."""
            nonlocal written, checked
            while (due := bisect.bisect_left(stamps, self._world_due, checked, samples)) < samples:
                cut = due * width + world_at
                _call_each(calls[written:cut], messages[written:cut], times[written:cut])
                self._write_world(stamps[due])
                written, checked = cut, due + 1
            end = samples * width
            _call_each(calls[written:end], messages[written:end], times[written:end])
            written, checked = end, samples

        before = 0
        for entry in held.entries:
            if entry.__class__ is int:  # the samples so far go before what is held next
                before = entry
                continue
            write_through(before)
            write, data, ns = entry
            write(data, ns)
        write_through(len(stamps))
        for topic in opened:
            topic.count += len(stamps)

    def _world_markers_cdr(self, ns: int) -> bytes:
        """The world's markers (`world_markers`) for this task, stamped `ns`: rosbags' bytes of them are made once per
        map and set of AGVs (`PackedMessage`) and each task packs in its pads and stamps, where serialising the
        shelves' cube list anew for every task cost ~0.4 ms."""
        key = (self._map_cdr[0], tuple(self._agvs))
        if self._markers_template is None or self._markers_template[0] != key:
            agvs = [(agv.names, agv.rgba) for agv in self._agvs.values()]
            message = self.m.marker_array(world_markers(self.m, self._layout, 0, agvs))
            pads = {i: marker.ns for i, marker in enumerate(message.markers) if marker.ns in pad_cells(self._layout)}
            fields = []
            for i in range(len(message.markers)):
                fields += [f"markers.{i}.header.stamp.sec", f"markers.{i}.header.stamp.nanosec"]
                fields += [f"markers.{i}.pose.position.x", f"markers.{i}.pose.position.y"] if i in pads else []
            self._markers_template = (key, PackedMessage(message, MARKER_ARRAY, fields), pads, len(message.markers))
        _, packed, pads, count = self._markers_template
        stamp = divmod(ns, 1_000_000_000)
        layout = self._layout
        cells = pad_cells(layout)
        values: list[float | int] = []
        for i in range(count):
            values += stamp
            if i in pads:
                values += layout.centre(cells[pads[i]])
        return packed(*values)

    def _write_static(self, ns: int) -> None:
        if self._static_cdr is None:
            self._static_cdr = encoder(TF_MESSAGE)(self.m.tf([transform for _, transform in self._static.values()]))
        self._out.write_cdr(TF_STATIC, ns, self._static_cdr)

    def _write_world(self, ns: int) -> None:
        """The map, the markers and every static transform (module doc: each serialised once)."""
        self._world_due = ns + _SCENE_EVERY_NS
        self._out.write_cdr(MAP, ns, self._map_cdr[1])
        if self._markers_cdr is None:
            self._markers_cdr = self._world_markers_cdr(ns)
        self._out.write_cdr(MARKERS, ns, self._markers_cdr)
        self._write_static(ns)
