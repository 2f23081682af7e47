"""`McapRecorder`: a `RunObserver` that writes a run to one MCAP file that Foxglove opens as it is.

It writes through foxglove-sdk, which encodes Foxglove's own schemas natively, into a private `foxglove.Context`,
so two recorders, or any other Foxglove logging in the process, never mix their channels.

A step only captures what it must (its log time, the event, the physical pose at that moment); the messages are
built and written in one burst when the episode ends.  Written step by step between the learner's updates, the
same work cost ~90 µs a step in training (cold caches), ~3x what the burst costs (docs/recording.md).

What makes the file survive a crash:

* the writer is flushed at every episode end, which closes the chunk in progress and hands it to the OS, so a
  SIGKILL loses at most the episode in flight (which is also all that is held in memory), and
  `agv inspect --salvage` recovers every episode before it;
* SIGTERM is turned into `SystemExit` (while any recorder is open, if nobody else handles it) and SIGINT is
  Python's `KeyboardInterrupt`; both unwind the loop, and an `atexit` hook closes whatever recorder is still open,
  so the file gets its summary section and index.
"""

from __future__ import annotations

import atexit
import io
import json
import signal
import threading
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

import foxglove
import numpy as np
from foxglove.channels import (
    CompressedImageChannel,
    FrameTransformChannel,
    GridChannel,
    LaserScanChannel,
    PoseInFrameChannel,
    SceneUpdateChannel,
)
from foxglove.mcap import MCAPCompression, MCAPWriteOptions
from foxglove.messages import CompressedImage, LaserScan

from agv_mujoco.layout import Layout
from agv_mujoco.observers import EpisodeSummary, StepEvent
from agv_mujoco.recording import scene, topics
from agv_mujoco.recording.clock import LogClock
from agv_mujoco.recording.telemetry import RANGEFINDER_ANGLES, Telemetry, scan_ranges, telemetry_source

if TYPE_CHECKING:
    from agv_mujoco.env import AGVEnv

GRID_STEP_S = 0.25
"""Log time of one grid step: the env's render rate (4 steps/s), so a grid run replays at the speed of its video."""

MAX_PENDING = 20_000
"""Deferred writes held before they are written anyway (without a flush), bounding memory in very long episodes."""

MOTION_HZ = 10.0
"""Pose, rangefinder and wheel samples per simulated second while the physical AGV moves (one move is ~1.3 s):
a dozen samples per move plays back smoothly in Foxglove; 20 Hz doubled the recorder's share of a physical
evaluation (scripts/bench_mcap.py)."""

_WRITE_OPTIONS = MCAPWriteOptions(compression=MCAPCompression.Zstd, compression_threads=0)
"""zstd on the calling thread: the default spawns a compression thread per core, which competes with the training
loop on a small machine; an episode's chunk is small, so compressing it inline is cheap."""

_TYPED_CHANNELS = {
    topics.MAP: GridChannel,
    topics.SCENE: SceneUpdateChannel,
    topics.TF: FrameTransformChannel,
    topics.POSE: PoseInFrameChannel,
    topics.RANGEFINDERS: LaserScanChannel,
    topics.CAMERA: CompressedImageChannel,
}


def _jsonable(value: Any) -> Any:
    """`json.dumps` fallback for what loops put in summaries: numpy scalars and arrays, tuples, dataclasses."""
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    if hasattr(value, "to_dict"):
        return value.to_dict()
    return str(value)


_ENCODER = json.JSONEncoder(separators=(",", ":"), default=_jsonable)
"""One encoder for every record: `json.dumps` with any non-default option builds a new encoder per call (11 µs
instead of 7 µs for a step record)."""


def _dumps(record: Mapping[str, Any]) -> bytes:
    return _ENCODER.encode(record).encode()


def _floats(values: Any) -> list[float] | None:
    if values is None:
        return None
    return values.tolist() if isinstance(values, np.ndarray) else [float(v) for v in values]


