"""The grid worlds of a batch of training runs stepped as one `GridVectorEnv`, sub-env k being run k's env.

Why: a batched learner (`runs.training.train_many`) ticks all its runs at once, and K `AGVEnv.step` calls plus
their Python around them were ~0.35-0.6 ms of a K = 16 tick on the paper's map; one vectorised step of 16 grid
worlds costs ~0.14 ms (docs/results/speed.md, "Many seeds in one process").

What keeps every run's files those of its own `AGVEnv` (the batched == alone guarantee, tests/test_training.py):
- `GridVectorEnv` is `AGVEnv` N times over, observation for observation and reward for reward
  (tests/test_vector_env.py);
- sub-env k draws its episodes from run k's own env generator, the object itself (`GridVectorEnv.draw_from`): the
  one the run's env was seeded with (and a resumed run restored), and the one its checkpoint saves;
- autoreset is off: an ended episode is reset only when the caller says so, after the run has written its episode
  and checkpoint, which is when a run's own env resets (so the generator state a checkpoint saves is the same).

A run that has left the batch keeps its sub-env (a vector env has a fixed size): it is stepped with action 0 and
restarted when its episode ends, drawing from a generator nothing reads any more.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from gymnasium.vector import AutoresetMode

from agv_mujoco.envs.agv_env import TaskMode
from agv_mujoco.envs.mdp import MDPConfig
from agv_mujoco.envs.vector_env import GridVectorEnv

FINAL_INFO = ("success", "optimal_length", "collisions")
"""What a run's episode row needs of an ended episode's last info."""


class SharedGridEnvs:
    """K grid envs of one map, task mode and MDP, each drawing from its own generator; `slots` address them."""

    def __init__(self, map_spec: str, mdp_config: MDPConfig, task: TaskMode,
                 rngs: Sequence[np.random.Generator]) -> None:
        self.envs = GridVectorEnv(len(rngs), map_spec, mdp_config, task, AutoresetMode.DISABLED)
        self.envs.draw_from(rngs)
        self.obs, info = self.envs.reset()
        """Every sub-env's current observation ``[K, obs_dim]``."""
        self.masks = info["action_mask"]
        """Every sub-env's current action mask ``[K, A]``."""
        self._actions = np.zeros(len(rngs), dtype=np.int64)
        self._ended = np.zeros(len(rngs), dtype=bool)

    def step(self, slots: np.ndarray, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray,
                                                                    list[dict[int, dict[str, Any]]], np.ndarray]:
        """Step every sub-env, ``actions[j]`` for sub-env ``slots[j]`` (the others take action 0): the transitions'
        next observations, rewards and terminated flags for `slots` as ``[len(slots), 1, ...]`` arrays (an ended
        episode's last observation), per slot its ended episode's final info (``{0: info}``) or ``{}``, and the
        next states' action masks ``[len(slots), 1, A]``.  The ended sub-envs wait for `restart`."""
        self._actions[:] = 0
        self._actions[slots] = actions
        next_obs, rewards, terminated, truncated, info = self.envs.step(self._actions)
        self.obs, self.masks = next_obs, info["action_mask"]
        self._ended = terminated | truncated
        finals = [{0: {key: info[key][slot] for key in FINAL_INFO}} if self._ended[slot] else {}
                  for slot in slots.tolist()]
        return next_obs[slots, None], rewards[slots, None], terminated[slots, None], finals, self.masks[slots, None]

    def restart(self) -> None:
        """Start the next episode in every sub-env whose episode ended on the last step."""
        if self._ended.any():
            reset_obs, reset_info = self.envs.reset(options={"reset_mask": self._ended})
            self.obs[self._ended] = reset_obs[self._ended]
            self.masks = reset_info["action_mask"]
            self._ended[:] = False
