"""ROS 2 messages of a run: names (topics and REP-105 frames per AGV) and builders, as rosbags typestore objects.

Frames follow REP-105: one ``map`` frame for the whole log (the world frame: x with the column, y against the row,
the map's lower-left corner at the origin), and per AGV ``odom`` -> ``base_link``.  An AGV's ``odom`` frame is
where its odometry starts each episode: at its true start pose in the map, so ``map`` -> ``odom`` is the identity
(static), and ``odom`` -> ``base_link`` carries the pose the AGV believes (its odometry estimate when odometry is
on, the true pose otherwise).  Corrections from floor codes or map ranging correct that estimate itself, so they
show in ``odom`` -> ``base_link``.  The true pose is also on ``ground_truth`` (``map`` -> ``base_link``, not in
the tf tree, so it never fights the estimate).  Sensor frames hang off ``base_link``.

A single-AGV log uses the root namespace (``/scan``, frames ``odom``, ``base_link``); a transfer log puts each
world under its own (``/grid/scan``, ``grid/base_link``); a fleet numbers its AGVs (``/agv3/scan``,
``agv3/base_link``).  ``/map``, ``/tf``, ``/tf_static``, ``/clock``, ``/markers`` and the RL records are shared.
"""

from __future__ import annotations

import functools
import math
import struct
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np

from agv_mujoco.maps.formats.nav2 import occupancy_values
from agv_mujoco.maps.layout import Layout
from agv_mujoco.recording.ros2_log import PackedMessage, PackedRows, typestore

MAP_FRAME = "map"
MAP, TF, TF_STATIC, CLOCK, MARKERS = "/map", "/tf", "/tf_static", "/clock", "/markers"
STEP, EPISODE = "/rl/step", "/rl/episode"
CAMERA_IMAGE, CAMERA_INFO, CAMERA_FRAME = "/camera/image/compressed", "/camera/camera_info", "camera_optical"

OCCUPANCY_GRID = "nav_msgs/msg/OccupancyGrid"
TF_MESSAGE = "tf2_msgs/msg/TFMessage"
LASER_SCAN = "sensor_msgs/msg/LaserScan"
ODOMETRY = "nav_msgs/msg/Odometry"
PATH = "nav_msgs/msg/Path"
TWIST = "geometry_msgs/msg/Twist"
CLOCK_MSG = "rosgraph_msgs/msg/Clock"
MARKER_ARRAY = "visualization_msgs/msg/MarkerArray"
STRING = "std_msgs/msg/String"
COMPRESSED_IMAGE = "sensor_msgs/msg/CompressedImage"
CAMERA_INFO_MSG = "sensor_msgs/msg/CameraInfo"

UNKNOWN_COVARIANCE = np.zeros(36)
UNKNOWN_COVARIANCE[0] = -1.0
"""REP-145's "this part of the message is not measured": a covariance whose first element is -1."""
ZERO_COVARIANCE = np.zeros(36)


@dataclass(frozen=True)
class Ros2Names:
    """Topic and frame names of one AGV (module doc); `namespace` "" for a single AGV, "grid"/"mujoco" in a
    transfer log, "agv3" in a fleet."""

    namespace: str = ""

    def _frame(self, name: str) -> str:
        return f"{self.namespace}/{name}" if self.namespace else name

    def topic(self, name: str) -> str:
        return f"/{self.namespace}/{name}" if self.namespace else f"/{name}"

    @cached_property
    def odom_frame(self) -> str:
        return self._frame("odom")

    @cached_property
    def base_frame(self) -> str:
        return self._frame("base_link")

    def sensor_frame(self, sensor: str) -> str:
        return self._frame(sensor)

    @cached_property
    def scan(self) -> str:
        return self.topic("scan")

    @cached_property
    def odom(self) -> str:
        return self.topic("odom")

    @cached_property
    def ground_truth(self) -> str:
        return self.topic("ground_truth")

    @cached_property
    def cmd_vel(self) -> str:
        return self.topic("cmd_vel")

    @cached_property
    def plan(self) -> str:
        return self.topic("plan")

    def range(self, sensor: str) -> str:
        """One rangefinder's readings (``/range/front``, ...)."""
        return self.topic(f"range/{sensor}")