class McapRecorder:
    """Write a run (episodes of steps) as Foxglove channels, JSON RL records, metadata and attachments.

    Args:
        path: the .mcap file to write (replaced when `overwrite`, the default, as a rerun should).
        metadata: MCAP metadata records, name -> {key: value}; values that are not strings are stored as JSON.
        grid_step_s: log time per step where the world has no clock of its own (the grid).
        motion_hz: samples per simulated second during a physical move, taken from the wheel controller's tick
            hooks; 0 logs the physical channels once per step only.
        start_time_ns: log time of the first record; the wall clock by default, so Foxglove shows when it ran.
    """

    def __init__(
        self,
        path: str | Path,
        *,
        metadata: Mapping[str, Mapping[str, Any]] | None = None,
        grid_step_s: float = GRID_STEP_S,
        motion_hz: float = MOTION_HZ,
        start_time_ns: int | None = None,
        overwrite: bool = True,
    ) -> None:
        self.path = Path(path)
        self._context = foxglove.Context()
        self._writer = foxglove.open_mcap(self.path, allow_overwrite=overwrite, context=self._context,
                                          writer_options=_WRITE_OPTIONS)
        self._channels: dict[str, Any] = {}
        self._clock = LogClock(start_time_ns)
        self._grid_step_s = grid_step_s
        self._motion_period = 1.0 / motion_hz if motion_hz > 0 else 0.0
        self._hooks: list[Any] | None = None
        self._next_sample = 0.0
        self._env: AGVEnv | None = None
        self._episode = 0
        self._layout: Layout | None = None
        self._model: Any = None
        self._mjcf_hash: int | None = None
        self._sim_start = 0.0
        self._telemetry: Callable[[], Telemetry] | None = None
        self._data: Any = None
        self._pending: list[tuple[Callable[..., None], int, tuple[Any, ...]]] = []
        self._closed = False
        for name, values in (metadata or {}).items():
            self.write_metadata(name, values)
        _register(self)

    # -- RunObserver -----------------------------------------------------------------------------------------------
    def on_episode_start(self, episode: int, env: AGVEnv) -> None:
        """Called after `env.reset()`: the env holds the new episode's layout and the AGV at its start."""
        self._env = getattr(env, "unwrapped", env)
        self._episode = episode
        self._open_episode()

    def on_step(self, event: StepEvent) -> None:
        if self._env is None:
            raise RuntimeError("on_step before on_episode_start: the recorder needs the env to place the AGV")
        if self._telemetry is not None:
            telemetry = self._telemetry()
            ns = self._clock.at(telemetry["sim_time"] - self._sim_start)
        else:
            telemetry, ns = None, self._clock.at(event.step * self._grid_step_s)
        self._defer(self._write_step, ns, event, telemetry)

    def on_episode_end(self, summary: EpisodeSummary) -> None:
        self._detach_motion()
        self._drain()
        self._log_json(topics.EPISODE, {
            "episode": summary.episode,
            "return": float(summary.episode_return),
            "steps": int(summary.steps),
            "success": bool(summary.success),
            "optimal_length": summary.optimal_length,
            "collisions": int(summary.collisions),
            "extra": summary.extra,
        }, self._clock.last)
        self.flush()

    def close(self) -> None:
        """Finish the file (summary section, indexes). Safe to call twice, and called at exit if forgotten."""
        if self._closed:
            return
        self._detach_motion()
        self._drain()
        self._closed = True
        self._writer.close()
        _unregister(self)

    # -- extras for loops that have more to say ----------------------------------------------------------------------
    def write_metadata(self, name: str, values: Mapping[str, Any]) -> None:
        self._writer.write_metadata(name, {str(k): v if isinstance(v, str) else json.dumps(v, default=_jsonable)
                                           for k, v in values.items()})

    def on_frame(self, rgb: np.ndarray, quality: int = 85) -> None:
        """A camera frame (H x W x 3 uint8), JPEG-compressed (0.8 ms at 320x240), for renderers to pass on.

        It is stamped with the physical world's simulated time when there is one (a renderer samples frames
        mid-move), else with the time of the last step."""
        from PIL import Image

        buffer = io.BytesIO()
        Image.fromarray(np.asarray(rgb, dtype=np.uint8)).save(buffer, format="JPEG", quality=quality)
        data = getattr(getattr(self._env, "world", None), "data", None)
        ns = self._clock.last if data is None else self._clock.at(data.time - self._sim_start)
        self._defer(self._write_frame, ns, buffer.getvalue())

    def flush(self) -> None:
        """Close the chunk in progress and hand it to the OS: what is written so far survives a SIGKILL."""
        if not self._closed:
            self._writer.flush()

    def __enter__(self) -> McapRecorder:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- internals ---------------------------------------------------------------------------------------------------
    def _channel(self, topic: str) -> Any:
        channel = self._channels.get(topic)
        if channel is None:
            if topic in _TYPED_CHANNELS:
                channel = _TYPED_CHANNELS[topic](topic, context=self._context)
            else:
                name, _ = topics.JSON_SCHEMAS[topic]
                schema = foxglove.Schema(name=name, encoding="jsonschema", data=topics.json_schema_bytes(topic))
                channel = foxglove.Channel(topic, schema=schema, message_encoding="json", context=self._context)
            self._channels[topic] = channel
        return channel

    def _log_json(self, topic: str, record: Mapping[str, Any], ns: int) -> None:
        self._channel(topic).log(_dumps(record), log_time=ns)

    def _open_episode(self) -> None:
        """Start the episode's stretch of log time; publish the map, scene and MJCF when they changed."""
        self._detach_motion()
        self._drain()  # a loop that skipped on_episode_end still gets the last episode written
        ns = self._clock.begin_episode()
        env = self._env
        layout = env.layout
        previous = self._layout
        new_map = previous is None or previous.cell_size != layout.cell_size or not np.array_equal(
            previous.obstacles, layout.obstacles)
        if new_map or previous.goal != layout.goal:
            self._channel(topics.MAP).log(scene.map_grid(layout, ns), log_time=ns)
        if new_map or previous != layout:
            self._channel(topics.SCENE).log(scene.scene(layout, ns, with_shelves=new_map), log_time=ns)
        self._layout = layout
        mjcf = getattr(env.world, "mjcf_xml", None)
        model = getattr(env.world, "model", None)
        if callable(mjcf) and (model is None or model is not self._model):
            # The world keeps its compiled model while the map stays; writing the XML costs ~20 ms, so only a new
            # model gets a new attachment.
            self._model = model
            xml = mjcf()
            if hash(xml) != self._mjcf_hash:
                self._mjcf_hash = hash(xml)
                self._writer.attach(log_time=ns, create_time=ns, name=f"episode-{self._episode}.xml",
                                    media_type=topics.MJCF_MEDIA_TYPE, data=xml.encode())
        self._telemetry = telemetry_source(env.world)
        if self._telemetry is None:
            x, y = scene.cell_centre(layout.start, layout)
            self._log_pose(x, y, 0.0, ns)
        else:
            telemetry = self._telemetry()
            self._sim_start = telemetry["sim_time"]
            self._write_sample(ns, telemetry)
            self._attach_motion()

    def _attach_motion(self) -> None:
        self._detach_motion()
        hooks = getattr(getattr(self._env.world, "controller", None), "tick_hooks", None)
        if self._motion_period and isinstance(hooks, list):
            hooks.append(self._on_tick)
            self._hooks, self._data = hooks, self._env.world.data
            self._next_sample = self._sim_start + self._motion_period

    def _detach_motion(self) -> None:
        if self._hooks is not None:
            self._hooks.remove(self._on_tick)
            self._hooks = None

    def _on_tick(self) -> None:
        """A wheel-controller tick mid-move (50 per simulated second by default): sample the AGV when one is due."""
        if self._data.time + 1e-9 < self._next_sample:
            return
        telemetry = self._telemetry()
        sim_time = telemetry["sim_time"]
        self._next_sample = sim_time + self._motion_period
        self._defer(self._write_sample, self._clock.at(sim_time - self._sim_start), telemetry)

    # -- deferred writes: what a step captured, written at the episode's end -----------------------------------------
    def _defer(self, write: Callable[..., None], ns: int, *args: Any) -> None:
        self._pending.append((write, ns, args))
        if len(self._pending) >= MAX_PENDING:
            self._drain()

    def _drain(self) -> None:
        pending, self._pending = self._pending, []
        for write, ns, args in pending:
            write(ns, *args)

    def _write_step(self, ns: int, event: StepEvent, telemetry: Telemetry | None) -> None:
        if telemetry is None:
            x, y = scene.cell_centre(event.info["cell"], self._layout)
            self._log_pose(x, y, scene.ACTION_YAWS[event.action], ns)
        else:
            self._write_sample(ns, telemetry)
        terms = event.terms  # read field by field: dataclasses.asdict deep-copies and costs 6 µs a step
        up, down, left, right = np.asarray(event.next_obs)[2:6].tolist()
        self._log_json(topics.STEP, {
            "episode": event.episode,
            "step": event.step,
            "state": _floats(event.obs),
            "action": int(event.action),
            "q_values": _floats(event.q_values),
            "reward": float(event.reward),
            "terms": {"r1": terms.r1, "r2": terms.r2, "r3": terms.r3, "r4": terms.r4, "rho": terms.rho},
            "epsilon": event.epsilon,
            "tau": event.tau,
            "terminated": bool(event.terminated),
            "truncated": bool(event.truncated),
            "done": bool(event.terminated or event.truncated),
            "cell": list(event.info["cell"]),
            "neighbours": {"up": up, "down": down, "left": left, "right": right},
            "blocked": bool(event.info.get("blocked", False)),
        }, ns)

    def _write_sample(self, ns: int, telemetry: Telemetry) -> None:
        """The physical AGV at one moment: pose, rangefinders (`foxglove.LaserScan` in the AGV frame), wheels."""
        self._log_pose(telemetry["x"], telemetry["y"], telemetry["yaw"], ns)
        self._channel(topics.RANGEFINDERS).log(LaserScan(
            timestamp=scene.stamp(ns), frame_id=topics.AGV_FRAME, start_angle=RANGEFINDER_ANGLES[0],
            end_angle=RANGEFINDER_ANGLES[-1], ranges=scan_ranges(telemetry["rangefinders"])), log_time=ns)
        wheels = {"command": telemetry["wheel_commands"], "velocity": telemetry["wheel_velocities"],
                  "sim_time": telemetry["sim_time"]}
        self._log_json(topics.WHEELS, wheels, ns)

    def _write_frame(self, ns: int, jpeg: bytes) -> None:
        self._channel(topics.CAMERA).log(
            CompressedImage(timestamp=scene.stamp(ns), frame_id="camera", data=jpeg, format="jpeg"), log_time=ns)

    def _log_pose(self, x: float, y: float, yaw: float, ns: int) -> None:
        transform, pose = scene.agv_pose(x, y, yaw, ns)
        self._channel(topics.TF).log(transform, log_time=ns)
        self._channel(topics.POSE).log(pose, log_time=ns)


