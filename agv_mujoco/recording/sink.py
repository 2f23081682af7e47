"""What a recording profile is: a `Sink` the recorder hands the run to, event by event.

`recorder.McapRecorder` is the one `RunObserver` that records: it keeps the log clock, notices new maps and
episodes, samples the physical AGV every few wheel-controller ticks, defers writes to the episode's end and
closes the file on exit and on SIGTERM.  What the messages look like is the sink's business: `FoxgloveSink`
(Foxglove's schemas, the default profile) and `Ros2Sink` (ROS 2 messages in CDR, ``--profile ros2``).  Both get the
same events at the same log times, and build the same RL records (`step_record`, `episode_record`).
"""

from __future__ import annotations

import json
from abc import ABC, abstractmethod
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from agv_mujoco.envs.observers import EpisodeSummary, StepEvent
from agv_mujoco.maps.layout import Layout
from agv_mujoco.recording.sensors import SensorMount
from agv_mujoco.recording.telemetry import SAMPLE_WIDTH, MotionSample
from agv_mujoco.recording.topics import AgvNamespace

SCENE_EVERY_S = 10.0
"""Log seconds between re-sends of the map and the scene within an episode (besides one at every episode start),
so a player that looks back only a little, or a live client that just connected, still finds the world."""

Pose2D = tuple[float, float, float]
"""(x, y, yaw) in the world frame: metres, radians."""


@dataclass(frozen=True)
class EpisodeStart:
    """What a sink needs to open an episode's stretch of the log."""

    episode: int
    layout: Layout
    new_layout: bool
    """The map or the task differs from the last episode's (a new scene is due)."""
    agv: AgvNamespace
    agvs: Sequence[AgvNamespace]
    """Every AGV namespace seen so far in this log, `agv` included (a transfer log has two)."""
    pose: Pose2D
    telemetry: Mapping[str, Any] | None
    """The physical AGV's first sample (None on the grid, whose pose comes from the cell)."""
    estimate: Pose2D | None
    """The AGV's own pose estimate at the start, where its odometry is on."""
    rangefinders: Sequence[SensorMount]
    wheels: tuple[float, float] | None
    """(wheel radius, track) in metres of the physical AGV, to turn wheel speeds into a body twist."""
    rangefinder_range: float | None = None
    """How far the rangefinders see (m): a reading of -1 means nothing within it."""
    obstacles: tuple[Any, Any] | None = None
    """The moving obstacles of the episode, where the world has them: ((B,) kinds, `worlds.dynamic.geometry`'s
    PERSON or FORKLIFT, and (B, 2) half extents in metres)."""


