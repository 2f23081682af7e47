"""The learners: one DQN core (`DQNLearner`) whose variants are configuration, five presets, replay buffers,
exploration schedules, and the checkpoint format, whose networks load into a plain torch module (`plain_module`).

    policy = agv_mujoco.agents.load_policy("policies/bper-paper10.pt")
    action = policy.act(obs, "greedy", rng, action_mask=info["action_mask"])
"""

from __future__ import annotations

from agv_mujoco.agents.dqn import DQNConfig, DQNLearner
from agv_mujoco.agents.encoders import register_encoder
from agv_mujoco.agents.plain import PlainQNetwork, plain_module
from agv_mujoco.agents.policy import Policy, load_policy
from agv_mujoco.agents.presets import PRESETS, preset

__all__ = ["PRESETS", "DQNConfig", "DQNLearner", "PlainQNetwork", "Policy", "load_policy", "plain_module", "preset",
           "register_encoder"]