# -- process-wide safety net -----------------------------------------------------------------------------------------
_OPEN: set[McapRecorder] = set()
"""Open recorders, held strongly: one its owner forgot still gets its last episode written and closed at exit."""
_previous_sigterm: Any = None


def _exit_on_sigterm(signum: int, frame: object) -> None:
    raise SystemExit(128 + signum)


def _register(recorder: McapRecorder) -> None:
    global _previous_sigterm
    if not _OPEN and threading.current_thread() is threading.main_thread() \
            and signal.getsignal(signal.SIGTERM) is signal.SIG_DFL:
        _previous_sigterm = signal.signal(signal.SIGTERM, _exit_on_sigterm)
    _OPEN.add(recorder)


def _unregister(recorder: McapRecorder) -> None:
    global _previous_sigterm
    _OPEN.discard(recorder)
    if not _OPEN and _previous_sigterm is not None and threading.current_thread() is threading.main_thread():
        if signal.getsignal(signal.SIGTERM) is _exit_on_sigterm:
            signal.signal(signal.SIGTERM, _previous_sigterm)
        _previous_sigterm = None


@atexit.register
def _close_all() -> None:
    # Registered after foxglove's own shutdown hook (imported above), so it runs first: atexit is last-in first-out.
    for recorder in list(_OPEN):
        recorder.close()
