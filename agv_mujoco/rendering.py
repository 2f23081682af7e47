"""Offscreen frames and H.264 videos of the physical AGV driving a policy.

`FrameRenderer` wraps `mujoco.Renderer` with shadows and reflections off (on a CPU renderer they cost ~10x) and can
overlay the path driven as a trail.  `render_episode` runs one episode of the MuJoCo env and samples a frame every
1/fps of *simulated* time from the wheel controller's tick hook, so the video plays at the AGV's real speed however
long each move takes to compute.
"""

from __future__ import annotations

# MuJoCo picks its GL backend when first imported; the world package chooses headless EGL when MUJOCO_GL is unset,
# so it must be imported before mujoco itself.
from agv_mujoco.worlds.mujoco import MujocoWorld, PhysicsConfig

# isort: split
import math
import os
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal, Protocol

import imageio.v2 as imageio
import mujoco
import numpy as np
from tqdm import tqdm

from agv_mujoco.env import AGVEnv
from agv_mujoco.layout import Layout
from agv_mujoco.mdp import MDPConfig
from agv_mujoco.observers import EpisodeSummary, RunObserver, observed_step
from agv_mujoco.planning import distance_field, optimal_action

CAMERAS = ("chase", "top")
TRAIL_RGBA = np.array([0.1, 0.9, 1.0, 0.9], dtype=np.float32)
TRAIL_STEP = 0.05
"""Metres between trail points: fine enough to look continuous, few enough for thousands of moves."""
TRAIL_WIDTH = 0.03
TRAIL_HEIGHT = 0.01
END_HOLD_S = 1.0
"""Seconds the last frame is held at the end of a video, so a viewer sees where the AGV stopped."""


class OffscreenUnavailable(RuntimeError):
    """No offscreen OpenGL context can be made with this machine's MUJOCO_GL backend."""


def check_offscreen_rendering() -> None:
    """Make and free a tiny offscreen context, so a machine without a working MUJOCO_GL backend is told before any
    work starts rather than by a MuJoCo fatal error in the middle (each backend fails its own way: a FatalError
    for glx without a display, a NullFunctionError for osmesa without libOSMesa, a RuntimeError for a bad name)."""
    try:
        mujoco.Renderer(mujoco.MjModel.from_xml_string("<mujoco/>"), height=8, width=8).close()
    except Exception as exc:  # noqa: BLE001 - a capability probe: any failure means "cannot render here"
        backend = os.environ.get("MUJOCO_GL", "egl")
        detail = " ".join(str(exc).split())[:160]
        raise OffscreenUnavailable(f"no offscreen OpenGL with MUJOCO_GL={backend} ({type(exc).__name__}: {detail}); "
                                   "headless machines use MUJOCO_GL=egl, or osmesa with libOSMesa") from None


class FrameRenderer:
    """RGB frames of a compiled warehouse model from one of its cameras, optionally with a trail of points."""

    def __init__(self, model: mujoco.MjModel, width: int, height: int, shadows: bool = False) -> None:
        self.renderer = mujoco.Renderer(model, height=height, width=width)
        flags = self.renderer.scene.flags
        flags[mujoco.mjtRndFlag.mjRND_SHADOW] = shadows
        flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = False
        self.option = mujoco.MjvOption()
        self.option.flags[mujoco.mjtVisFlag.mjVIS_RANGEFINDER] = False  # rays drawn across the map distract

    def render(self, data: mujoco.MjData, camera: str, trail: Sequence[tuple[float, float]] = ()) -> np.ndarray:
        """One (height, width, 3) uint8 frame."""
        self.renderer.update_scene(data, camera=camera, scene_option=self.option)
        scene = self.renderer.scene
        for a, b in zip(trail, trail[1:], strict=False):
            if scene.ngeom >= scene.maxgeom:
                break
            geom = scene.geoms[scene.ngeom]
            mujoco.mjv_initGeom(geom, mujoco.mjtGeom.mjGEOM_CAPSULE, np.zeros(3), np.zeros(3), np.eye(3).ravel(),
                                TRAIL_RGBA)
            mujoco.mjv_connector(geom, mujoco.mjtGeom.mjGEOM_CAPSULE, TRAIL_WIDTH,
                                 np.array([a[0], a[1], TRAIL_HEIGHT]), np.array([b[0], b[1], TRAIL_HEIGHT]))
            scene.ngeom += 1
        return self.renderer.render()

    def close(self) -> None:
        self.renderer.close()


