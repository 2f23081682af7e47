"""The learners: one DQN core (`DQNLearner`) whose variants are configuration, five presets, replay buffers,
exploration schedules, and the checkpoint format.

    policy = agv_mujoco.agents.load_policy("policies/bper-paper10.pt")
    action = policy.act(obs, "greedy", rng)
"""

from __future__ import annotations

from agv_mujoco.agents.dqn import DQNConfig, DQNLearner
from agv_mujoco.agents.policy import Policy, load_policy
from agv_mujoco.agents.presets import PRESETS, preset

__all__ = ["PRESETS", "DQNConfig", "DQNLearner", "Policy", "load_policy", "preset"]
