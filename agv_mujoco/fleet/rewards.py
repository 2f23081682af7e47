"""Eq. 3 for a whole fleet at once: `agv_mujoco.mdp.reward` evaluated on arrays.

The fleet keeps the single-AGV MDP: each AGV's reward is exactly what `mdp.reward` gives for its own move (the test
suite checks the two agree term by term).  It exists only because calling the scalar function for hundreds of AGVs
every step would cost more than the whole vectorised step.
"""

from __future__ import annotations

import numpy as np

from agv_mujoco.mdp import MDPConfig


def fleet_rewards(previous: np.ndarray, current: np.ndarray, goals: np.ndarray, blocked: np.ndarray,
                  step: int, rows: int, cols: int, config: MDPConfig) -> np.ndarray:
    """Eq. 3 per AGV; cells and goals are (N, 2) row/column arrays, `step` the 1-based step index."""
    gained = np.abs(previous - goals).sum(axis=1) - np.abs(current - goals).sum(axis=1)
    r1 = np.where(gained > 0, config.closer_reward * gained, config.not_closer_reward)
    r2 = np.where((current == goals).all(axis=1), config.goal_reward, config.not_goal_reward)
    r3 = np.where(blocked, config.collision_reward, 0.0)
    r4 = config.step_reward * (step if config.step_penalty == "linear" else 1)
    raw = r1 + r2 + r3 + r4
    rho = float(rows + cols)
    if config.rho == "divide":
        return raw / rho
    if config.rho == "multiply":
        return raw * rho
    return raw
