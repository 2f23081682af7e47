"""The map, the scene (shelves, pads, shortest path, AGV boxes), paths and poses as Foxglove messages, in the world
frame of docs/explanation/architecture.md.

x grows with the column, y grows upwards (against the row); cell centres sit at ((col + 1/2) s, (rows - row - 1/2) s).
A `foxglove.Grid` stores its rows from the origin upwards, so the map's rows are written bottom row first.

Every `/scene` message holds the whole world.  Foxglove's 3D panel shows the latest message of a topic at the
playback time, so a scene split over several messages (shelves once, pads per task) loses the shelves as soon as a
seek lands after a pads-only update; a complete scene, re-sent per episode and periodically, rebuilds on any seek.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from foxglove.messages import (
    Color,
    CubePrimitive,
    CylinderPrimitive,
    FrameTransform,
    Grid,
    LinePrimitive,
    LinePrimitiveLineType,
    PackedElementField,
    PackedElementFieldNumericType,
    Point3,
    Pose,
    Quaternion,
    SceneEntity,
    SceneUpdate,
    Timestamp,
    Vector2,
    Vector3,
)

from agv_mujoco.maps.layout import Cell, Layout
from agv_mujoco.maps.planning import shortest_path
from agv_mujoco.recording.topics import WORLD_FRAME, AgvNamespace
from agv_mujoco.worlds.dynamic.geometry import KIND_NAMES, PERSON

ACTION_YAWS = (math.pi / 2, -math.pi / 2, math.pi, 0.0)
"""Heading after each action (up, down, left, right): on the grid the AGV faces where it last tried to go."""

SHELF_COLOR = Color(r=0.55, g=0.4, b=0.25, a=1.0)
GOAL_COLOR = Color(r=0.1, g=0.8, b=0.2, a=0.6)
START_COLOR = Color(r=0.2, g=0.4, b=0.9, a=0.6)
SHORTEST_COLOR = Color(r=0.1, g=0.9, b=0.9, a=0.9)
AGV_COLORS = {"": Color(r=0.95, g=0.6, b=0.1, a=1.0), "mujoco": Color(r=0.95, g=0.6, b=0.1, a=1.0),
              "grid": Color(r=0.6, g=0.3, b=0.9, a=0.7)}
"""AGV box and driven-path colour per world: orange for the physical AGV (and a single-world log), violet for the
grid's in a transfer log, so the two overlaid episodes are told apart."""

OBSTACLE_RGBA = ((0.85, 0.12, 0.65, 0.9), (0.9, 0.1, 0.08, 0.9))
"""Colour of each kind of moving obstacle (`worlds.dynamic.geometry`): person magenta, forklift red, as in the video."""
OBSTACLE_HEIGHTS = (1.7, 2.0)
"""How tall each kind of moving obstacle is drawn (m): a person, a forklift's mast."""

MAP_RGBA = {-1: (60, 60, 66, 255), 0: (225, 225, 225, 255), 1: (40, 200, 70, 255)}
"""Colour of each map value (obstacle dark grey, free light grey, goal green), carried in the grid's own
red/green/blue/alpha fields: the 3D panel's "RGBA (separate fields)" colour mode shows them exactly, whatever the
value range (the shipped layout selects it; docs/reference/recording.md says how to by hand)."""


def cell_centre(cell: Cell, layout: Layout) -> tuple[float, float]:
    """The centre of a cell in metres (the convention in this module's docstring)."""
    s = layout.cell_size
    return (cell[1] + 0.5) * s, (layout.rows - cell[0] - 0.5) * s


