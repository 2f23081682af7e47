"""What one episode did, step by step, and where a grid episode and a physical episode of the same task part ways.

`TraceObserver` is a `RunObserver`, so the traces come from the evaluation loop itself (`evaluation.evaluate`), not
from a copy of it.  `first_divergence` compares two traces of one task.  Because both worlds feed the same MDP
(docs/explanation/architecture.md, "One MDP, two worlds") and the policy is deterministic given its observations and
rng, the two episodes can only part where the physical world reports something the grid does not: a different sensed
neighbour, or a move that ended elsewhere.  The cause blamed is the physical event that explains it:

- "timeout" / "contact": the last controller timeout or shelf contact before the divergent step, or on it when the
  observation still agreed there (the move itself went wrong); a disturbed AGV is the reason its later sensing or
  cell differs, so the event wins over its symptom;
- "sensing": no such event, but the rangefinders reported other neighbour values than the map;
- "motion": no such event and the same observation, yet the move ended in another cell (pose drift);
- "policy": the same observation gave another action, which means the acting is not deterministic (a bug).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from agv_mujoco.envs.observers import EpisodeSummary, StepEvent
from agv_mujoco.maps.layout import Cell

if TYPE_CHECKING:
    from agv_mujoco.envs.agv_env import AGVEnv

CAUSES = ("sensing", "timeout", "contact", "motion", "policy")


@dataclass
class StepRecord:
    """One step: the observation acted on, the action, the true cell where the AGV ended, and the physical figures of
    the move (empty on the grid).  `ranges` are the raw rangefinder readings behind `obs` (physical world only)."""

    cell_before: Cell
    obs: tuple[float, ...]
    action: int
    cell: Cell
    blocked: bool
    wall_s: float
    physics: dict[str, Any] = field(default_factory=dict)
    ranges: list[float] | None = None


@dataclass
class Trace:
    """The steps of one episode in one world."""

    world: str
    start: Cell
    steps: list[StepRecord] = field(default_factory=list)
    success: bool = False
    dynamic: dict[str, Any] | None = None
    """With moving obstacles: the episode's contacts, near misses, closest approach and distance driven."""

    @property
    def path(self) -> list[Cell]:
        """The cells visited, start included; a blocked move adds none (as the env's `info["path"]`)."""
        return [self.start, *(s.cell for s in self.steps if not s.blocked)]

    def figures(self) -> dict[str, Any]:
        """Success, steps, blocked moves and, for the physical world, the per-move physics figures over the moves
        that were executed (a blocked move does not drive, so it would dilute every mean with zeros)."""
        out: dict[str, Any] = {"success": self.success, "steps": len(self.steps),
                               "blocked": sum(s.blocked for s in self.steps)}
        if self.dynamic is not None:
            out["dynamic"] = self.dynamic
        if self.world != "mujoco":
            return out
        moved = [s for s in self.steps if not s.blocked]
        position = [s.physics["pose_error"][0] for s in moved]
        heading = [s.physics["pose_error"][1] for s in moved]
        estimate = [s.physics["odometry_error"][0] for s in moved if "odometry_error" in s.physics]
        out.update({
            "estimate_error_mean_m": _mean(estimate),
            "estimate_error_max_m": max(estimate, default=None),
            "belief_off_map": sum(s.physics.get("belief") == "off_map" for s in self.steps),
            "belief_in_shelf": sum(s.physics.get("belief") == "in_shelf" for s in self.steps),
            "contacts": sum(int(s.physics["contacts"]) for s in self.steps),
            "timeouts": sum(bool(s.physics["timeout"]) for s in self.steps),
            "pose_error_mean_m": _mean(position),
            "pose_error_max_m": max(position, default=None),
            "heading_error_mean_deg": _mean(heading),
            "heading_error_max_deg": max(heading, default=None),
            "sim_time_per_move_s": _mean([s.physics["move_time"] for s in moved]),
            "wall_time_per_move_s": _mean([s.wall_s for s in moved]),
            "sim_time_s": float(sum(s.physics["move_time"] for s in self.steps)),
            "wall_s": float(sum(s.wall_s for s in self.steps)),
        })
        return out


def _mean(values: list[float]) -> float | None:
    return float(np.mean(values)) if values else None


class TraceObserver:
    """Builds the `Trace` of each episode from the loop's events; `trace` is the episode in progress or last."""

    def __init__(self) -> None:
        self.trace: Trace | None = None
        self._env: AGVEnv | None = None
        self._cell: Cell = (0, 0)
        self._ranges: list[float] | None = None
        self._clock = 0.0

    def on_episode_start(self, episode: int, env: AGVEnv) -> None:
        self._env = env
        self._cell = env.world.true_cell
        self.trace = Trace(env.world_name, self._cell)
        self._ranges = self._read_ranges()
        self._clock = time.perf_counter()

    def _read_ranges(self) -> list[float] | None:
        ranges = getattr(self._env.world, "ranges", None)
        return ranges() if ranges is not None else None

    def on_step(self, event: StepEvent) -> None:
        now = time.perf_counter()
        info = event.info
        physics = {k: info[k] for k in ("move_time", "pose_error", "contacts", "timeout", "odometry_error", "belief")
                   if k in info}
        cell = tuple(info["true_cell"])  # what physically happened: the paths compared are the true ones
        self.trace.dynamic = info.get("dynamic")
        self.trace.steps.append(StepRecord(self._cell, tuple(float(v) for v in event.obs), int(event.action), cell,
                                           bool(info["blocked"]), now - self._clock, physics, self._ranges))
        self._cell = cell
        self._ranges = self._read_ranges()  # what the next observation was computed from
        self._clock = now

    def on_episode_end(self, summary: EpisodeSummary) -> None:
        self.trace.success = bool(summary.success)

    def close(self) -> None:
        """Nothing to release."""


@dataclass(frozen=True)
class Divergence:
    """The first step (1-based, as the env counts) at which the two episodes differ, and why."""

    step: int
    cause: str
    cause_step: int
    """The step of the blamed event: earlier than `step` for a timeout or contact that disturbed the AGV before."""
    grid: dict[str, Any]
    mujoco: dict[str, Any]

    def to_dict(self) -> dict[str, Any]:
        return {"step": self.step, "cause": self.cause, "cause_step": self.cause_step, "grid": self.grid,
                "mujoco": self.mujoco}


def _view(record: StepRecord) -> dict[str, Any]:
    view = {"cell": list(record.cell_before), "sensed": [int(v) for v in record.obs[2:6]], "action": record.action,
            "cell_after": list(record.cell), "blocked": record.blocked}
    if record.ranges is not None:
        view["ranges"] = [round(r, 4) for r in record.ranges]
    return view


def first_divergence(grid: Trace, mujoco: Trace) -> Divergence | None:
    """Where `mujoco` first departs from `grid` (see the module doc), or None when every shared step agrees."""
    last_event: tuple[int, str] | None = None
    for index, (g, m) in enumerate(zip(grid.steps, mujoco.steps, strict=False)):
        step = index + 1
        event = "timeout" if m.physics.get("timeout") else "contact" if m.physics.get("contacts") else None
        if g.obs != m.obs:  # seen before this step's move: only an earlier event can explain it
            cause_step, cause = last_event or (step, "sensing")
        else:
            if event is not None:
                last_event = (step, event)
            if g.action == m.action and g.cell == m.cell and g.blocked == m.blocked:
                continue
            cause_step, cause = last_event or (step, "policy" if g.action != m.action else "motion")
        return Divergence(step, cause, cause_step, _view(g), _view(m))
    return None
