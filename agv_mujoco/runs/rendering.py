"""H.264 videos of the physical AGV driving a policy, that explain themselves.

`render_episode` runs one episode of the MuJoCo env and samples a frame every 1/fps of *simulated* time from the
wheel controller's tick hook, so the video plays at the AGV's real speed however long each move takes to compute.
Each frame (worlds/mujoco/frames.py) shows the driven trail, the planned shortest path, a start disc and the goal
disc, a heading arrow over the AGV and the four rangefinder rays to what they hit; with `overlay` a text panel says
the step, the action being driven, the four sensed neighbour values, the last reward and the successes so far, so a
looping policy reads as looping rather than frozen.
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
from PIL import Image, ImageDraw
from tqdm import tqdm

from agv_mujoco.core import signals
from agv_mujoco.core.atomic import write_errors
from agv_mujoco.envs.agv_env import AGVEnv, TaskMode
from agv_mujoco.envs.mdp import MDPConfig
from agv_mujoco.envs.observers import EpisodeSummary, RunObserver, observed_step
from agv_mujoco.maps.layout import ACTION_NAMES, Layout
from agv_mujoco.maps.planning import distance_field, optimal_action, shortest_path
from agv_mujoco.runs.evaluation import LoopMemory
from agv_mujoco.worlds.mujoco.frames import FrameRenderer, Marks

CAMERAS = ("chase", "top", "split")
"""Views: the chase camera, the whole map from above, or both side by side (top left, chase right)."""
TRAIL_STEP = 0.05
"""Metres between trail points: fine enough to look continuous, few enough for thousands of moves."""
SENSED_NAMES = {-1: "shelf", 0: "free", 1: "goal"}
END_HOLD_S = 1.0
"""Seconds the last frame is held at the end of a video, so a viewer sees where the AGV stopped."""
PANEL_WIDTH = 230
"""Pixels of the overlay's black box, enough for its longest line (~175 px in PIL's default font)."""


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


class Trail:
    """A path (the one the AGV drove, or the planned one) as a polyline that keeps only its corners. A point that
    continues the last segment's straight line moves that segment's end; any other point starts a new segment once
    it is `TRAIL_STEP` from the last point (closer ones are the jitter of a turn in place). Primitives drive straight
    lines, so the trail keeps about one point per turn, and drawing it stays cheap (each segment is a geom the CPU
    renderer has to set up and shade)."""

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
    or killed render never leaves a half-written video under the name the user asked for.  ffmpeg writes the file
    itself and says nothing (its own messages would reach the user's terminal); a disk that fills or fails under it
    is one `WriteError` naming the video (`agv_mujoco.core.atomic`)."""

    def __init__(self, path: str | Path, fps: float) -> None:
        self.path = Path(path)
        self._partial = self.path.with_name(f".{self.path.name}.partial{self.path.suffix}")
        with write_errors(self.path):
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._writer = imageio.get_writer(str(self._partial), fps=fps, codec="libx264", pixelformat="yuv420p",
                                              macro_block_size=8, ffmpeg_log_level="quiet")
        self.frames = 0

    def write(self, frame: np.ndarray) -> None:
        # Deferred: a SIGINT or SIGTERM raised inside imageio-ffmpeg's frame write makes it kill ffmpeg (its
        # generator treats any BaseException so), and the mp4 loses its index; held back, it ends the run after
        # the frame, and `close` finishes the file.
        with signals.deferred(), write_errors(self.path):
            self._writer.append_data(frame)
            self.frames += 1  # before the held signal is raised: the frame is in the file

    def close(self, keep: bool = True) -> None:
        """Finish the file and give it its name, or (`keep` False) delete it."""
        with signals.deferred():
            try:
                with write_errors(self.path):
                    self._writer.close()
                if keep:
                    os.replace(self._partial, self.path)
            finally:  # renamed, deleted, or not finished (then not whole): no partial stays behind
                self._partial.unlink(missing_ok=True)


