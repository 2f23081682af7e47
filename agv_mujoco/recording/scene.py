"""The map, the shelves and the AGV's pose as Foxglove messages, in the world frame of DESIGN.md.

x grows with the column, y grows upwards (against the row); cell centres sit at ((col + 1/2) s, (rows - row - 1/2) s).
A `foxglove.Grid` stores its rows from the origin upwards, so the map's rows are written bottom row first.
"""

from __future__ import annotations

import math

import numpy as np
from foxglove.messages import (
    Color,
    CubePrimitive,
    FrameTransform,
    Grid,
    PackedElementField,
    PackedElementFieldNumericType,
    Pose,
    PoseInFrame,
    Quaternion,
    SceneEntity,
    SceneUpdate,
    Timestamp,
    Vector2,
    Vector3,
)

from agv_mujoco.layout import Cell, Layout
from agv_mujoco.recording.topics import AGV_FRAME, WORLD_FRAME

ACTION_YAWS = (math.pi / 2, -math.pi / 2, math.pi, 0.0)
"""Heading after each action (up, down, left, right): on the grid the AGV faces where it last tried to go."""

SHELF_COLOR = Color(r=0.55, g=0.4, b=0.25, a=1.0)
GOAL_COLOR = Color(r=0.1, g=0.8, b=0.2, a=0.6)
START_COLOR = Color(r=0.2, g=0.4, b=0.9, a=0.6)
AGV_COLOR = Color(r=0.95, g=0.6, b=0.1, a=1.0)


def cell_centre(cell: Cell, layout: Layout) -> tuple[float, float]:
    """The centre of a cell in metres (the convention in this module's docstring and DESIGN.md)."""
    s = layout.cell_size
    return (cell[1] + 0.5) * s, (layout.rows - cell[0] - 0.5) * s


def stamp(ns: int) -> Timestamp:
    return Timestamp(ns // 1_000_000_000, ns % 1_000_000_000)


def _yaw_quaternion(yaw: float) -> Quaternion:
    return Quaternion(x=0.0, y=0.0, z=math.sin(yaw / 2), w=math.cos(yaw / 2))


def _pose(x: float, y: float, z: float = 0.0, yaw: float = 0.0) -> Pose:
    return Pose(position=Vector3(x=x, y=y, z=z), orientation=_yaw_quaternion(yaw))


def map_grid(layout: Layout, ns: int) -> Grid:
    """The paper's value map (-1 obstacle, 0 free, 1 goal) as one int8 field named "value"."""
    data = np.ascontiguousarray(np.flipud(layout.values()), dtype=np.int8)
    return Grid(
        timestamp=stamp(ns), frame_id=WORLD_FRAME, pose=_pose(0.0, 0.0),
        column_count=layout.cols, cell_size=Vector2(x=layout.cell_size, y=layout.cell_size),
        row_stride=layout.cols, cell_stride=1,
        fields=[PackedElementField(name="value", offset=0, type=PackedElementFieldNumericType.Int8)],
        data=data.tobytes(),
    )


def _cube(cell: Cell, layout: Layout, height: float, color: Color, shrink: float = 1.0) -> CubePrimitive:
    s = layout.cell_size
    x, y = cell_centre(cell, layout)
    return CubePrimitive(pose=_pose(x, y, height / 2), size=Vector3(x=s * shrink, y=s * shrink, z=height), color=color)


def scene(layout: Layout, ns: int, with_shelves: bool = True) -> SceneUpdate:
    """Flat start and goal pads; with `with_shelves` (a new map) also the shelves as cubes one cell high and an AGV
    box locked to the AGV frame.

    Entities keep fixed ids, so an update replaces the previous one in Foxglove's 3D panel and a new task on the same
    map only needs the pads.
    """
    t = stamp(ns)

    def entity(name: str, frame: str, cubes: list[CubePrimitive], locked: bool = False) -> SceneEntity:
        return SceneEntity(timestamp=t, frame_id=frame, id=name, frame_locked=locked, cubes=cubes)

    entities = [entity("goal", WORLD_FRAME, [_cube(layout.goal, layout, 0.02 * layout.cell_size, GOAL_COLOR, 0.8)]),
                entity("start", WORLD_FRAME, [_cube(layout.start, layout, 0.02 * layout.cell_size, START_COLOR, 0.8)])]
    if with_shelves:
        s = layout.cell_size
        obstacles = [(int(r), int(c)) for r, c in zip(*np.nonzero(layout.obstacles), strict=True)]
        agv = CubePrimitive(pose=_pose(0.0, 0.0, 0.15 * s), size=Vector3(x=0.6 * s, y=0.45 * s, z=0.3 * s),
                            color=AGV_COLOR)
        entities += [entity("shelves", WORLD_FRAME, [_cube(cell, layout, s, SHELF_COLOR) for cell in obstacles]),
                     entity("agv", AGV_FRAME, [agv], locked=True)]
    return SceneUpdate(entities=entities)


def agv_pose(x: float, y: float, yaw: float, ns: int) -> tuple[FrameTransform, PoseInFrame]:
    """The world -> agv transform (what moves the AGV box and the scan in the 3D panel) and the same pose as a
    `PoseInFrame` (what plots and the pose display read); the parts are built once for both."""
    t, position, orientation = stamp(ns), Vector3(x=x, y=y, z=0.0), _yaw_quaternion(yaw)
    return (FrameTransform(timestamp=t, parent_frame_id=WORLD_FRAME, child_frame_id=AGV_FRAME, translation=position,
                           rotation=orientation),
            PoseInFrame(timestamp=t, frame_id=WORLD_FRAME, pose=Pose(position=position, orientation=orientation)))
