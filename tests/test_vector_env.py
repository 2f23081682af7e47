"""`GridVectorEnv` is `AGVEnv` N times over: random action sequences replayed through it and through gymnasium's
SyncVectorEnv of AGVEnvs give the same observations, rewards, flags and infos, in every autoreset mode, for every
observation kind (paper, lidar, local) and extension, reward reading (Manhattan and geodesic r1), fixed and random
tasks, maps of one size and of mixed sizes."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode, SyncVectorEnv
from hypothesis import given, settings
from hypothesis import strategies as st
from strategies import layouts

import agv_mujoco  # noqa: F401  (registers the ids)
from agv_mujoco.envs.agv_env import AGVEnv
from agv_mujoco.envs.mdp import MDPConfig
from agv_mujoco.envs.vector_env import GridVectorEnv
from agv_mujoco.maps.layout import Layout
from agv_mujoco.maps.specs import LayoutSource

INFO_KEYS = ("step", "optimal_length", "collisions", "success", "blocked")


@st.composite
def map_sources(draw):
    """One fixed layout, several layouts of different sizes (one drawn per episode), or a generator spec."""
    kind = draw(st.sampled_from(["one", "mixed", "generator"]))
    if kind == "one":
        return draw(layouts())
    if kind == "mixed":
        return LayoutSource("mixed", layouts=tuple(draw(st.lists(layouts(), min_size=2, max_size=4))))
    return draw(st.sampled_from(["random:5x7", "random:9x6:0.3", "warehouse:12x14"]))


mdp_configs = st.builds(
    MDPConfig,
    observation=st.sampled_from(["paper", "paper", "lidar", "local"]),
    observation_extension=st.sampled_from(["none", "offset", "position"]),
    distance=st.sampled_from(["manhattan", "geodesic"]),
    blocked_stays=st.booleans(),
    rho=st.sampled_from(["divide", "multiply", "none"]),
    step_penalty=st.sampled_from(["constant", "linear"]),
    max_steps=st.one_of(st.none(), st.integers(3, 25)),
)


def assert_same_step(vec, ref, n: int) -> None:
    """One step's (obs, reward, terminated, truncated, info) of both envs, field by field."""
    (obs, reward, term, trunc, info), (r_obs, r_reward, r_term, r_trunc, r_info) = vec, ref
    np.testing.assert_array_equal(obs, r_obs)
    np.testing.assert_array_equal(reward, r_reward)
    np.testing.assert_array_equal(term, r_term)
    np.testing.assert_array_equal(trunc, r_trunc)
    for i in range(n):
        assert tuple(info["cell"][i]) == r_info["cell"][i]
        assert tuple(info["goal"][i]) == r_info["goal"][i] and tuple(info["start"][i]) == r_info["start"][i]
        for key in INFO_KEYS:
            assert bool(info.get(f"_{key}", np.zeros(n, bool))[i]) == bool(r_info.get(f"_{key}", np.zeros(n, bool))[i])
            if r_info.get(f"_{key}", np.zeros(n, bool))[i]:
                assert info[key][i] == r_info[key][i], key
        np.testing.assert_array_equal(info["action_mask"][i], r_info["action_mask"][i])
        if r_info.get("_reward_terms", np.zeros(n, bool))[i]:
            terms = info["reward_terms"]
            assert {k: float(v[i]) for k, v in terms.to_dict().items()} == r_info["reward_terms"][i].to_dict()
    final = r_info.get("_final_obs", np.zeros(n, bool))
    np.testing.assert_array_equal(info.get("_final_obs", np.zeros(n, bool)), final)
    for i in np.flatnonzero(final):
        np.testing.assert_array_equal(info["final_obs"][i], r_info["final_obs"][i])
        assert tuple(info["final_info"]["cell"][i]) == r_info["final_info"]["cell"][i]
        np.testing.assert_array_equal(info["final_info"]["action_mask"][i], r_info["final_info"]["action_mask"][i])


