"""What a user opens after a physical fleet run: an MCAP log with every AGV, and a video where each is told apart.

- **MCAP** (Foxglove's own schemas, written with foxglove-sdk through `agv_mujoco.recording.mcap_file.McapFile`
  as a single AGV's log is): ``/map`` (the value grid), ``/scene`` (shelves, and per AGV a box in its colour with its
  id as text, locked to its frame, plus a goal pad), ``/tf`` (world -> ``agv{i}`` for every AGV), sampled `MCAP_HZ`
  times per simulated second; the scene is re-sent every `SCENE_PERIOD_S` so a seek rebuilds it, the MJCF travels
  as an attachment and the report as metadata.  The file is written under its own name from the start and its chunk
  closed (`flush_due`) at least every `FLUSH_EVERY_S` of simulated time, and sooner early in a run, so a SIGKILL
  loses at most that much: `agv inspect --salvage` recovers the rest.  SIGINT, SIGTERM and errors close the file
  whole, without the report.  With ``--profile ros2`` the same run is a ROS 2 bag instead (`FleetRos2Recording`:
  per-AGV namespaces ``/agv3/odom``, REP-105 frames ``agv3/odom`` -> ``agv3/base_link``), written the same way.
- **Video**: the top camera (`worlds.mujoco.frames.FrameRenderer`, shadows off), each AGV in its own colour with its
  id drawn beside it, one frame every `VIDEO_PERIOD_S` simulated seconds at `VIDEO_FPS` (a 10x time-lapse); it is
  given its name when the run ends well or is interrupted (SIGINT, SIGTERM: the frames so far), never when it fails.
"""

from __future__ import annotations

import contextlib
import json
import math
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np

from agv_mujoco.core.signals import Interrupted
from agv_mujoco.fleet.physics import MujocoFleet, agv_colour
from agv_mujoco.maps.layout import Layout
from agv_mujoco.worlds.mujoco.builder import rack_meshes
from agv_mujoco.worlds.mujoco.mjcf_document import mjcf_text

MCAP_HZ = 10.0
SCENE_PERIOD_S = 5.0
FLUSH_EVERY_S = 1.0
"""Most simulated seconds between two flushes of the fleet log (each closes a chunk and hands it to the OS)."""
FLUSH_SHARE = 0.02
"""Early in a run the log is flushed once this share of the simulated time so far has passed (but at most every
sample), so a run killed at any moment keeps at least 98 % of its simulated time once its first sample is out."""
VIDEO_PERIOD_S = 0.5
VIDEO_FPS = 20
VIDEO_SIZE = (640, 480)
LABEL_PX = 16


def agv_frame(agv: int) -> str:
    return f"agv{agv}"


class _FleetLog:
    """What both profiles' fleet logs share: the fleet's MJCF as an attachment, a sample from the tick hook at
    `MCAP_HZ` of simulated time (from the log's start on the wall clock), the world re-sent every
    `SCENE_PERIOD_S`, writes inside the file's error guard, a flush every `flush_period`.  A profile says what a
    sample writes (`_write_sample`) through its `McapFile` (`_file`)."""

    def __init__(self, file: Any) -> None:
        self._file = file
        self._start_ns = time.time_ns()
        self._next_sample = 0.0
        self._next_scene = 0.0
        self._next_flush = 0.0
        self._fleet: MujocoFleet | None = None

    def attach(self, fleet: MujocoFleet) -> None:
        self._fleet = fleet
        self._open(fleet)
        ns = self._start_ns
        self._file.attach(log_time=ns, create_time=ns, name="fleet.xml", media_type="application/xml",
                          data=mjcf_text(fleet.spec, rack_meshes(fleet.layout)).encode())
        fleet.tick_hooks.append(self._on_tick)
        self._on_tick()

    def _open(self, fleet: MujocoFleet) -> None:
        """Open what the profile writes to, once the fleet is known."""

    def _on_tick(self) -> None:
        due = self._due()
        if due is None:
            return
        with self._file.errors():
            self._write_sample(*due)
        if self._flush_due():
            self._file.flush()

    def _write_sample(self, ns: int, scene: bool) -> None:
        raise NotImplementedError

    def _due(self) -> tuple[int, bool] | None:
        """(log time, whether the world is due) when a sample is due at this tick, else None."""
        fleet = self._fleet
        if fleet.time + 1e-9 < self._next_sample:
            return None
        self._next_sample = fleet.time + 1.0 / MCAP_HZ
        scene = fleet.time + 1e-9 >= self._next_scene
        if scene:
            self._next_scene = fleet.time + SCENE_PERIOD_S
        return self._start_ns + round(fleet.time * 1e9), scene

    def _flush_due(self) -> bool:
        fleet = self._fleet
        if fleet.time + 1e-9 < self._next_flush:
            return False
        self._next_flush = fleet.time + flush_period(fleet.time)
        return True


