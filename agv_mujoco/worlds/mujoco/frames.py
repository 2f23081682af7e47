"""Offscreen frames of a compiled warehouse, with the marks that make a video explain itself.

`FrameRenderer` renders a model's cameras offscreen with shadows and reflections off (on a CPU renderer they cost
~10x) and adds `Marks` to the scene as extra geoms: the driven trail, the planned path, a start disc, a heading arrow
over the AGV and the rangefinder rays to what they hit.  It lives with the world (not in runs.rendering, which
drives the env) so that `MujocoWorld.render` needs nothing above the world: no import cycle.

It drives MuJoCo's renderer itself (`mjv_updateScene`, `mjr_render`, `mjr_readPixels`) rather than through
`mujoco.Renderer`, for what a software (llvmpipe) renderer pays for (measured in docs/explanation/physics.md, "Rendering
and video"): its offscreen buffer is the frame's size, not the model's 1920x1080 (MuJoCo clears and resolves the
multisampled buffer it renders into), and several cameras render side by side into viewports of one buffer, read
back once.  Path segments are flat boxes, 12 triangles, where a capsule is ~900 (28 slices x 16 stacks): at video
sizes the triangles, not the pixels, are what a CPU rasteriser spends its time on.
"""

from __future__ import annotations

import math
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
IDENTITY = np.eye(3).ravel()
ZERO = np.zeros(3)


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
    """RGB frames of a compiled warehouse model from its cameras, optionally with `Marks`: one camera fills the
    frame (`render`), or several share it side by side (`render_views`), all in one GL context."""

    def __init__(self, model: mujoco.MjModel, width: int, height: int, shadows: bool = False) -> None:
        visual = model.vis.global_
        if not (0 < width <= visual.offwidth and 0 < height <= visual.offheight):
            raise ValueError(f"frame {width}x{height} is outside the model's offscreen limit "
                             f"{visual.offwidth}x{visual.offheight} (<visual><global offwidth/offheight>)")
        self.model, self.width, self.height = model, width, height
        self.scene = mujoco.MjvScene(model, maxgeom=10_000)
        self.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = shadows
        self.scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = False
        self.option = mujoco.MjvOption()
        self.option.flags[mujoco.mjtVisFlag.mjVIS_RANGEFINDER] = False  # the world casts its own rays (Marks.rays)
        self._cameras: dict[str, mujoco.MjvCamera] = {}
        self._gl = mujoco.GLContext(width, height)
        self._gl.make_current()
        model_buffer = visual.offwidth, visual.offheight
        visual.offwidth, visual.offheight = width, height  # the context's offscreen buffer: just the frame
        try:
            self._context: mujoco.MjrContext | None = mujoco.MjrContext(model, mujoco.mjtFontScale.mjFONTSCALE_150)
        finally:
            visual.offwidth, visual.offheight = model_buffer
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, self._context)
        self._pixels = np.empty((height, width, 3), dtype=np.uint8)

    def render(self, data: mujoco.MjData, camera: str, marks: Marks | None = None) -> np.ndarray:
        """One (height, width, 3) uint8 frame from `camera`."""
        return self.render_views(data, (camera,), marks)

    def render_views(self, data: mujoco.MjData, cameras: Sequence[str], marks: Marks | None = None) -> np.ndarray:
        """One (height, width, 3) uint8 frame: the `cameras` left to right, each `width // len(cameras)` wide."""
        if self._context is None:
            raise RuntimeError("render after close")
        self._gl.make_current()
        view_width = self.width // len(cameras)
        for k, name in enumerate(cameras):
            mujoco.mjv_updateScene(self.model, data, self.option, None, self._camera(name),
                                   mujoco.mjtCatBit.mjCAT_ALL, self.scene)
            if marks is not None:
                self._draw(marks)
            mujoco.mjr_render(mujoco.MjrRect(k * view_width, 0, view_width, self.height), self.scene, self._context)
        mujoco.mjr_readPixels(self._pixels, None, mujoco.MjrRect(0, 0, self.width, self.height), self._context)
        return np.ascontiguousarray(self._pixels[::-1])  # GL's rows run bottom up; a new array for every frame

    def _camera(self, name: str) -> mujoco.MjvCamera:
        camera = self._cameras.get(name)
        if camera is None:
            camera_id = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_CAMERA, name)
            if camera_id == -1:
                raise ValueError(f"the model has no camera {name!r}")
            camera = self._cameras[name] = mujoco.MjvCamera()
            camera.type, camera.fixedcamid = mujoco.mjtCamera.mjCAMERA_FIXED, camera_id
        return camera

    def _draw(self, marks: Marks) -> None:
        for width, rgba, points in ((PLAN_WIDTH, PLAN_RGBA, marks.planned), (TRAIL_WIDTH, TRAIL_RGBA, marks.trail)):
            for a, b in zip(points, points[1:], strict=False):
                self._path_segment(width, rgba, a, b)
        if marks.start is not None:
            self._geom(mujoco.mjtGeom.mjGEOM_CYLINDER, [marks.start_radius, marks.start_radius, 0.003],
                       [marks.start[0], marks.start[1], 0.004], IDENTITY, START_RGBA)
        for ray in marks.rays:
            self._connector(mujoco.mjtGeom.mjGEOM_LINE, 2.0, RAY_HIT_RGBA if ray.hit else RAY_MISS_RGBA,
                            ray.origin, ray.end)
        if marks.heading is not None:
            x, y, yaw = marks.heading
            tip = (x + marks.arrow_length * np.cos(yaw), y + marks.arrow_length * np.sin(yaw), ARROW_HEIGHT)
            self._connector(mujoco.mjtGeom.mjGEOM_ARROW, 0.04, ARROW_RGBA, (x, y, ARROW_HEIGHT), tip)

    def _path_segment(self, width: float, rgba: np.ndarray, a: Point, b: Point) -> None:
        """A flat box `2 width` wide and tall from `a` to `b` on the floor, reaching `width` past each end so that
        the segments of a polyline join without a notch at a corner (what a capsule's round ends did)."""
        dx, dy = b[0] - a[0], b[1] - a[1]
        length = math.hypot(dx, dy)
        cos, sin = (dx / length, dy / length) if length else (1.0, 0.0)
        self._geom(mujoco.mjtGeom.mjGEOM_BOX, [length / 2 + width, width, width],
                   [(a[0] + b[0]) / 2, (a[1] + b[1]) / 2, PATH_HEIGHT], [cos, -sin, 0, sin, cos, 0, 0, 0, 1], rgba)

    def _geom(self, kind: int, size: Sequence[float], pos: Sequence[float], mat: Sequence[float],
              rgba: np.ndarray) -> mujoco.MjvGeom | None:
        """A new geom in the scene, or None when the scene is full (marks are then left out, never the world)."""
        scene = self.scene
        if scene.ngeom >= scene.maxgeom:
            return None
        geom = scene.geoms[scene.ngeom]
        mujoco.mjv_initGeom(geom, kind, np.asarray(size, float), np.asarray(pos, float), np.asarray(mat, float), rgba)
        scene.ngeom += 1
        return geom

    def _connector(self, kind: int, width: float, rgba: np.ndarray, a: Sequence[float], b: Sequence[float]) -> None:
        geom = self._geom(kind, ZERO, ZERO, IDENTITY, rgba)
        if geom is not None:
            mujoco.mjv_connector(geom, kind, width, np.asarray(a, float), np.asarray(b, float))

    def close(self) -> None:
        """Free the GL resources (idempotent; a closed renderer refuses to render)."""
        if self._context is not None:
            self._gl.make_current()
            self._context.free()
            self._context = None
            self._gl.free()

    def __del__(self) -> None:
        if getattr(self, "_context", None) is not None:
            self.close()
