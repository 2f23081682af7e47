"""The five algorithms the paper compares, as `DQNConfig`s of the one learner (Section 4, Figure 10, Table 4).

Every preset shares Table 1 (gamma, Adam 1e-3, 128x3 network, batch 32, target sync 100, buffer 2000, start at
> 256) and the epsilon schedule of Eq. 9; they differ only in what the paper names them after.  A preset is the
starting value of a training config's learner (and, where `PRESET_MDP` has one, of its MDP): a config file or
``--set learner.KEY=VALUE`` changes fields of it (`agv_mujoco.runs.training.TrainConfig`).
"""

from __future__ import annotations

from agv_mujoco.agents.dqn import DQNConfig
from agv_mujoco.envs.mdp import MDPConfig

PRESETS: dict[str, DQNConfig] = {
    "dqn": DQNConfig(algo="dqn"),
    "ddqn": DQNConfig(algo="ddqn", double=True),
    "dueling": DQNConfig(algo="dueling", dueling=True),
    "per": DQNConfig(algo="per", replay="prioritized"),
    "bper": DQNConfig(algo="bper", replay="prioritized", exploration="hybrid"),
}
"""bper = prioritized replay (Eq. 5) + the hybrid epsilon/Boltzmann selection (Eq. 8) with adaptive tau (Eq. 10);
the paper adds neither double targets nor a dueling head to it."""

PRESETS["generalist"] = DQNConfig(
    algo="generalist", double=True, dueling=True, mask_blocked=True, gamma=0.7, lr=5e-4, hidden=(128, 128),
    batch_size=64, buffer_size=50_000, target_sync=250, learning_starts=1000, eps_decay=0.99, eps_min=0.3,
    eps_floor_episodes=50, eps_final=0.1,
)
"""Beyond the paper (docs/explanation/generalist.md): one policy for unseen layouts.  A short horizon (gamma 0.7) with
 the geodesic reward makes Q rank "which neighbour lies on a shortest path", which the local window shows;
at gamma 0.99 the values (~25) swamp the action gaps (~0.5) and the greedy policy oscillates."""

PRESET_MDP: dict[str, MDPConfig] = {
    "generalist": MDPConfig(observation="memory", distance="geodesic", revisit_reward=-25.0, visit_decay=0.8,
                            rho="none", closer_reward=1.0, not_closer_reward=-1.0, goal_reward=10.0,
                            not_goal_reward=0.0, collision_reward=-1.0, step_reward=-0.1, max_steps=150),
}
"""The MDP a preset trains under where it is not the paper's (`MDPConfig()`; a run's own `mdp` settings go over
it, `preset_mdp`): the generalist sees the window of its own
memory (the map its LiDAR has drawn this episode and the cells it has stood on, `agv_mujoco.envs.memory`), is rewarded
in shortest-path distance and pays for re-entering cells it has stood on (`revisit_reward`, which its visit
channel shows: without it the network ignores the channel and still loops).  The charge is -25 x (1 - 0.8^n):
- at least 5 on the first re-entry (n = 1), as -10 x (1 - 0.5^n) was: the geodesic r1 differs by at most 2 between
  two moves, so at -1 a move along the guessed shortest path outbid leaving the AGV's own trail and a dead end's
  2-cycle stayed the greedy choice; at >= 5 the AGV re-enters a cell only when every open move does, and then the
  least-visited one, close to the order of a depth-first search;
- and still growing after many visits (9.0, 12.2, 16.8, 22.3 at n = 2, 3, 5, 10), where 1 - 0.5^n reads ~1 from
  n = 5 on: with the charge saturated, a 2-cycle between two cells stood on dozens of times cost no more per step
  than any other way through visited cells, and at gamma 0.7 the network, which sees no further than its window,
  kept it forever (every maze failure of the -10 policy).  A charge that keeps growing makes the cycle's cells
  dearer than their less-visited neighbours, which is what node counting needs to leave every dead end.
Its episodes stop at 150 steps so failed ones do not flood the replay buffer (evaluation uses the default cap).
docs/explanation/generalist.md says why each setting was chosen."""


def preset(name: str, **overrides) -> DQNConfig:
    """A preset with some fields replaced, e.g. ``preset("bper", mask_blocked=True)``."""
    check_preset(name)
    return DQNConfig.from_dict(PRESETS[name].to_dict() | overrides)


def preset_mdp(name: str) -> MDPConfig:
    """The MDP preset `name` trains under (`PRESET_MDP`, else the paper's)."""
    check_preset(name)
    return PRESET_MDP.get(name, MDPConfig())


def check_preset(name: str) -> None:
    if name not in PRESETS:
        raise ValueError(f"unknown algorithm {name!r}; choose one of {', '.join(PRESETS)}")
