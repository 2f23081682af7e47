"""The hook through which training, evaluation, rendering and transfer report what happens, step by step.

Loops call a list of `RunObserver`s; recorders (MCAP), progress displays and tests implement the protocol.  The
loops stay ignorant of what is done with the data, and a recorder needs no knowledge of any loop.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

from agv_mujoco.mdp import RewardTerms

if TYPE_CHECKING:
    from agv_mujoco.env import AGVEnv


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


class RunObserver(Protocol):
    def on_episode_start(self, episode: int, env: AGVEnv) -> None: ...

    def on_step(self, event: StepEvent) -> None: ...

    def on_episode_end(self, summary: EpisodeSummary) -> None: ...

    def close(self) -> None: ...
