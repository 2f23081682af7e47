"""The hook through which training, evaluation, rendering and transfer report what happens, step by step.

Loops call a list of `RunObserver`s; recorders (MCAP), progress displays and tests implement the protocol.  The
loops stay ignorant of what is done with the data, and a recorder needs no knowledge of any loop.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Protocol

import gymnasium as gym
import numpy as np

from agv_mujoco.envs.mdp import RewardTerms

if TYPE_CHECKING:
    from agv_mujoco.envs.agv_env import AGVEnv


@dataclass
class StepEvent:
    """One env step as the acting loop saw it. `q_values`, `epsilon` and `tau` are None where they do not apply."""

    episode: int
    step: int
    obs: np.ndarray
    action: int
    reward: float
    terms: RewardTerms
    terminated: bool
    truncated: bool
    next_obs: np.ndarray
    info: dict[str, Any]
    q_values: np.ndarray | None = None
    epsilon: float | None = None
    tau: float | None = None


@dataclass
class EpisodeSummary:
    episode: int
    episode_return: float
    steps: int
    success: bool
    optimal_length: int | None
    collisions: int
    extra: dict[str, Any] = field(default_factory=dict)


def observed_step(env: gym.Env, action: int, obs: np.ndarray, episode: int, observers: Sequence[RunObserver],
                  q_values: np.ndarray | None = None, epsilon: float | None = None, tau: float | None = None):
    """`env.step(action)` reported to every observer as a `StepEvent`; returns env.step's five values.

    The one place the acting loops (training, evaluation, rendering, the recording wrapper) turn a step into an
    event, so an observer sees the same record whichever loop ran.  The step index is the env's own count.
    """
    next_obs, reward, terminated, truncated, info = env.step(action)
    if observers:
        event = StepEvent(episode, int(info["step"]), obs, int(action), float(reward), info["reward_terms"],
                          bool(terminated), bool(truncated), next_obs, info, q_values, epsilon, tau)
        for observer in observers:
            observer.on_step(event)
    return next_obs, reward, terminated, truncated, info


class RunObserver(Protocol):
    def on_episode_start(self, episode: int, env: AGVEnv) -> None: ...

    def on_step(self, event: StepEvent) -> None: ...

    def on_episode_end(self, summary: EpisodeSummary) -> None: ...

    def close(self) -> None: ...


class EpisodeProgress:
    """A progress bar that moves at each episode end, with the success rate so far: an observer, so a loop with no
    bar of its own (evaluation) gets one without knowing about terminals."""

    def __init__(self, total: int, description: str, unit: str = "task") -> None:
        from tqdm import tqdm

        self.bar = tqdm(total=total, desc=description, unit=unit, dynamic_ncols=True, leave=False)
        self.successes = 0

    def on_episode_start(self, episode: int, env: AGVEnv) -> None:
        pass

    def on_step(self, event: StepEvent) -> None:
        pass

    def on_episode_end(self, summary: EpisodeSummary) -> None:
        self.successes += bool(summary.success)
        self.bar.update(1)
        self.bar.set_postfix(success=f"{self.successes / self.bar.n:.3f}")

    def close(self) -> None:
        self.bar.close()