class FleetRecording(_FleetLog):
    """Logs a `MujocoFleet` to MCAP from its tick hook."""

    def __init__(self, path: Path, layout: Layout) -> None:
        import foxglove
        from foxglove.channels import FrameTransformChannel, GridChannel, SceneUpdateChannel
        from foxglove.mcap import MCAPCompression, MCAPWriteOptions

        from agv_mujoco.recording.mcap_file import McapFile

        self.path, self.layout = path, layout
        self._context = foxglove.Context()
        super().__init__(McapFile(path, self._context, MCAPWriteOptions(compression=MCAPCompression.Zstd,
                                                                        compression_threads=0)))
        self._map = GridChannel("/map", context=self._context)
        self._scene = SceneUpdateChannel("/scene", context=self._context)
        self._tf = FrameTransformChannel("/tf", context=self._context)

    def _write_sample(self, ns: int, scene: bool) -> None:
        from agv_mujoco.recording.scene import map_grid

        if scene:
            self._map.log(map_grid(self.layout, ns), log_time=ns)
            self._scene.log(self._scene_update(ns), log_time=ns)
        for transform in self._transforms(ns):
            self._tf.log(transform, log_time=ns)

    def _transforms(self, ns: int) -> list:
        from foxglove.messages import FrameTransform, Quaternion, Vector3

        from agv_mujoco.recording.scene import stamp

        out = []
        for agv in range(self._fleet.n):
            x, y, yaw = self._fleet.true_pose(agv)
            out.append(FrameTransform(timestamp=stamp(ns), parent_frame_id="world", child_frame_id=agv_frame(agv),
                                      translation=Vector3(x=x, y=y, z=0.0),
                                      rotation=Quaternion(x=0.0, y=0.0, z=math.sin(yaw / 2), w=math.cos(yaw / 2))))
        return out

    def _scene_update(self, ns: int):
        from foxglove.messages import (
            Color,
            CubePrimitive,
            Pose,
            Quaternion,
            SceneEntity,
            SceneUpdate,
            TextPrimitive,
            Vector3,
        )

        from agv_mujoco.recording.scene import SHELF_COLOR, cell_centre, stamp

        layout, s, t = self.layout, self.layout.cell_size, stamp(ns)
        level = Quaternion(x=0.0, y=0.0, z=0.0, w=1.0)

        def cube(x: float, y: float, z: float, size: tuple[float, float, float], color) -> CubePrimitive:
            return CubePrimitive(pose=Pose(position=Vector3(x=x, y=y, z=z), orientation=level),
                                 size=Vector3(x=size[0], y=size[1], z=size[2]), color=color)

        shelves = [cube(*cell_centre((int(r), int(c)), layout), s / 2, (s, s, s), SHELF_COLOR)
                   for r, c in zip(*np.nonzero(layout.obstacles), strict=True)]
        entities = [SceneEntity(timestamp=t, frame_id="world", id="shelves", cubes=shelves)]
        for agv in range(self._fleet.n):
            r, g, b = agv_colour(agv)
            color = Color(r=r, g=g, b=b, a=1.0)
            label = TextPrimitive(pose=Pose(position=Vector3(x=0.0, y=0.0, z=0.45 * s), orientation=level),
                                  billboard=True, font_size=14.0, scale_invariant=True,
                                  color=Color(r=1.0, g=1.0, b=1.0, a=1.0), text=str(agv))
            entities.append(SceneEntity(timestamp=t, frame_id=agv_frame(agv), id=f"agv{agv}", frame_locked=True,
                                        cubes=[cube(0.0, 0.0, 0.1, (0.5, 0.36, 0.2), color)], texts=[label]))
            goal = self._fleet.goal_cell(agv)
            if goal is not None:
                entities.append(SceneEntity(timestamp=t, frame_id="world", id=f"goal{agv}", cubes=[
                    cube(*cell_centre(goal, layout), 0.01, (0.6 * s, 0.6 * s, 0.02), Color(r=r, g=g, b=b, a=0.5))]))
        return SceneUpdate(entities=entities)

    def close(self, report: dict | None = None) -> None:
        """Finish the file, with `report` as metadata when the run ended well."""
        try:
            if report is not None and not self._file.failed:
                self._file.write_metadata("fleet_report", {k: json.dumps(v) for k, v in report.items()})
        finally:
            self._file.close()


