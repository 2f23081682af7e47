"""The five algorithms the paper compares, as `DQNConfig`s of the one learner (Section 4, Figure 10, Table 4).

Every preset shares Table 1 (gamma, Adam 1e-3, 128x3 network, batch 32, target sync 100, buffer 2000, start at
> 256) and the epsilon schedule of Eq. 9; they differ only in what the paper names them after.
"""

from __future__ import annotations

from agv_mujoco.agents.dqn import DQNConfig

PRESETS: dict[str, DQNConfig] = {
    "dqn": DQNConfig(algo="dqn"),
    "ddqn": DQNConfig(algo="ddqn", double=True),
    "dueling": DQNConfig(algo="dueling", dueling=True),
    "per": DQNConfig(algo="per", replay="prioritized"),
    "bper": DQNConfig(algo="bper", replay="prioritized", exploration="hybrid"),
}
"""bper = prioritized replay (Eq. 5) + the hybrid epsilon/Boltzmann selection (Eq. 8) with adaptive tau (Eq. 10);
the paper adds neither double targets nor a dueling head to it."""


def preset(name: str, **overrides) -> DQNConfig:
    """A preset with some fields replaced, e.g. ``preset("bper", mask_blocked=True)``."""
    if name not in PRESETS:
        raise ValueError(f"unknown algorithm {name!r}; choose one of {', '.join(PRESETS)}")
    return DQNConfig.from_dict(PRESETS[name].to_dict() | overrides)
