"""Every baseline by name: the one place that knows them all (`agents.baselines` on the static map,
`agents.dynamic_baselines` and `agents.dynamic_oracle` among moving obstacles), what each knows beyond the
observation, and the untrained network, which is a baseline too.  It stands above the modules that define them:
were the registry in `agents.baselines`, that module and the ones built on its `Baseline` would import each other.
"""

from __future__ import annotations

from agv_mujoco.agents.baselines import AStarBaseline, Baseline, Bug2Baseline, MappingBaseline, RandomBaseline
from agv_mujoco.agents.dqn import DQNConfig
from agv_mujoco.agents.dynamic_baselines import (
    DirectionalWaitBaseline,
    ReplanBaseline,
    ReservationBaseline,
    StopWaitBaseline,
)
from agv_mujoco.agents.dynamic_oracle import OracleBaseline, SeenOracleBaseline
from agv_mujoco.agents.network import QNetwork
from agv_mujoco.agents.policy import Policy
from agv_mujoco.envs.mdp import MDPConfig, observation_dim
from agv_mujoco.maps.layout import N_ACTIONS, action_names

BASELINES: dict[str, type[Baseline]] = {
    cls.name: cls for cls in (RandomBaseline, Bug2Baseline, MappingBaseline, AStarBaseline, StopWaitBaseline,
                              DirectionalWaitBaseline, ReplanBaseline, ReservationBaseline, OracleBaseline,
                              SeenOracleBaseline)
}
"""The baselines `make_baseline` builds, by name."""
BASELINE_NAMES = ("random", "untrained", "bug2", "mapping", "astar", "stop_wait", "directional_wait", "replan",
                  "reservations", "oracle", "oracle_seen")
BASELINE_USES = {name: "loop memory: the AGV's own cell" if name == "untrained" else BASELINES[name].uses
                 for name in BASELINE_NAMES}
"""What each baseline knows beyond the observation, for every table that shows it."""


def make_baseline(name: str, mdp: MDPConfig | None = None) -> Baseline:
    """A baseline by name (not ``untrained``, which is a `Policy`: see `untrained_policy`)."""
    if name not in BASELINES:
        raise ValueError(f"unknown baseline {name!r}; choose one of {', '.join(BASELINE_NAMES)}")
    return BASELINES[name](mdp)


def untrained_policy(mdp: MDPConfig, config: DQNConfig | None = None, seed: int = 0,
                     actions: int = N_ACTIONS) -> Policy:
    """The `untrained` baseline: the learner's network with fresh weights, acting by the learner's rules; evaluate
    it with ``loop_memory=True`` (the baseline is defined with it). `actions` 5 adds the wait of a world with moving
    obstacles, as a policy trained there has."""
    config = config or DQNConfig(mask_blocked=True)
    network = QNetwork(config.net_spec(observation_dim(mdp), actions), members=1, seeds=[seed])
    return Policy.of(network.member_state_dict(0), network.spec, config, mdp.to_dict(), config.tau_start,
                     {"baseline": "untrained", "seed": seed}, action_names(actions))