class Messages:
    """Builders of the messages the profile writes, on one typestore's classes."""

    def __init__(self) -> None:
        types = typestore().types
        self.t = types
        self._time = types["builtin_interfaces/msg/Time"]
        self._header = types["std_msgs/msg/Header"]
        self._vector, self._point = types["geometry_msgs/msg/Vector3"], types["geometry_msgs/msg/Point"]
        self._quaternion, self._pose = types["geometry_msgs/msg/Quaternion"], types["geometry_msgs/msg/Pose"]
        self._twist = types["geometry_msgs/msg/Twist"]
        self._transform = types["geometry_msgs/msg/Transform"]
        self._stamped = types["geometry_msgs/msg/TransformStamped"]
        self._tf = types[TF_MESSAGE]
        self._odometry = types[ODOMETRY]
        self._pose_cov = types["geometry_msgs/msg/PoseWithCovariance"]
        self._twist_cov = types["geometry_msgs/msg/TwistWithCovariance"]
        self._marker, self._markers = types["visualization_msgs/msg/Marker"], types[MARKER_ARRAY]
        self._colour = types["std_msgs/msg/ColorRGBA"]
        self._duration = types["builtin_interfaces/msg/Duration"]

    # -- basics ------------------------------------------------------------------------------------------------------
    def header(self, ns: int, frame: str) -> Any:
        sec, nanosec = divmod(ns, 1_000_000_000)
        return self._header(stamp=self._time(sec=sec, nanosec=nanosec), frame_id=frame)

    def yaw(self, yaw: float) -> Any:
        return self._quaternion(x=0.0, y=0.0, z=math.sin(yaw / 2), w=math.cos(yaw / 2))

    def pose(self, x: float, y: float, yaw: float, z: float = 0.0) -> Any:
        return self._pose(position=self._point(x=x, y=y, z=z), orientation=self.yaw(yaw))

    def transform(self, ns: int, parent: str, child: str, x: float, y: float, z: float, rotation: Any) -> Any:
        return self._stamped(header=self.header(ns, parent), child_frame_id=child, transform=self._transform(
            translation=self._vector(x=x, y=y, z=z), rotation=rotation))

    def tf(self, transforms: Sequence[Any]) -> Any:
        return self._tf(transforms=list(transforms))

    def twist(self, v: float, w: float) -> Any:
        return self._twist(linear=self._vector(x=v, y=0.0, z=0.0), angular=self._vector(x=0.0, y=0.0, z=w))

    def odometry(self, ns: int, frame: str, child: str, pose: tuple[float, float, float],
                 twist: tuple[float, float] | None) -> Any:
        """`pose` in `frame`, the body `twist` (v, w) in `child` (None: not measured, REP-145's -1 covariance).
        Each covariance is an array of its own: a `PackedMessage` finds a field by changing it alone."""
        v, w = (0.0, 0.0) if twist is None else twist
        return self._odometry(
            header=self.header(ns, frame), child_frame_id=child,
            pose=self._pose_cov(pose=self.pose(*pose), covariance=ZERO_COVARIANCE.copy()),
            twist=self._twist_cov(twist=self.twist(v, w),
                                  covariance=(UNKNOWN_COVARIANCE if twist is None else ZERO_COVARIANCE).copy()))

    def clock(self, ns: int) -> Any:
        sec, nanosec = divmod(ns, 1_000_000_000)
        return self.t[CLOCK_MSG](clock=self._time(sec=sec, nanosec=nanosec))

    def string(self, text: str) -> Any:
        return self.t[STRING](data=text)

    # -- the world ---------------------------------------------------------------------------------------------------
    def occupancy_grid(self, layout: Layout, ns: int) -> Any:
        """The map as Nav2 serves it: 100 obstacle, 0 free (the Nav2 export's conversion), bottom row first."""
        t = self.t
        data = np.flipud(occupancy_values(layout.obstacles)).ravel()
        info = t["nav_msgs/msg/MapMetaData"](
            map_load_time=self.header(ns, "").stamp, resolution=float(layout.cell_size), width=layout.cols,
            height=layout.rows, origin=self.pose(0.0, 0.0, 0.0))
        return t[OCCUPANCY_GRID](header=self.header(ns, MAP_FRAME), info=info, data=data)

    def path(self, ns: int, points: Iterable[tuple[float, float]]) -> Any:
        """A plan through `points` in `map`, every pose stamped as the path (the recorder packs its plans:
        `PlanMessages`)."""
        stamped = self.t["geometry_msgs/msg/PoseStamped"]
        return self.t[PATH](header=self.header(ns, MAP_FRAME), poses=[
            stamped(header=self.header(ns, MAP_FRAME), pose=self.pose(x, y, 0.0)) for x, y in points])

    def colour(self, rgba: tuple[float, float, float, float]) -> Any:
        r, g, b, a = rgba
        return self._colour(r=r, g=g, b=b, a=a)

    def marker(self, ns: int, frame: str, namespace: str, marker_id: int, kind: int, pose: Any,
               scale: tuple[float, float, float], rgba: tuple[float, float, float, float],
               points: Sequence[tuple[float, float, float]] = (), frame_locked: bool = False, text: str = "") -> Any:
        """One visualization_msgs/Marker (ADD, no lifetime: it stays until replaced)."""
        m = self._marker
        return m(header=self.header(ns, frame), ns=namespace, id=marker_id, type=kind, action=m.ADD, pose=pose,
                 scale=self._vector(x=scale[0], y=scale[1], z=scale[2]), color=self.colour(rgba),
                 lifetime=self._duration(sec=0, nanosec=0), frame_locked=frame_locked,
                 points=[self._point(x=x, y=y, z=z) for x, y, z in points], colors=[], texture_resource="",
                 texture=self.t["sensor_msgs/msg/CompressedImage"](header=self.header(0, ""), format="",
                                                                   data=np.zeros(0, dtype=np.uint8)),
                 uv_coordinates=[], text=text, mesh_resource="",
                 mesh_file=self.t["visualization_msgs/msg/MeshFile"](filename="", data=np.zeros(0, dtype=np.uint8)),
                 mesh_use_embedded_materials=False)

    def marker_array(self, markers: Sequence[Any]) -> Any:
        return self._markers(markers=list(markers))

    def laser_scan(self, ns: int, frame: str, start: float, increment: float, ranges: Sequence[float],
                   range_max: float, range_min: float = 0.0) -> Any:
        values = np.asarray(ranges, dtype=np.float32)
        return self.t[LASER_SCAN](
            header=self.header(ns, frame), angle_min=float(start),
            angle_max=float(start + increment * (len(values) - 1)), angle_increment=float(increment),
            time_increment=0.0, scan_time=0.0, range_min=float(range_min), range_max=float(range_max),
            ranges=values, intensities=np.zeros(0, dtype=np.float32))

    # -- camera ------------------------------------------------------------------------------------------------------
    def compressed_image(self, ns: int, jpeg: bytes) -> Any:
        return self.t[COMPRESSED_IMAGE](header=self.header(ns, CAMERA_FRAME), format="jpeg",
                                        data=np.frombuffer(jpeg, dtype=np.uint8))

    def camera_info(self, ns: int, width: int, height: int, k: Sequence[float], p: Sequence[float]) -> Any:
        t = self.t
        return t[CAMERA_INFO_MSG](
            header=self.header(ns, CAMERA_FRAME), height=height, width=width, distortion_model="plumb_bob",
            d=np.zeros(5), k=np.asarray(k, dtype=float), r=np.eye(3).ravel(), p=np.asarray(p, dtype=float),
            binning_x=0, binning_y=0,
            roi=t["sensor_msgs/msg/RegionOfInterest"](x_offset=0, y_offset=0, height=0, width=0, do_rectify=False))



