"""`RecordingWrapper`: record any loop that drives the env through gymnasium's API, with no observer plumbing.

The wrapper sees observations, actions, rewards, reward terms and info; what only the agent knows (Q-values, ε, τ)
it records when the loop says so with `annotate(...)` before the step they belong to.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from agv_mujoco.envs.observers import EpisodeSummary, observed_step
from agv_mujoco.recording.metadata import open_recorder
from agv_mujoco.recording.recorder import McapRecorder


class RecordingWrapper(gym.Wrapper):
    """Record every episode of `env` to `recorder` (a `McapRecorder`, or a path to open one at with
    `open_recorder`, which records the command line and package versions).

    Episodes are numbered from 0 in reset order.  An episode that is reset (or closed) before it terminates is
    still summarised, with ``extra["interrupted"] = True``.  Closing the wrapper closes a recorder it opened.
    """

    def __init__(self, env: gym.Env, recorder: McapRecorder | str | Path) -> None:
        super().__init__(env)
        self._owns_recorder = not isinstance(recorder, McapRecorder)
        self.recorder = open_recorder(recorder) if self._owns_recorder else recorder
        self._episode = -1
        self._obs: np.ndarray | None = None
        self._return = 0.0
        self._info: dict[str, Any] = {}
        self._in_flight = False
        self._annotation: dict[str, Any] = {}

    def annotate(self, *, q_values: Any = None, epsilon: float | None = None, tau: float | None = None) -> None:
        """Attach the agent's view (Q-values of the 4 actions, ε, τ) to the next `step`."""
        self._annotation = {"q_values": None if q_values is None else np.array(q_values, dtype=float),
                            "epsilon": epsilon, "tau": tau}

    def reset(self, **kwargs: Any):
        self._end_episode(interrupted=True)
        obs, info = self.env.reset(**kwargs)
        self._episode += 1
        self._obs, self._info, self._return, self._in_flight = obs, info, 0.0, True
        self._annotation = {}
        self.recorder.on_episode_start(self._episode, self.env)
        return obs, info

    def step(self, action: Any):
        if not self._in_flight:
            raise gym.error.ResetNeeded("call reset() before step() on a recorded env")
        obs, reward, terminated, truncated, info = observed_step(self.env, action, self._obs, self._episode,
                                                                 [self.recorder], **self._annotation)
        self._return += float(reward)
        self._annotation = {}
        self._obs, self._info = obs, info
        if terminated or truncated:
            self._end_episode(interrupted=False)
        return obs, reward, terminated, truncated, info

    def close(self) -> None:
        self._end_episode(interrupted=True)
        if self._owns_recorder:
            self.recorder.close()
        super().close()

    def _end_episode(self, interrupted: bool) -> None:
        if not self._in_flight:
            return
        self._in_flight = False
        info = self._info
        self.recorder.on_episode_end(EpisodeSummary(
            episode=self._episode, episode_return=self._return, steps=int(info.get("step", 0)),
            success=bool(info.get("success", False)), optimal_length=info.get("optimal_length"),
            collisions=int(info.get("collisions", 0)), extra={"interrupted": True} if interrupted else {}))