class FleetRos2Recording(_FleetLog):
    """Logs a `MujocoFleet` in the ROS 2 profile from its tick hook: per AGV ``/agv{i}/odom`` (the pose it acts on,
    in ``agv{i}/odom``), ``/agv{i}/ground_truth`` and ``/agv{i}/cmd_vel`` (its wheel commands as a body twist), the
    ``agv{i}/odom`` -> ``agv{i}/base_link`` transforms on ``/tf``, and ``/map``, ``/markers`` (shelves, every AGV's
    box and goal pad), ``/tf_static`` (``map`` -> each ``agv{i}/odom``) and ``/clock``; docs/how-to/ros2.md.  Written,
    flushed and closed as `FleetRecording` is (through the same `McapFile`), the report as metadata, the MJCF as an
    attachment."""

    def __init__(self, path: Path, layout: Layout) -> None:
        from agv_mujoco.recording.ros2_log import Ros2Log
        from agv_mujoco.recording.ros2_messages import Messages

        self.path, self.layout = path, layout
        self.log = Ros2Log(path)
        self.m = Messages()
        super().__init__(self.log.file)

    def _open(self, fleet: MujocoFleet) -> None:
        from agv_mujoco.recording import ros2_log as log
        from agv_mujoco.recording import ros2_messages as r2

        self.names = [r2.Ros2Names(agv_frame(i)) for i in range(fleet.n)]
        for name, msgtype, qos in ((r2.MAP, r2.OCCUPANCY_GRID, log.LATCHED), (r2.TF_STATIC, r2.TF_MESSAGE, log.LATCHED),
                                   (r2.TF, r2.TF_MESSAGE, log.TF), (r2.CLOCK, r2.CLOCK_MSG, log.CLOCK),
                                   (r2.MARKERS, r2.MARKER_ARRAY, log.LATCHED)):
            self.log.topic(name, msgtype, qos)
        for names in self.names:
            for topic, msgtype in ((names.odom, r2.ODOMETRY), (names.ground_truth, r2.ODOMETRY),
                                   (names.cmd_vel, r2.TWIST)):
                self.log.topic(topic, msgtype, log.RELIABLE)

    def _write_sample(self, ns: int, scene: bool) -> None:
        from agv_mujoco.recording import ros2_messages as r2
        from agv_mujoco.recording.ros2_sink import body_twist

        fleet, m, log = self._fleet, self.m, self.log
        if scene:
            self._write_world(ns)
        transforms = []
        for agv, names in enumerate(self.names):
            believed, truth = fleet.pose(agv), fleet.true_pose(agv)
            x, y, yaw = believed
            transforms.append(m.transform(ns, names.odom_frame, names.base_frame, x, y, 0.0, m.yaw(yaw)))
            log.write(names.odom, ns, m.odometry(ns, names.odom_frame, names.base_frame, believed, None))
            log.write(names.ground_truth, ns, m.odometry(ns, r2.MAP_FRAME, names.base_frame, truth, None))
            controller = fleet.controllers[agv]
            wheels = (controller.wheel_radius, controller.track)
            log.write(names.cmd_vel, ns, m.twist(*body_twist(*controller.wheel_commands(), wheels)))
        log.write(r2.TF, ns, m.tf(transforms))
        log.write(r2.CLOCK, ns, m.clock(ns))

    def _write_world(self, ns: int) -> None:
        """The map, the markers (shelves, AGVs, each AGV's goal pad), map -> odom per AGV."""
        from agv_mujoco.recording import ros2_messages as r2
        from agv_mujoco.recording.ros2_sink import world_markers

        fleet, m, log, layout = self._fleet, self.m, self.log, self.layout
        s = layout.cell_size
        log.write(r2.MAP, ns, m.occupancy_grid(layout, ns))
        colours = [(*agv_colour(i), 1.0) for i in range(fleet.n)]
        markers = world_markers(m, layout, ns, list(zip(self.names, colours, strict=True)), pads=False)
        cube = m.t["visualization_msgs/msg/Marker"].CUBE
        for agv in range(fleet.n):
            goal = fleet.goal_cell(agv)
            if goal is not None:
                markers.append(m.marker(ns, r2.MAP_FRAME, "goals", agv, cube, m.pose(*layout.centre(goal), 0.0, 0.01),
                                        (0.6 * s, 0.6 * s, 0.02), (*agv_colour(agv), 0.5)))
        log.write(r2.MARKERS, ns, m.marker_array(markers))
        log.write(r2.TF_STATIC, ns, m.tf([m.transform(ns, r2.MAP_FRAME, names.odom_frame, 0.0, 0.0, 0.0, m.yaw(0.0))
                                          for names in self.names]))

    def close(self, report: dict | None = None) -> None:
        """Finish the file, with `report` as metadata when the run ended well."""
        try:
            if report is not None and not self.log.failed:
                self.log.metadata("fleet_report", {k: json.dumps(v) for k, v in report.items()})
        finally:
            self.log.close()