STAMP_FIELDS = ("header.stamp.sec", "header.stamp.nanosec")
POSE_FIELDS = ("pose.pose.position.x", "pose.pose.position.y", "pose.pose.orientation.z", "pose.pose.orientation.w")
TWIST_FIELDS = ("twist.twist.linear.x", "twist.twist.angular.z", "twist.covariance.0")
"""An odometry's measured body twist, and the first element of its covariance (REP-145's -1: not measured)."""


class PoseMessages:
    """The messages written at every pose sample of one AGV (``odom`` -> ``base_link`` on /tf, its odometry, its
    ground truth, the clock, its wheel command): built once, and each sample's bytes are rosbags' bytes of them with
    the sample's numbers re-packed (`PackedMessage`), an episode's samples at once (`PackedRows`): serialising them
    afresh at every sample cost more than the rest of the profile together."""

    def __init__(self, m: Messages, names: Ros2Names) -> None:
        tf = m.tf([m.transform(0, names.odom_frame, names.base_frame, 0.0, 0.0, 0.0, m.yaw(0.0))])
        transform = ("transform.translation.x", "transform.translation.y", "transform.rotation.z",
                     "transform.rotation.w")
        packed = (PackedMessage(tf, TF_MESSAGE, [f"transforms.0.{field}" for field in (*STAMP_FIELDS, *transform)]),
                  PackedMessage(m.odometry(0, names.odom_frame, names.base_frame, (0.0, 0.0, 0.0), (0.0, 0.0)),
                                ODOMETRY, (*STAMP_FIELDS, *POSE_FIELDS, *TWIST_FIELDS)),
                  PackedMessage(m.odometry(0, MAP_FRAME, names.base_frame, (0.0, 0.0, 0.0), None), ODOMETRY,
                                (*STAMP_FIELDS, *POSE_FIELDS)),
                  PackedMessage(m.clock(0), CLOCK_MSG, ("clock.sec", "clock.nanosec")),
                  PackedMessage(m.twist(0.0, 0.0), TWIST, ("linear.x", "angular.z")))
        self._with_command, self._without_command = PackedRows(packed), PackedRows(packed[:4])

    def rows(self, ns: Sequence[int], believed: np.ndarray, truth: np.ndarray,
             twist: tuple[np.ndarray, np.ndarray] | None,
             command: tuple[np.ndarray, np.ndarray] | None) -> list[list[bytes]]:
        """The CDR of many samples at once: per kind of message (/tf, odometry, ground truth, clock, and the wheel
        command when `command` is given), every sample's bytes.  `ns` their log times, `believed` and `truth` (n, 3)
        poses (x, y, yaw), `twist` the measured body twists as columns (v, w), None where the twist is not measured,
        `command` the wheel commands as body twists, likewise.  Quaternions by `math`, as `Messages.yaw` builds
        them.  Every numpy call here costs a few µs at each episode's flush, so constants go in as scalars."""
        times = np.asarray(ns, np.int64)
        sec, nanosec = np.divmod(times, 1_000_000_000)
        x, y, z, w = _planar(believed)
        tx, ty, tz, tw = (x, y, z, w) if truth is believed else _planar(truth)
        v, turn = (0.0, 0.0) if twist is None else twist
        covariance = UNKNOWN_COVARIANCE[0] if twist is None else 0.0
        columns = [(sec, nanosec, x, y, z, w), (sec, nanosec, x, y, z, w, v, turn, covariance),
                   (sec, nanosec, tx, ty, tz, tw), (sec, nanosec)]
        packed = self._without_command if command is None else self._with_command
        if command is not None:
            columns.append(command)
        return packed.rows(*columns)