def stamp(ns: int) -> Timestamp:
    return Timestamp(ns // 1_000_000_000, ns % 1_000_000_000)


def yaw_quaternion(yaw: float) -> Quaternion:
    return Quaternion(x=0.0, y=0.0, z=math.sin(yaw / 2), w=math.cos(yaw / 2))


def _pose(x: float, y: float, z: float = 0.0, yaw: float = 0.0) -> Pose:
    return Pose(position=Vector3(x=x, y=y, z=z), orientation=yaw_quaternion(yaw))


_MAP_FIELDS = [PackedElementField(name="value", offset=0, type=PackedElementFieldNumericType.Int8)] + [
    PackedElementField(name=name, offset=1 + i, type=PackedElementFieldNumericType.Uint8)
    for i, name in enumerate(("red", "green", "blue", "alpha"))]


def _map_cells(layout: Layout) -> bytes:
    """Field "value" (int8: -1 obstacle, 0 free, 1 goal) and its colour (`MAP_RGBA`) per cell, bottom row first."""
    values = np.flipud(layout.values()).astype(np.int8)
    cells = np.zeros(values.shape + (5,), dtype=np.uint8)
    cells[..., 0] = values.view(np.uint8)
    for value, rgba in MAP_RGBA.items():
        cells[values == value, 1:] = rgba
    return cells.tobytes()


def map_grid(layout: Layout, ns: int, cells: bytes | None = None) -> Grid:
    """The value map as a `foxglove.Grid` coloured by its own RGBA fields; `cells` reuses `_map_cells(layout)`."""
    return Grid(timestamp=stamp(ns), frame_id=WORLD_FRAME, pose=_pose(0.0, 0.0), column_count=layout.cols,
                cell_size=Vector2(x=layout.cell_size, y=layout.cell_size), row_stride=5 * layout.cols,
                cell_stride=5, fields=_MAP_FIELDS, data=_map_cells(layout) if cells is None else cells)


def _cube(cell: Cell, layout: Layout, height: float, color: Color, shrink: float = 1.0) -> CubePrimitive:
    s = layout.cell_size
    x, y = cell_centre(cell, layout)
    return CubePrimitive(pose=_pose(x, y, height / 2), size=Vector3(x=s * shrink, y=s * shrink, z=height), color=color)


def line(points: Sequence[tuple[float, float]], z: float, thickness: float, color: Color) -> LinePrimitive:
    return LinePrimitive(type=LinePrimitiveLineType.LineStrip, pose=_pose(0.0, 0.0), thickness=thickness,
                         points=[Point3(x=x, y=y, z=z) for x, y in points], color=color)


def shortest_path_points(layout: Layout) -> list[tuple[float, float]]:
    """Cell centres of one shortest path from start to goal (empty when the goal cannot be reached)."""
    cells = shortest_path(layout.obstacles, layout.start, layout.goal) or []
    return [cell_centre(cell, layout) for cell in cells]


class WorldScene:
    """The map and the scene of one layout, built once (a shortest path and a few hundred cubes cost milliseconds)
    and stamped anew each time they are sent."""

    def __init__(self, layout: Layout, previous: WorldScene | None = None) -> None:
        """`previous`, the last task's scene, lends its shelves when the map is the same (a new random task)."""
        s = layout.cell_size
        self.layout = layout
        self._cells = _map_cells(layout)
        same_map = previous is not None and previous.layout.cell_size == s and np.array_equal(
            previous.layout.obstacles, layout.obstacles)
        if same_map:
            shelves = previous._primitives["shelves"]
        else:
            obstacles = [(int(r), int(c)) for r, c in zip(*np.nonzero(layout.obstacles), strict=True)]
            shelves = {"cubes": [_cube(cell, layout, s, SHELF_COLOR) for cell in obstacles]}
        self._primitives = {
            "shelves": shelves,
            "goal": {"cubes": [_cube(layout.goal, layout, 0.02 * s, GOAL_COLOR, 0.8)]},
            "start": {"cubes": [_cube(layout.start, layout, 0.02 * s, START_COLOR, 0.8)]},
            "shortest_path": {"lines": [line(shortest_path_points(layout), 0.03 * s, 0.06 * s, SHORTEST_COLOR)]},
        }

    def grid(self, ns: int) -> Grid:
        return map_grid(self.layout, ns, self._cells)

    def update(self, agvs: Sequence[AgvNamespace], ns: int) -> SceneUpdate:
        """The whole world: shelves (cubes one cell high), start and goal pads, the shortest path, and one box per
        AGV locked to its frame.  Entities keep fixed ids, so each update replaces the last in the 3D panel."""
        t, s = stamp(ns), self.layout.cell_size
        entities = [SceneEntity(timestamp=t, frame_id=WORLD_FRAME, id=name, **primitives)
                    for name, primitives in self._primitives.items()]
        for agv in agvs:
            box = CubePrimitive(pose=_pose(0.0, 0.0, 0.15 * s), size=Vector3(x=0.6 * s, y=0.45 * s, z=0.3 * s),
                                color=AGV_COLORS.get(agv.world, AGV_COLORS[""]))
            entities.append(SceneEntity(timestamp=t, frame_id=agv.frame, id=agv.frame, frame_locked=True,
                                        cubes=[box]))
        return SceneUpdate(entities=entities)


class DrivenPath:
    """The path one AGV has driven this episode, as one line strip (entity "driven") in the world frame.

    A point is added once the AGV moved `spacing` cell sizes from the last one (turning in place adds none); past
    `max_points` every other point is dropped (the same shape at half the resolution), so a message stays small
    however long the episode.  Points are kept as Foxglove `Point3`s, built once each: the strip is re-sent
    whole, and building its points anew each time cost more than the rest of a grid step's messages."""

    def __init__(self, agv: AgvNamespace, cell_size: float, spacing: float, max_points: int) -> None:
        self._agv, self._cell_size = agv, cell_size
        self._spacing_squared, self._max_points = (spacing * cell_size) ** 2, max_points
        self._z = 0.05 * cell_size
        self.points: list[tuple[float, float]] = []
        self._point3s: list[Point3] = []

    def add(self, x: float, y: float) -> None:
        if self.points:
            last_x, last_y = self.points[-1]
            if (x - last_x) ** 2 + (y - last_y) ** 2 < self._spacing_squared:
                return
        self.points.append((x, y))
        self._point3s.append(Point3(x=x, y=y, z=self._z))
        if len(self.points) > self._max_points:
            keep = list(range(0, len(self.points), 2))
            if keep[-1] != len(self.points) - 1:
                keep.append(len(self.points) - 1)
            self.points = [self.points[i] for i in keep]
            self._point3s = [self._point3s[i] for i in keep]

    def message(self, ns: int) -> SceneUpdate:
        strip = LinePrimitive(type=LinePrimitiveLineType.LineStrip, pose=_pose(0.0, 0.0),
                              thickness=0.04 * self._cell_size, points=self._point3s,
                              color=AGV_COLORS.get(self._agv.world, AGV_COLORS[""]))
        return SceneUpdate(entities=[SceneEntity(timestamp=stamp(ns), frame_id=WORLD_FRAME, id="driven",
                                                 lines=[strip])])


def transform(parent: str, child: str, x: float, y: float, z: float, rotation: Quaternion,
              ns: int) -> FrameTransform:
    return FrameTransform(timestamp=stamp(ns), parent_frame_id=parent, child_frame_id=child,
                          translation=Vector3(x=x, y=y, z=z), rotation=rotation)


class PoseMessages:
    """The world -> AGV transform (what moves the AGV box, its sensors and rays in the 3D panel) and the same pose
    as a `PoseInFrame` (what plots and the pose display read), encoded for one AGV at every pose sample.

    They are the two messages written most (at 10 Hz while a physical AGV moves, at every grid step), so they are
    set field by field on two reused messages of the official `foxglove-schemas-protobuf` classes and serialised,
    instead of building six foxglove-sdk objects per sample: the same bytes (tests/test_recording_roundtrip.py),
    for 2.8 instead of 4.1 µs per pair, and the bytes-only channel log costs 0.44 instead of 0.99 µs per message
    (scripts/bench/bench_mcap.py measures the whole recorder)."""

    def __init__(self, agv: AgvNamespace) -> None:
        from foxglove_schemas_protobuf.FrameTransform_pb2 import FrameTransform as TransformProto
        from foxglove_schemas_protobuf.PoseInFrame_pb2 import PoseInFrame as PoseProto

        self._transform = TransformProto(parent_frame_id=WORLD_FRAME, child_frame_id=agv.frame)
        self._pose = PoseProto(frame_id=WORLD_FRAME)
        t, p = self._transform, self._pose
        self._parts = (t.timestamp, p.timestamp, t.translation, p.pose.position, t.rotation, p.pose.orientation)

    def encode(self, x: float, y: float, yaw: float, ns: int) -> tuple[bytes, bytes]:
        """The transform and the pose of the AGV at (x, y) facing yaw at log time ns, serialised."""
        t_stamp, p_stamp, t_position, p_position, t_rotation, p_rotation = self._parts
        t_stamp.seconds, t_stamp.nanos = p_stamp.seconds, p_stamp.nanos = divmod(ns, 1_000_000_000)
        t_position.x = p_position.x = x
        t_position.y = p_position.y = y
        t_rotation.z = p_rotation.z = math.sin(yaw / 2)
        t_rotation.w = p_rotation.w = math.cos(yaw / 2)
        return self._transform.SerializeToString(), self._pose.SerializeToString()


def obstacles_update(kinds: Sequence[int], half: np.ndarray, xy: np.ndarray, yaw: np.ndarray, ns: int) -> SceneUpdate:
    """The moving obstacles in the world frame, one entity each with a stable id (``person_0``, ...,
    ``forklift_0``, ...: people first, as `worlds.mujoco.movers` names their bodies), so Foxglove follows each one:
    a cylinder per person, a box per forklift."""
    entities, counts = [], [0, 0]
    for kind, (hx, hy), (x, y), heading in zip(kinds, half, xy, yaw, strict=True):
        kind = int(kind)
        height, (r, g, b, a) = OBSTACLE_HEIGHTS[kind], OBSTACLE_RGBA[kind]
        shape = {"pose": _pose(float(x), float(y), height / 2, float(heading)),
                 "size": Vector3(x=2 * float(hx), y=2 * float(hy), z=height), "color": Color(r=r, g=g, b=b, a=a)}
        person = kind == PERSON
        entity_id = f"{KIND_NAMES[kind]}_{counts[kind]}"
        counts[kind] += 1
        entities.append(SceneEntity(
            timestamp=stamp(ns), frame_id=WORLD_FRAME, id=entity_id,
            cylinders=[CylinderPrimitive(bottom_scale=1.0, top_scale=1.0, **shape)] if person else [],
            cubes=[] if person else [CubePrimitive(**shape)]))
    return SceneUpdate(entities=entities)