class ActingPolicy(Protocol):
    """A trained policy (`agv_mujoco.agents.load_policy`)."""

    def act(self, obs: np.ndarray, mode: str, rng: np.random.Generator,
            action_mask: np.ndarray | None = None) -> int: ...


Actor = Callable[[np.ndarray, dict[str, Any]], int]


def make_actor(policy: ActingPolicy | Literal["optimal"], layout: Layout, mode: str,
               rng: np.random.Generator, loop_memory: bool = False) -> Actor:
    """An (obs, info) -> action function: a policy acting on the observation, or for "optimal" the BFS planner
    acting on the true cell (the reference every path length is measured against). `loop_memory` makes a greedy
    policy take the least-tried action in a cell seen before (`evaluation.LoopMemory`; it uses the AGV's own cell)."""
    if policy == "optimal":
        goal_distances = distance_field(layout.obstacles, layout.goal)

        def optimal(obs: np.ndarray, info: dict[str, Any]) -> int:
            action = optimal_action(layout.obstacles, goal_distances, info["cell"])
            if action is None:
                raise RuntimeError(f"no optimal action from {info['cell']}: the AGV is off every shortest path")
            return action

        return optimal
    if loop_memory:
        memory = LoopMemory(1, layout.shape)

        def least_tried(obs: np.ndarray, info: dict[str, Any]) -> int:
            allowed = policy.allowed(info["action_mask"])
            return int(memory.choose(np.array([info["cell"]]), policy.q_values(obs)[None],
                                     None if allowed is None else allowed[None])[0])

        return least_tried
    return lambda obs, info: int(policy.act(obs, mode, rng, action_mask=info["action_mask"]))


@dataclass(frozen=True)
class EpisodeVideo:
    """What `render_episode` produced: the file and the figures of its episodes (summed over them; `path_length`
    and `optimal_length` are the last episode's)."""

    path: Path
    frames: int
    fps: float
    steps: int
    success: bool
    """Every episode reached its goal."""
    episodes: int
    successes: int
    path_length: int
    optimal_length: int | None
    blocked: int
    contacts: int
    timeouts: int
    sim_time: float
    wall_time: float


class Overlay:
    """The text panel of a frame: what the policy saw and did. `status` is updated by the acting loop before and
    after every step; the frames in between show the move being driven."""

    def __init__(self) -> None:
        self.step = 0
        self.action: int | None = None
        self.sensed: tuple[int, ...] = ()
        self.reward: float | None = None
        self.successes = 0
        self.episodes = 0
        self._panel: tuple[tuple[tuple[str, ...], int], np.ndarray] | None = None

    def lines(self) -> list[str]:
        action = "-" if self.action is None else ACTION_NAMES[self.action]
        reward = "-" if self.reward is None else f"{self.reward:+.2f}"
        sensed = " ".join(f"{name[0].upper()}:{SENSED_NAMES.get(int(v), str(v))}"
                          for name, v in zip(ACTION_NAMES, self.sensed, strict=False))
        return [f"step {self.step}  action {action}  reward {reward}",
                f"sensed {sensed}",
                f"success {self.successes}/{self.episodes}"]

    def draw(self, frame: np.ndarray) -> np.ndarray:
        """Paint the panel into the top left corner of `frame` and return it. The panel is opaque (white text on a
        black box), so it is the same picture whatever lies under it: it is drawn once per distinct text and
        copied into every frame (the text changes once per step, a frame comes 1/fps apart)."""
        key = tuple(self.lines()), frame.shape[1]
        if self._panel is None or self._panel[0] != key:
            self._panel = key, self._draw_panel(*key)
        panel = self._panel[1][: frame.shape[0]]
        frame[: panel.shape[0], : panel.shape[1]] = panel
        return frame

    @staticmethod
    def _draw_panel(lines: tuple[str, ...], frame_width: int) -> np.ndarray:
        """The black box, `PANEL_WIDTH` px wide (or the frame's width), and the lines in white; widened to the text
        should a line be longer than the box, so that no letter is ever drawn over the scene."""
        pen = ImageDraw.Draw(Image.new("RGB", (1, 1)))
        text_right = max(pen.textbbox((4, 2 + 11 * k), line)[2] for k, line in enumerate(lines))
        image = Image.new("RGB", (min(frame_width, max(PANEL_WIDTH + 1, text_right + 1)), 5 + 11 * len(lines)))
        pen = ImageDraw.Draw(image)
        for k, line in enumerate(lines):
            pen.text((4, 2 + 11 * k), line, fill=(255, 255, 255))
        return np.asarray(image)