class Trail:
    """The path the AGV drove as a polyline. A point that continues the last segment's straight line moves that
    segment's end; any other point starts a new segment once it is `TRAIL_STEP` from the last point (closer ones
    are the jitter of a turn in place). Primitives drive straight lines, so the trail keeps about one point per
    turn, and drawing it stays cheap (each segment is a capsule the CPU renderer has to shade)."""

    def __init__(self) -> None:
        self.points: list[tuple[float, float]] = []

    def add(self, x: float, y: float) -> None:
        pts = self.points
        if len(pts) >= 2:
            (ax, ay), (bx, by) = pts[-2], pts[-1]
            ahead = (bx - ax) * (x - bx) + (by - ay) * (y - by) >= 0
            if ahead and abs((bx - ax) * (y - ay) - (by - ay) * (x - ax)) < 0.01 * math.dist((ax, ay), (x, y)):
                pts[-1] = (x, y)
                return
        if not pts or math.dist(pts[-1], (x, y)) >= TRAIL_STEP:
            pts.append((x, y))


class VideoWriter:
    """An H.264 mp4 (yuv420p, so every player decodes it) written frame by frame through imageio-ffmpeg.

    Frames go to a hidden ``.NAME.partial.mp4`` beside `path`, renamed to `path` by ``close(keep=True)``: a failed
    or killed render never leaves a half-written video under the name the user asked for."""

    def __init__(self, path: str | Path, fps: float) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._partial = self.path.with_name(f".{self.path.name}.partial{self.path.suffix}")
        self._writer = imageio.get_writer(str(self._partial), fps=fps, codec="libx264", pixelformat="yuv420p",
                                          macro_block_size=8, ffmpeg_log_level="error")
        self.frames = 0

    def write(self, frame: np.ndarray) -> None:
        self._writer.append_data(frame)
        self.frames += 1

    def close(self, keep: bool = True) -> None:
        """Finish the file and give it its name, or (`keep` False) delete it."""
        self._writer.close()
        if keep:
            os.replace(self._partial, self.path)
        else:
            self._partial.unlink(missing_ok=True)


class ActingPolicy(Protocol):
    """A trained policy (`agv_mujoco.agents.load_policy`)."""

    def act(self, obs: np.ndarray, mode: str, rng: np.random.Generator) -> int: ...


Actor = Callable[[np.ndarray, dict[str, Any]], int]


def make_actor(policy: ActingPolicy | Literal["optimal"], layout: Layout, mode: str,
               rng: np.random.Generator) -> Actor:
    """An (obs, info) -> action function: a policy acting on the observation, or for "optimal" the BFS planner
    acting on the true cell (the reference every path length is measured against)."""
    if policy == "optimal":
        goal_distances = distance_field(layout.obstacles, layout.goal)

        def optimal(obs: np.ndarray, info: dict[str, Any]) -> int:
            action = optimal_action(layout.obstacles, goal_distances, info["cell"])
            if action is None:
                raise RuntimeError(f"no optimal action from {info['cell']}: the AGV is off every shortest path")
            return action

        return optimal
    return lambda obs, info: int(policy.act(obs, mode, rng))


@dataclass(frozen=True)
class EpisodeVideo:
    """What `render_episode` produced: the file and the episode's figures."""

    path: Path
    frames: int
    fps: float
    steps: int
    success: bool
    path_length: int
    optimal_length: int | None
    blocked: int
    contacts: int
    timeouts: int
    sim_time: float
    wall_time: float


class Filming:
    """The tick hook that films a world: every 1/fps of simulated time it renders a frame with the trail driven so
    far, writes it and hands it to the observers that take frames (``on_frame``, e.g. the MCAP recorder)."""

    def __init__(self, world: MujocoWorld, out_path: str | Path, camera: str, fps: float, width: int, height: int,
                 observers: Sequence[Any] = ()) -> None:
        self.world, self.camera, self.fps = world, camera, fps
        self.renderer = FrameRenderer(world.model, width, height)
        self.writer = VideoWriter(out_path, fps)
        self.trail = Trail()
        self.frame_observers = [o for o in observers if hasattr(o, "on_frame")]
        self._next = world.data.time

    def __call__(self) -> None:
        x, y, _ = self.world.controller.pose()
        self.trail.add(x, y)
        if self.world.data.time + 1e-9 >= self._next:
            frame = self.frame()
            self.writer.write(frame)
            for observer in self.frame_observers:
                observer.on_frame(frame)
            self._next += 1.0 / self.fps

    def frame(self) -> np.ndarray:
        return self.renderer.render(self.world.data, self.camera, self.trail.points)

    def hold(self, seconds: float) -> None:
        """Repeat the current picture for `seconds` of video (not handed to observers: nothing happens in it)."""
        last = self.frame()
        for _ in range(round(seconds * self.fps)):
            self.writer.write(last)

    def close(self, keep: bool = True) -> None:
        self.writer.close(keep)
        self.renderer.close()