@given(
    map_sources(),
    mdp_configs,
    st.sampled_from(["fixed", "random"]),
    st.sampled_from(list(AutoresetMode)),
    st.integers(1, 4),
    st.integers(0, 2**16),
    st.data(),
)
@settings(max_examples=60, deadline=None)
def test_vector_env_replays_agvenv_exactly(source, config, task, mode, n, seed, data) -> None:
    vec = GridVectorEnv(n, map=source, mdp_config=config, task=task, autoreset_mode=mode)
    ref = SyncVectorEnv([lambda: AGVEnv(map=source, mdp_config=config, task=task)] * n, autoreset_mode=mode)
    (obs, info), (r_obs, r_info) = vec.reset(seed=seed), ref.reset(seed=seed)
    np.testing.assert_array_equal(obs, r_obs)
    assert [tuple(c) for c in info["cell"]] == list(r_info["cell"])
    steps = data.draw(st.lists(st.lists(st.integers(0, 3), min_size=n, max_size=n), min_size=1, max_size=80))
    for actions in steps:
        out, r_out = vec.step(np.array(actions)), ref.step(np.array(actions))
        assert_same_step(out, r_out, n)
        np.testing.assert_array_equal(vec.action_masks(), out[4]["action_mask"])
        ended = out[2] | out[3]
        if mode == AutoresetMode.DISABLED and ended.any():
            (obs, info), (r_obs, r_info) = (
                vec.reset(options={"reset_mask": ended}),
                ref.reset(options={"reset_mask": ended}),
            )
            np.testing.assert_array_equal(obs, r_obs)
    assert vec.observation_space.contains(out[0])


def test_make_vec_builds_the_numpy_vector_env() -> None:
    envs = gym.make_vec(
        "agv_mujoco/GridAGV-v0",
        num_envs=5,
        map="random:8x8",
        task="random",
        mdp_config=MDPConfig(observation_extension="position"),
    )
    assert isinstance(envs.unwrapped, GridVectorEnv)
    assert envs.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    assert envs.single_observation_space.shape == (10,) and envs.observation_space.shape == (5, 10)
    assert envs.action_space == gym.spaces.MultiDiscrete([4] * 5)
    obs, _ = envs.reset(seed=3)
    for _ in range(30):
        obs, reward, terminated, truncated, info = envs.step(envs.action_space.sample())
    assert envs.observation_space.contains(obs) and reward.dtype == np.float64 and info["cell"].shape == (5, 2)
    same_step = gym.make_vec("agv_mujoco/GridAGV-v0", num_envs=2, autoreset_mode=AutoresetMode.SAME_STEP)
    assert same_step.metadata["autoreset_mode"] == AutoresetMode.SAME_STEP


def test_episodes_given_at_reset_replace_the_draw() -> None:
    """What batched evaluation relies on: options["layouts"] puts the chosen episodes in the chosen sub-envs."""
    small, large = Layout.from_text("S.\n.G\n"), Layout.from_text("S...\n....\n...G\n")
    envs = GridVectorEnv(3, map="paper-10", autoreset_mode=AutoresetMode.DISABLED)
    envs.reset(seed=0)
    _, info = envs.reset(options={"reset_mask": np.array([False, True, True]), "layouts": [small, large]})
    assert info["start"].tolist() == [[0, 0]] * 3 and info["goal"].tolist() == [[9, 9], [1, 1], [2, 3]]
    assert info["optimal_length"].tolist() == [18, 2, 5]
    # the larger map grew the canvas; the smaller one still refuses moves off its own edge
    _, _, _, _, info = envs.step(np.array([1, 3, 3]))
    _, _, _, _, info = envs.step(np.array([1, 3, 3]))
    assert info["cell"].tolist() == [[2, 0], [0, 1], [0, 2]] and info["blocked"].tolist() == [False, True, False]


def test_bad_arguments_are_refused() -> None:
    with pytest.raises(ValueError, match="grid worlds only"):
        GridVectorEnv(2, world="mujoco")
    with pytest.raises(ValueError, match="num_envs"):
        GridVectorEnv(0)
    envs = GridVectorEnv(2)
    envs.reset(seed=0)
    with pytest.raises(ValueError, match="actions must be 2 integers"):
        envs.step(np.array([1]))
    with pytest.raises(ValueError, match=r"actions must be 0\.\.3"):
        envs.step(np.array([1, 4]))
    with pytest.raises(ValueError, match="layouts"):
        envs.reset(options={"layouts": [Layout.from_text("S.\n.G\n")]})