class FleetVideo:
    """A top-down time-lapse of a `MujocoFleet`, every AGV labelled with its id in its own colour."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self._next = 0.0
        self._fleet: MujocoFleet | None = None

    def attach(self, fleet: MujocoFleet) -> None:
        from agv_mujoco.runs.rendering import VideoWriter
        from agv_mujoco.worlds.mujoco.frames import FrameRenderer

        self._fleet = fleet
        self._renderer = FrameRenderer(fleet.model, *VIDEO_SIZE)
        self._writer = VideoWriter(self.path, VIDEO_FPS)
        camera = fleet.model.camera("top")
        self._camera_xyz = camera.pos.copy()
        self._focal = (VIDEO_SIZE[1] / 2) / math.tan(math.radians(float(camera.fovy[0])) / 2)
        fleet.tick_hooks.append(self._on_tick)
        self._on_tick()

    def _pixel(self, x: float, y: float, z: float) -> tuple[float, float]:
        """Where a world point lands in the top camera's image (it looks straight down, image up = world +y)."""
        cx, cy, cz = self._camera_xyz
        scale = self._focal / (cz - z)
        return VIDEO_SIZE[0] / 2 + scale * (x - cx), VIDEO_SIZE[1] / 2 - scale * (y - cy)

    def _on_tick(self) -> None:
        fleet = self._fleet
        if fleet.time + 1e-9 < self._next:
            return
        self._next = fleet.time + VIDEO_PERIOD_S
        self._writer.write(self._labelled(self._renderer.render(fleet.data, "top")))

    def _labelled(self, frame: np.ndarray) -> np.ndarray:
        from PIL import Image, ImageDraw, ImageFont

        image = Image.fromarray(frame)
        draw = ImageDraw.Draw(image)
        font = ImageFont.load_default(size=LABEL_PX)
        for agv in range(self._fleet.n):
            x, y, _ = self._fleet.true_pose(agv)
            u, v = self._pixel(x, y, 0.2)
            colour = tuple(int(255 * c) for c in agv_colour(agv))
            draw.text((u + 8, v - LABEL_PX - 4), str(agv), fill=colour, font=font, stroke_width=2,
                      stroke_fill=(0, 0, 0))
        return np.asarray(image)

    def close(self, keep: bool = True) -> None:
        try:
            self._writer.close(keep)
        finally:
            self._renderer.close()


@contextlib.contextmanager
def fleet_views(layout: Layout, record: Path | None, video: Path | None,
                report: dict, profile: str = "foxglove") -> Iterator[Callable[[MujocoFleet], None]]:
    """Yield the `on_fleet` hook for `execute_plan` that attaches the asked-for recording (in `profile`: foxglove or
    ros2) and video; on the way out the MCAP gets `report` as metadata, and a failed run leaves no video under the
    asked-for name."""
    recordings = (FleetRecording, FleetRos2Recording)
    wanted: list = []
    if record is not None:
        wanted.append(FleetRos2Recording(record, layout) if profile == "ros2" else FleetRecording(record, layout))
    if video is not None:
        wanted.append(FleetVideo(video))
    views: list = [v for v in wanted if isinstance(v, recordings)]  # the ones with a file open

    def attach(fleet: MujocoFleet) -> None:
        for view in wanted:
            view.attach(fleet)
            if view not in views:
                views.append(view)

    ok = interrupted = False
    try:
        yield attach
        ok = True
    except Interrupted:
        interrupted = True
        raise
    finally:
        with contextlib.ExitStack() as closing:  # every view is closed, even when one fails to
            for view in views:
                if isinstance(view, recordings):
                    closing.callback(view.close, report if ok else None)
                else:
                    closing.callback(view.close, keep=ok or interrupted)


def flush_period(sim_time: float) -> float:
    """Simulated seconds until the next flush of the fleet log at `sim_time` (`FLUSH_SHARE`, `FLUSH_EVERY_S`)."""
    return min(FLUSH_EVERY_S, max(1.0 / MCAP_HZ, FLUSH_SHARE * sim_time))
