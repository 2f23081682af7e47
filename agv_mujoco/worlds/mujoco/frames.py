"""Offscreen frames of a compiled warehouse, with the marks that make a video explain itself.

`FrameRenderer` wraps `mujoco.Renderer` with shadows and reflections off (on a CPU renderer they cost ~10x) and adds
`Marks` to the scene as extra geoms: the driven trail, the planned path, a start disc, a heading arrow over the AGV
and the rangefinder rays to what they hit.  It lives with the world (not in agv_mujoco.rendering, which drives the
env) so that `MujocoWorld.render` needs nothing above the world: no import cycle.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import mujoco
import numpy as np

Point = tuple[float, float]

TRAIL_RGBA = np.array([0.1, 0.9, 1.0, 0.9], dtype=np.float32)
PLAN_RGBA = np.array([1.0, 0.85, 0.1, 0.8], dtype=np.float32)
START_RGBA = np.array([0.2, 0.4, 1.0, 0.6], dtype=np.float32)
ARROW_RGBA = np.array([1.0, 1.0, 1.0, 1.0], dtype=np.float32)
RAY_HIT_RGBA = np.array([1.0, 0.15, 0.15, 1.0], dtype=np.float32)
RAY_MISS_RGBA = np.array([1.0, 0.6, 0.6, 0.5], dtype=np.float32)
TRAIL_WIDTH = 0.03
PLAN_WIDTH = 0.015
PATH_HEIGHT = 0.01
ARROW_HEIGHT = 0.35
"""Metres above the floor of the heading arrow: over the deck, so no rack edge hides it from above."""


@dataclass
class Ray:
    """One rangefinder ray: from its site to its hit point (or to its range limit when it hit nothing)."""

    origin: tuple[float, float, float]
    end: tuple[float, float, float]
    hit: bool


@dataclass
class Marks:
    """What to draw over the scene; every field is optional."""

    trail: Sequence[Point] = ()
    planned: Sequence[Point] = ()
    start: Point | None = None
    start_radius: float = 0.3
    heading: tuple[float, float, float] | None = None
    """(x, y, yaw) of the AGV: an arrow along its heading."""
    arrow_length: float = 0.45
    rays: Sequence[Ray] = field(default_factory=list)


class FrameRenderer:
    """RGB frames of a compiled warehouse model from one of its cameras, optionally with `Marks`."""

    def __init__(self, model: mujoco.MjModel, width: int, height: int, shadows: bool = False) -> None:
        self.renderer = mujoco.Renderer(model, height=height, width=width)
        flags = self.renderer.scene.flags
        flags[mujoco.mjtRndFlag.mjRND_SHADOW] = shadows
        flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = False
        self.option = mujoco.MjvOption()
        self.option.flags[mujoco.mjtVisFlag.mjVIS_RANGEFINDER] = False  # the world casts its own rays (Marks.rays)

    def render(self, data: mujoco.MjData, camera: str, marks: Marks | None = None) -> np.ndarray:
        """One (height, width, 3) uint8 frame."""
        self.renderer.update_scene(data, camera=camera, scene_option=self.option)
        if marks is not None:
            self._draw(marks)
        return self.renderer.render()

    def _draw(self, marks: Marks) -> None:
        for width, rgba, points in ((PLAN_WIDTH, PLAN_RGBA, marks.planned), (TRAIL_WIDTH, TRAIL_RGBA, marks.trail)):
            for a, b in zip(points, points[1:], strict=False):
                self._connector(mujoco.mjtGeom.mjGEOM_CAPSULE, width, rgba, (a[0], a[1], PATH_HEIGHT),
                                (b[0], b[1], PATH_HEIGHT))
        if marks.start is not None:
            self._geom(mujoco.mjtGeom.mjGEOM_CYLINDER, [marks.start_radius, marks.start_radius, 0.003],
                       [marks.start[0], marks.start[1], 0.004], START_RGBA)
        for ray in marks.rays:
            self._connector(mujoco.mjtGeom.mjGEOM_LINE, 2.0, RAY_HIT_RGBA if ray.hit else RAY_MISS_RGBA,
                            ray.origin, ray.end)
        if marks.heading is not None:
            x, y, yaw = marks.heading
            tip = (x + marks.arrow_length * np.cos(yaw), y + marks.arrow_length * np.sin(yaw), ARROW_HEIGHT)
            self._connector(mujoco.mjtGeom.mjGEOM_ARROW, 0.04, ARROW_RGBA, (x, y, ARROW_HEIGHT), tip)

    def _geom(self, kind: int, size: Sequence[float], pos: Sequence[float], rgba: np.ndarray) -> mujoco.MjvGeom | None:
        """A new geom in the scene, or None when the scene is full (marks are then left out, never the world)."""
        scene = self.renderer.scene
        if scene.ngeom >= scene.maxgeom:
            return None
        geom = scene.geoms[scene.ngeom]
        mujoco.mjv_initGeom(geom, kind, np.asarray(size, float), np.asarray(pos, float), np.eye(3).ravel(), rgba)
        scene.ngeom += 1
        return geom

    def _connector(self, kind: int, width: float, rgba: np.ndarray, a: Sequence[float], b: Sequence[float]) -> None:
        geom = self._geom(kind, np.zeros(3), np.zeros(3), rgba)
        if geom is not None:
            mujoco.mjv_connector(geom, kind, width, np.asarray(a, float), np.asarray(b, float))

    def close(self) -> None:
        self.renderer.close()