@dataclass
class _Tally:
    episode_return: float = 0.0
    steps: int = 0
    blocked: int = 0
    timeouts: int = 0


def _drive(env: AGVEnv, actor: Actor, obs: np.ndarray, info: dict[str, Any], observers: Sequence[RunObserver],
           progress: bool) -> tuple[_Tally, dict[str, Any]]:
    """Act until the episode ends, reporting every step to `observers` as training does; the last `info`."""
    tally, done = _Tally(), False
    bar = tqdm(total=env.max_steps, unit="move", desc=f"render {env.layout.name or 'map'}", disable=not progress,
               leave=False)
    while not done:
        action = actor(obs, info)
        next_obs, reward, terminated, truncated, info = observed_step(env, action, obs, 0, observers)
        tally.steps += 1
        tally.episode_return += reward
        tally.blocked += int(info["blocked"])
        tally.timeouts += int(info["timeout"])
        done = terminated or truncated
        obs = next_obs
        bar.update(1)
        bar.set_postfix(cell=str(info["cell"]), sim=f"{info['sim_time']:.1f}s")
    bar.close()
    return tally, info


def render_episode(
    policy: ActingPolicy | Literal["optimal"],
    layout: Layout,
    out_path: str | Path,
    camera: str = "chase",
    fps: float = 30.0,
    observers: Sequence[RunObserver] = (),
    *,
    mode: str = "greedy",
    seed: int = 0,
    width: int = 640,
    height: int = 480,
    physics: PhysicsConfig | None = None,
    max_steps: int | None = None,
    progress: bool = True,
) -> EpisodeVideo:
    """Drive one episode of `layout` on the physical AGV and write it as an mp4.

    `policy` is a trained policy (acting in `mode`, "greedy" or "softmax", with an rng seeded by `seed`) or
    "optimal".  `observers` see every step like in training (a recorder can log the same episode), and those with
    an ``on_frame(frame)`` method every video frame; they are not closed here.  `max_steps` caps the episode (the
    MDP's map-size cap by default).
    """
    if camera not in CAMERAS:
        raise ValueError(f"camera must be one of {', '.join(CAMERAS)}, got {camera!r}")
    if not fps > 0:
        raise ValueError(f"fps must be positive, got {fps}")
    mdp_settings = dict(getattr(policy, "mdp", None) or {})
    if max_steps is not None:
        mdp_settings["max_steps"] = max_steps
    env = AGVEnv(layout, world="mujoco", mdp_config=MDPConfig(**mdp_settings),
                 world_options={"config": physics, "camera": camera})
    actor = make_actor(policy, layout, mode, np.random.default_rng(seed))
    t0 = time.perf_counter()
    try:
        obs, info = env.reset(seed=seed)
        world: MujocoWorld = env.world
        filming = Filming(world, out_path, camera, fps, width, height, observers)
        world.controller.tick_hooks.append(filming)
        completed = False
        try:
            filming()  # the first frame, at rest on the start cell
            for observer in observers:
                observer.on_episode_start(0, env)
            tally, info = _drive(env, actor, obs, info, observers, progress)
            filming.hold(END_HOLD_S)
            summary = EpisodeSummary(0, tally.episode_return, tally.steps, bool(info["success"]),
                                     info["optimal_length"], info["collisions"],
                                     {"contacts": info["contacts_total"], "sim_time": info["sim_time"],
                                      "timeouts": tally.timeouts})
            for observer in observers:
                observer.on_episode_end(summary)
            completed = True
        finally:
            world.controller.tick_hooks.remove(filming)
            filming.close(keep=completed)
        return EpisodeVideo(filming.writer.path, filming.writer.frames, fps, tally.steps, bool(info["success"]),
                            len(info["path"]) - 1, info["optimal_length"], tally.blocked,
                            int(info["contacts_total"]), tally.timeouts, float(info["sim_time"]),
                            time.perf_counter() - t0)
    finally:
        env.close()