class Filming:
    """The tick hook that films a world: every 1/fps of simulated time it renders a frame with the marks (trail,
    plan, start, heading, rays) and, unless `overlay` is off, the text panel, writes it and hands it to the
    observers that take frames (``on_frame``, e.g. the MCAP recorder)."""

    def __init__(self, world: MujocoWorld, out_path: str | Path, camera: str, fps: float, width: int, height: int,
                 observers: Sequence[Any] = (), overlay: bool = True) -> None:
        self.world, self.camera, self.fps = world, camera, fps
        self.views = ("top", "chase") if camera == "split" else (camera,)
        self.renderer_model = world.model
        self.renderer = FrameRenderer(world.model, width // len(self.views) * len(self.views), height)
        self.writer = VideoWriter(out_path, fps)
        self.trail = Trail()
        self.overlay = Overlay() if overlay else None
        self.planned: list[tuple[float, float]] = []
        self.start: tuple[float, float] | None = None
        self.frame_observers = [o for o in observers if hasattr(o, "on_frame")]
        self._next = world.data.time

    def new_episode(self) -> None:
        """A fresh trail, the episode's planned path and start; call after the env's reset."""
        layout, world = self.world.layout, self.world
        x, y, _ = world.controller.pose()
        self.start = (x, y)
        self.trail = Trail()
        planned = Trail()  # the shortest path's corners: one box per straight run, not per cell
        for cell in shortest_path(layout.obstacles, world.cell, layout.goal) or []:
            planned.add(*layout.centre(cell))
        self.planned = planned.points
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
        world = self.world
        marks = Marks(trail=self.trail.points, planned=self.planned, start=self.start,
                      start_radius=0.3 * world.layout.cell_size, heading=world.controller.pose(), rays=world.rays())
        frame = self.renderer.render_views(world.data, self.views, marks)
        return frame if self.overlay is None else self.overlay.draw(frame)

    def hold(self, seconds: float) -> None:
        """Repeat the current picture for `seconds` of video (not handed to observers: nothing happens in it)."""
        last = self.frame()
        for _ in range(round(seconds * self.fps)):
            self.writer.write(last)

    def close(self, keep: bool = True) -> None:
        try:
            self.writer.close(keep)
        finally:
            self.renderer.close()


@dataclass
class _Tally:
    episode_return: float = 0.0
    steps: int = 0
    blocked: int = 0
    timeouts: int = 0
    contacts: int = 0
    sim_time: float = 0.0


def _drive(env: AGVEnv, actor: Actor, obs: np.ndarray, info: dict[str, Any], observers: Sequence[RunObserver],
           progress: bool, overlay: Overlay | None = None) -> tuple[_Tally, dict[str, Any]]:
    """Act until the episode ends, reporting every step to `observers` as training does (and to the `overlay`
    before and after it); the last `info`."""
    tally, done = _Tally(), False
    bar = tqdm(total=env.max_steps, unit="move", desc=f"render {env.layout.name or 'map'}", disable=not progress,
               leave=False)
    while not done:
        action = actor(obs, info)
        if overlay is not None:
            overlay.step, overlay.action, overlay.sensed = tally.steps + 1, action, tuple(env.world.sense())
        next_obs, reward, terminated, truncated, info = observed_step(env, action, obs, 0, observers)
        if overlay is not None:
            overlay.reward = float(reward)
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
    layout: Layout | str,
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
    overlay: bool = True,
    episodes: int = 1,
    task: TaskMode = "fixed",
    loop_memory: bool = False,
) -> EpisodeVideo:
    """Drive `episodes` episodes of `layout` (a Layout or a map spec) on the physical AGV and write them as one mp4.

    `policy` is a trained policy (acting in `mode`, "greedy" or "softmax", with an rng seeded by `seed`; with
    `loop_memory` in greedy mode) or "optimal".  `task` "random" draws each episode's start and goal among the
    free cells (the env's rule).  `observers` see every step like in training (a recorder can log the same
    episodes), and those with an ``on_frame(frame)`` method every video frame; they are not closed here.
    `max_steps` caps each episode (the MDP's map-size cap by default).  `overlay` draws the text panel (the marks
    are always drawn); `camera` "split" puts the top view and the chase view side by side.
    """
    if camera not in CAMERAS:
        raise ValueError(f"camera must be one of {', '.join(CAMERAS)}, got {camera!r}")
    if not fps > 0:
        raise ValueError(f"fps must be positive, got {fps}")
    if episodes < 1:
        raise ValueError(f"episodes must be at least 1, got {episodes}")
    if loop_memory and (policy == "optimal" or mode != "greedy"):
        raise ValueError("loop memory is an option of a trained policy acting greedily")
    mdp_settings = dict(getattr(policy, "mdp", None) or {})
    if max_steps is not None:
        mdp_settings["max_steps"] = max_steps
    env = AGVEnv(layout, world="mujoco", mdp_config=MDPConfig(**mdp_settings), task=task,
                 world_options={"config": physics, "camera": "chase" if camera == "split" else camera})
    rng = np.random.default_rng(seed)
    t0 = time.perf_counter()
    total, successes, filming, completed = _Tally(), 0, None, False
    interrupted = False
    try:
        for episode in range(episodes):
            obs, info = env.reset(seed=seed if episode == 0 else None)
            world: MujocoWorld = env.world
            if filming is None:
                filming = Filming(world, out_path, camera, fps, width, height, observers, overlay)
                world.controller.tick_hooks.append(filming)
            elif filming.renderer_model is not world.model:
                raise ValueError("a video of several episodes needs one map: use a fixed map with --task random")
            filming.new_episode()
            for observer in observers:  # before the first frame: a recorder places it in this episode, with its pose
                observer.on_episode_start(episode, env)
            filming()  # the first frame, at rest on the start cell
            actor = make_actor(policy, env.layout, mode, rng, loop_memory)
            tally, info = _drive(env, actor, obs, info, observers, progress, filming.overlay)
            successes += bool(info["success"])
            if filming.overlay is not None:
                filming.overlay.episodes, filming.overlay.successes = episode + 1, successes
            filming.hold(END_HOLD_S)
            summary = EpisodeSummary(episode, tally.episode_return, tally.steps, bool(info["success"]),
                                     info["optimal_length"], info["collisions"],
                                     {"contacts": info["contacts_total"], "sim_time": info["sim_time"],
                                      "timeouts": tally.timeouts})
            for observer in observers:
                observer.on_episode_end(summary)
            total.steps += tally.steps
            total.blocked += tally.blocked
            total.timeouts += tally.timeouts
            total.contacts += int(info["contacts_total"])
            total.sim_time += float(info["sim_time"])
        completed = True
    except signals.Interrupted:
        interrupted = True  # the frames so far become the video: a user who stops a render keeps what it filmed
        raise
    finally:
        if filming is not None:
            env.world.controller.tick_hooks.remove(filming)
            filming.close(keep=completed or interrupted)
        env.close()
    return EpisodeVideo(filming.writer.path, filming.writer.frames, fps, total.steps, successes == episodes,
                        episodes, successes, len(info["path"]) - 1, info["optimal_length"], total.blocked,
                        total.contacts, total.timeouts, total.sim_time, time.perf_counter() - t0)