def _planar(poses: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(n, 3) poses (x, y, yaw) -> x, y and the quaternion's z, w of each yaw."""
    halves = (poses[:, 2] / 2).tolist()
    return (poses[:, 0], poses[:, 1], np.array(list(map(math.sin, halves))), np.array(list(map(math.cos, halves))))


class RangeMessages:
    """An AGV's rangefinders, each reading a one-beam LaserScan from its own frame: built once (`range_messages`),
    and each step's readings re-packed into all of them with one `struct` call (`PackedMessage.joined`), like the
    pose messages (one call a message cost ~2 µs more per message in situ)."""

    def __init__(self, m: Messages, frames: Sequence[str], range_max: float) -> None:
        self._packed = PackedMessage.joined([PackedMessage(m.laser_scan(0, frame, 0.0, 0.0, [0.0], range_max),
                                                           LASER_SCAN, (*STAMP_FIELDS, "ranges.0"))
                                             for frame in frames])
        self.cuts = self._packed.cuts
        """Rangefinder k's scan lies at [cuts[k], cuts[k + 1]) of a step's bytes."""

    def set(self, ns: int, readings: Sequence[float]) -> bytes:
        """The scans of one step's raw readings (m, in the order of `frames`); a negative one, nothing hit, is +inf
        (REP-117's "nothing within range")."""
        if len(readings) != len(self.cuts) - 1:
            raise ValueError(f"{len(readings)} rangefinder readings for {len(self.cuts) - 1} rangefinders")
        sec, nanosec = divmod(ns, 1_000_000_000)
        values: list[float] = []
        for reading in readings:
            values += (sec, nanosec, math.inf if reading < 0 else float(reading))
        return self._packed(*values)


class PlanMessages:
    """A plan (nav_msgs/Path in `map`, every pose stamped as the path) packed in rosbags' bytes with one `struct`
    call: building the message objects and serialising them cost ~10 µs a pose at each new task.

    rosbags' bytes of plans of 0, 1, 2 and 3 poses (`PackedMessage`s, which locate each stamp and position) show the
    layout: the path's header and the poses' count, the first pose, and each later pose alike (the first may differ
    by CDR's alignment); a ValueError here if they do not, so a layout rosbags does not write is never used."""

    _POSE_FIELDS = (*STAMP_FIELDS, "pose.position.x", "pose.position.y")

    def __init__(self, m: Messages) -> None:
        packed = [PackedMessage(m.path(0, [(0.0, 0.0)] * n), PATH, [
            *STAMP_FIELDS, *(f"poses.{i}.{field}" for i in range(n) for field in self._POSE_FIELDS)]) for n in range(4)]
        data = [p.base for p in packed]
        sizes = [len(d) for d in data]
        count = sizes[0] - 4  # the sequence's length, just before its first element
        fields = len(self._POSE_FIELDS)

        def pose(n: int, i: int) -> tuple[bytes, list[tuple[int, str]]]:
            """Pose i of the n-pose plan: its bytes and its fields' spans, from its own start."""
            start, end = sizes[i], sizes[i + 1]
            spans = packed[n].spans[2 + fields * i:2 + fields * (i + 1)]
            return data[n][start:end], [(at - start, code) for at, code in spans]

        self._head, self._head_spans, self._count = data[0], packed[0].spans, count
        self._first, self._later = pose(1, 0), pose(2, 1)
        for n in range(4):
            if (data[n], packed[n].spans) != self._assemble(n):
                raise ValueError("rosbags' Path is not its header, its poses' count and its poses in a row")
        self._layouts: dict[int, PackedMessage] = {}

    def _assemble(self, n: int) -> tuple[bytes, list[tuple[int, str]]]:
        """The bytes and spans of an n-pose plan (its count written in), before any number is packed in."""
        base, spans = bytearray(self._head), list(self._head_spans)
        base[self._count:self._count + 4] = struct.pack("<I", n)
        for i in range(n):
            piece, places = self._first if i == 0 else self._later
            spans += [(len(base) + at, code) for at, code in places]
            base += piece
        return bytes(base), spans

    def cdr(self, ns: int, points: Sequence[tuple[float, float]]) -> bytes:
        """The plan through `points` (x, y in `map`) stamped `ns`: rosbags' bytes of `Messages.path(ns, points)`."""
        layout = self._layouts.get(len(points))
        if layout is None:
            layout = self._layouts[len(points)] = PackedMessage.laid_out(*self._assemble(len(points)))
        sec, nanosec = divmod(ns, 1_000_000_000)
        values: list[float] = [sec, nanosec]
        for x, y in points:
            values += (sec, nanosec, x, y)
        return layout(*values)


@functools.cache
def pose_messages(names: Ros2Names) -> PoseMessages:
    """One AGV's pose messages, built once per process: they keep nothing between samples, and building them (five
    layouts found in rosbags' bytes) costs ~0.5 ms, which a recorder per run of a few episodes would pay again."""
    return PoseMessages(Messages(), names)


@functools.cache
def plan_messages() -> PlanMessages:
    """The plans' layout, found once per process (as `pose_messages`)."""
    return PlanMessages(Messages())


@functools.cache
def range_messages(frames: tuple[str, ...], range_max: float) -> RangeMessages:
    """An AGV's rangefinder messages, built once per process (as `pose_messages`)."""
    return RangeMessages(Messages(), frames, range_max)
