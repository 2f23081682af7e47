"""What a fleet run is judged by: throughput, conflicts, deadlocks, task times against the shortest path.

Definitions (docs/explanation/fleet.md repeats them beside the figures):

- **throughput**: tasks completed (an AGV reaching its current goal) per 100 steps, and per simulated hour with one
  step lasting `step_seconds` (the nominal time of one cell move of the physical AGV).
- **conflicts**: requests refused because of another AGV, split into vertex, swap and rotation
  (`agv_mujoco.fleet.conflicts`).  **Bumps** are moves into shelves or walls.
- **deadlock**: an AGV that has not come closer to its goal than its best distance so far for `window` consecutive
  steps (default: rows + cols of the map, longer than any detour a planner needs in an aisle).  Each such spell counts
  once; `global_deadlocks` counts spells in which no AGV at all made progress for the window.
- **task time ratio**: for each completed task, steps taken over the single-AGV shortest path from where the task was
  handed out; 1.0 means the fleet never slowed the AGV down.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class FleetMetrics:
    """Running totals of a fleet run; `update` is called once per step."""

    n: int
    window: int
    steps: int = 0
    tasks: int = 0
    vertex: int = 0
    swap: int = 0
    rotation: int = 0
    bumps: int = 0
    moves: int = 0
    deadlocks: int = 0
    global_deadlocks: int = 0
    task_steps: list[int] = field(default_factory=list)
    task_optimal: list[int] = field(default_factory=list)

    def __post_init__(self) -> None:
        self.best = np.full(self.n, np.iinfo(np.int64).max, dtype=np.int64)
        self.since_progress = np.zeros(self.n, dtype=np.int64)
        self.since_any_progress = 0
        self.task_began = np.zeros(self.n, dtype=np.int64)
        self.optimal = np.zeros(self.n, dtype=np.int64)

    def start_tasks(self, agvs: np.ndarray, distances: np.ndarray) -> None:
        """New tasks handed out to `agvs`, each `distances` moves from its goal."""
        self.task_began[agvs] = self.steps
        self.optimal[agvs] = distances
        self.best[agvs] = distances
        self.since_progress[agvs] = 0

    def update(self, resolution, arrived: np.ndarray, distances: np.ndarray) -> None:
        """One step: its conflict resolution, which AGVs arrived at their goal, and every AGV's distance to the goal
        it was heading for during the step."""
        self.steps += 1
        self.vertex += int(resolution.vertex.sum())
        self.swap += int(resolution.swap.sum())
        self.rotation += int(resolution.rotation.sum())
        self.bumps += int(resolution.bumped.sum())
        self.moves += int(resolution.moved.sum())
        progress = (distances < self.best) | arrived
        self.best = np.minimum(self.best, distances)
        self.since_progress = np.where(progress, 0, self.since_progress + 1)
        self.deadlocks += int((self.since_progress == self.window).sum())
        self.since_any_progress = 0 if progress.any() else self.since_any_progress + 1
        self.global_deadlocks += int(self.since_any_progress == self.window)
        done = np.flatnonzero(arrived)
        self.tasks += len(done)
        self.task_steps.extend((self.steps - self.task_began[done]).tolist())
        self.task_optimal.extend(self.optimal[done].tolist())

    @property
    def conflicts(self) -> int:
        return self.vertex + self.swap + self.rotation

    def report(self, step_seconds: float) -> dict:
        """The figures of docs/explanation/fleet.md as a JSON-ready dict."""
        steps = max(self.steps, 1)
        taken = np.asarray(self.task_steps, dtype=float)
        optimal = np.asarray(self.task_optimal, dtype=float)
        ratio = taken[optimal > 0] / optimal[optimal > 0]
        return {
            "steps": self.steps,
            "agvs": self.n,
            "tasks_completed": self.tasks,
            "throughput_per_100_steps": 100.0 * self.tasks / steps,
            "throughput_per_hour": 3600.0 * self.tasks / (steps * step_seconds),
            "step_seconds": step_seconds,
            "collisions": {"vertex": self.vertex, "swap": self.swap, "rotation": self.rotation,
                           "total": self.conflicts},
            "conflicts_per_1000_agv_steps": 1000.0 * self.conflicts / (steps * self.n),
            "bumps": self.bumps,
            "moves": self.moves,
            "deadlocks": self.deadlocks,
            "global_deadlocks": self.global_deadlocks,
            "deadlock_window": self.window,
            "mean_task_steps": float(taken.mean()) if len(taken) else None,
            "mean_task_optimal": float(optimal.mean()) if len(optimal) else None,
            "mean_task_time_ratio": float(ratio.mean()) if len(ratio) else None,
        }
