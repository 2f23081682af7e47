"""Eq. 3 for a whole fleet at once: `agv_mujoco.envs.mdp.reward`, which runs on arrays, over every AGV's move.

The fleet keeps the single-AGV MDP: each AGV's reward is exactly what `mdp.reward` gives for its own move (the test
suite checks the two agree term by term), computed in one vectorised call for hundreds of AGVs.
"""

from __future__ import annotations

import numpy as np

from agv_mujoco.envs import mdp


def fleet_rewards(previous: np.ndarray, current: np.ndarray, goals: np.ndarray, blocked: np.ndarray,
                  step: int, rows: int, cols: int, config: mdp.MDPConfig) -> np.ndarray:
    """Eq. 3 per AGV; cells and goals are (N, 2) row/column arrays, `step` the 1-based step index.  The fleet
    rewards the Manhattan distance (it keeps no per-goal distance fields)."""
    if config.distance != "manhattan":
        raise ValueError(f"the fleet rewards the Manhattan distance only, got distance={config.distance!r}")
    terms = mdp.reward((previous[:, 0], previous[:, 1]), (current[:, 0], current[:, 1]), (goals[:, 0], goals[:, 1]),
                       blocked, step, (rows, cols), config)
    return np.broadcast_to(terms.total, blocked.shape).astype(np.float64)