class Sink(ABC):
    """One recording profile's writer (module doc).  Every `ns` is a log time from the recorder's clock."""

    live: Any = None
    """A live server sharing the sink's channels (Foxglove only)."""

    @property
    def watched(self) -> bool:
        """A live client watches: the recorder then writes as things happen instead of at the episode's end."""
        return False

    def publishing(self) -> bool:
        """Whether messages are wanted at all (a live-only view without a client wants none)."""
        return True

    wants_estimate = False
    """Whether the sink records the AGV's own pose estimate (the recorder then samples it with each pose)."""

    @abstractmethod
    def obstacles(self, ns: int, xy: Any, yaw: Any) -> None:
        """The moving obstacles ((B, 2) positions, (B,) yaws) with each pose, where the world has them
        (`EpisodeStart.obstacles` says what they are)."""

    @property
    @abstractmethod
    def failed(self) -> bool:
        """A write to the file failed (a full or failing disk): nothing more is written to it."""

    @abstractmethod
    def failure(self, exc: BaseException) -> Exception | None:
        """`exc`, raised by a call that wrote, as the `WriteError` naming the log when the disk caused it, else
        None (`mcap_file.McapFile.failure`)."""

    @abstractmethod
    def write_metadata(self, name: str, values: Mapping[str, Any]) -> None: ...

    @abstractmethod
    def attach(self, ns: int, name: str, media_type: str, data: bytes) -> None: ...

    @abstractmethod
    def open_rl_channels(self, state_dim: int, observation: str) -> None:
        """The step and episode records' channels, before the first episode (`topics.step_schema`)."""

    @abstractmethod
    def begin_episode(self, ns: int, start: EpisodeStart) -> None:
        """The episode's first messages: the world when due, the AGV's sensor frames and its first pose."""

    @abstractmethod
    def pose(self, ns: int, x: float, y: float, yaw: float) -> None:
        """The AGV on the grid (no wheels, no estimate)."""

    @abstractmethod
    def motion(self, ns: int, sample: MotionSample, estimate: Pose2D | None) -> None:
        """The physical AGV at one moment: pose, wheel commands and encoders, and its estimate if wanted."""

    def motions(self, ns: Sequence[int], samples: Sequence[float], estimates: Sequence[float] | None) -> None:
        """Many motion samples in a row, held flat as the recorder takes them (one list of numbers rather than a
        tuple per sample): n log times, n `MotionSample`s one after the other (`SAMPLE_WIDTH` numbers each) and,
        where sampled, n estimates (x, y, yaw) likewise.  By default each goes to `motion`."""
        for i, at in enumerate(ns):
            estimate = None if estimates is None else tuple(estimates[3 * i:3 * i + 3])
            self.motion(at, tuple(samples[SAMPLE_WIDTH * i:SAMPLE_WIDTH * (i + 1)]), estimate)

    @abstractmethod
    def rays(self, ns: int, ranges: Sequence[float]) -> None:
        """The rangefinders' readings at a cell arrival (metres, -1 nothing hit), in `EpisodeStart.rangefinders`
        order."""

    @abstractmethod
    def lidar_mount(self, ns: int, mount: SensorMount) -> None:
        """The LiDAR's place on the AGV, known from the episode's first scan, before that scan is written."""

    @abstractmethod
    def scan(self, ns: int, scan: Any, yaw: float) -> None:
        """A LiDAR sweep (`maps.scan.Scan`-like) with the AGV's yaw as published at that moment."""

    @abstractmethod
    def step(self, ns: int, record: Mapping[str, Any]) -> None:
        """One `step_record`."""

    @abstractmethod
    def end_episode(self, ns: int, record: Mapping[str, Any]) -> None:
        """One `episode_record`, after the episode's last step."""

    @abstractmethod
    def frame(self, ns: int, jpeg: bytes, width: int, height: int, camera: Any) -> None:
        """A JPEG camera frame; `camera` (a `camera.CameraPose`) places and calibrates it, None where unknown."""

    @abstractmethod
    def flush(self) -> None:
        """Close the chunk in progress and hand it to the OS."""

    @abstractmethod
    def close(self) -> None:
        """Finish the file (summary, index) and give it its name."""


def jsonable(value: Any) -> Any:
    """`json.dumps` fallback for what loops put in summaries: numpy scalars and arrays, tuples, dataclasses."""
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    if hasattr(value, "to_dict"):
        return value.to_dict()
    return str(value)


_ENCODER = json.JSONEncoder(separators=(",", ":"), default=jsonable)
"""One encoder for every record: `json.dumps` with any non-default option builds a new encoder per call (11 µs
instead of 7 µs for a step record)."""


def dumps(record: Mapping[str, Any]) -> bytes:
    """A record as compact JSON bytes (numpy values included)."""
    return _ENCODER.encode(record).encode()


def metadata_values(values: Mapping[str, Any]) -> dict[str, str]:
    """MCAP metadata values are strings: others are stored as JSON."""
    return {str(k): v if isinstance(v, str) else json.dumps(v, default=jsonable) for k, v in values.items()}


def _floats(values: Any) -> list[float] | None:
    if values is None:
        return None
    return values.tolist() if isinstance(values, np.ndarray) else [float(v) for v in values]


def step_record(event: StepEvent) -> dict[str, Any]:
    """The `/rl/step` record (`topics.step_schema`) of one step."""
    terms = event.terms  # read field by field: dataclasses.asdict deep-copies and costs 6 µs a step
    up, down, left, right = np.asarray(event.next_obs)[2:6].tolist()
    return {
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
    }


def episode_record(summary: EpisodeSummary) -> dict[str, Any]:
    """The `/rl/episode` record (`topics.EPISODE_JSON_SCHEMA`) of one episode."""
    return {
        "episode": summary.episode,
        "return": float(summary.episode_return),
        "steps": int(summary.steps),
        "success": bool(summary.success),
        "optimal_length": summary.optimal_length,
        "collisions": int(summary.collisions),
        "extra": summary.extra,
    }
