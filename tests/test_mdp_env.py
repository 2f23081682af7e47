"""The paper's MDP through gymnasium: Eq. 2 states and Eq. 3 rewards on random walks, spaces, checks, vector envs."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from hypothesis import given, settings
from hypothesis import strategies as st
from strategies import layouts

import agv_mujoco  # noqa: F401  (registers the ids)
from agv_mujoco.envs.agv_env import AGVEnv
from agv_mujoco.envs.mdp import MDPConfig, default_max_steps, manhattan
from agv_mujoco.maps.layout import Layout, LayoutError
from agv_mujoco.maps.planning import ACTION_DELTAS


def expected_state(layout: Layout, cell, goal) -> list[float]:
    """Eq. 2 written independently: x = column, y upwards, E_i = M(neighbour_i)."""
    px = np.sign(cell[1] - goal[1])
    py = np.sign((layout.rows - 1 - cell[0]) - (layout.rows - 1 - goal[0]))
    es = [layout.value((cell[0] + dr, cell[1] + dc)) for dr, dc in ACTION_DELTAS]
    return [px, py, *es]


@given(layouts(), st.lists(st.integers(0, 3), min_size=1, max_size=60), st.sampled_from(["fixed", "random"]))
@settings(max_examples=80, deadline=None)
def test_states_and_rewards_on_random_walks(layout, actions, task) -> None:
    env = AGVEnv(map=layout, task=task)
    obs, info = env.reset(seed=0)
    layout = env.layout
    rho = layout.rows + layout.cols
    assert env.observation_space.contains(obs)
    assert obs.tolist() == expected_state(layout, info["cell"], layout.goal)
    cell, blocked_moves, visited = info["cell"], 0, [info["cell"]]
    for action in actions:
        obs, reward, terminated, truncated, info = env.step(action)
        dr, dc = ACTION_DELTAS[action]
        target = (cell[0] + dr, cell[1] + dc)
        blocked = not layout.is_free(target)
        new = cell if blocked else target
        assert info["cell"] == new and info["blocked"] == blocked
        assert obs.tolist() == expected_state(layout, new, layout.goal)
        assert all(v in (-1, 0, 1) for v in obs)
        open_moves = [layout.is_free((new[0] + dr, new[1] + dc)) for dr, dc in ACTION_DELTAS]
        assert info["action_mask"].dtype == np.int8 and info["action_mask"].tolist() == open_moves
        np.testing.assert_array_equal(env.action_masks(), info["action_mask"])
        assert open_moves[env.action_space.sample(mask=info["action_mask"])]  # gymnasium's own mask convention
        t = info["reward_terms"]
        assert t.r1 == (1.0 if manhattan(new, layout.goal) < manhattan(cell, layout.goal) else -1.0)
        assert t.r2 == (50.0 if new == layout.goal else -1.0)
        assert t.r3 == (-5.0 if blocked else 0.0)
        assert t.r4 == -0.1
        assert reward == pytest.approx((t.r1 + t.r2 + t.r3 + t.r4) / rho)
        assert terminated == (new == layout.goal)
        blocked_moves += blocked
        visited += [] if blocked else [new]
        cell = new
        if terminated or truncated:
            break
    assert info["path"] == visited and info["collisions"] == blocked_moves


def test_reward_readings_are_configurable() -> None:
    layout = Layout.from_text("S..\n...\n..G\n")
    env = AGVEnv(map=layout, mdp_config=MDPConfig(rho="multiply", step_penalty="linear"))
    env.reset(seed=0)
    env.step(1)
    _, reward, *_, info = env.step(1)
    terms = info["reward_terms"]
    assert terms.r4 == pytest.approx(-0.2)  # -0.1 x step index 2
    assert reward == pytest.approx((terms.r1 + terms.r2 + terms.r3 + terms.r4) * 6)


def test_collision_can_end_the_episode() -> None:
    env = AGVEnv(map=Layout.from_text("S..\n...\n..G\n"), mdp_config=MDPConfig(blocked_stays=False))
    env.reset(seed=0)
    *_, terminated, truncated, info = env.step(0)
    assert terminated and info["blocked"] and info["cell"] == (0, 0)


def test_episode_caps() -> None:
    assert default_max_steps(10, 10) == 300 and default_max_steps(30, 30) == 1200
    env = AGVEnv(map="paper-30")
    env.reset(seed=0)
    assert env.max_steps == 1200
    env = AGVEnv(map=Layout.from_text("S.\n.G\n"), mdp_config=MDPConfig(max_steps=3))
    env.reset(seed=0)
    results = [env.step(0) for _ in range(3)]
    assert [r[3] for r in results] == [False, False, True] and not any(r[2] for r in results)


def test_reset_options_override_the_task() -> None:
    env = AGVEnv(map="paper-10")
    _, info = env.reset(seed=1, options={"start": (3, 3), "goal": (0, 1)})
    assert info["cell"] == (3, 3) and info["goal"] == (0, 1) and info["optimal_length"] == 5
    _, info = env.reset(options={"layout": "random:6x7"})
    assert env.layout.shape == (6, 7)
    with pytest.raises(LayoutError, match="start is on an obstacle"):
        env.reset(options={"start": (0, 2)})


def test_per_episode_layouts_are_seeded() -> None:
    def layouts_of(seed):
        env = AGVEnv(map="random:8x8")
        env.reset(seed=seed)
        first = env.layout
        env.reset()
        return first, env.layout

    a, b = layouts_of(3)
    assert a == layouts_of(3)[0] and b == layouts_of(3)[1] and a != b


def test_gymnasium_check_env_and_make() -> None:
    check_env(AGVEnv(map="paper-10"))
    check_env(AGVEnv(map="random:7x9", task="random"))
    env = gym.make("agv_mujoco/GridAGV-v0", map="paper-10", render_mode="ansi")
    env.reset(seed=0)
    assert env.observation_space.shape == (6,) and env.observation_space.dtype == np.float32
    assert env.action_space.n == 4
    assert env.render().splitlines()[0].startswith("A")


def test_rgb_render_is_a_picture() -> None:
    env = gym.make("agv_mujoco/GridAGV-v0", map="paper-10", render_mode="rgb_array")
    env.reset(seed=0)
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.shape[2] == 3 and frame.std() > 10


def test_vector_env() -> None:
    envs = gym.vector.SyncVectorEnv([lambda: gym.make("agv_mujoco/GridAGV-v0", map="random:8x8")] * 3)
    obs, _ = envs.reset(seed=0)
    assert obs.shape == (3, 6)
    for _ in range(50):
        obs, reward, terminated, truncated, info = envs.step(envs.action_space.sample())
    assert obs.shape == (3, 6) and reward.shape == (3,)
    envs.close()


def test_bad_arguments() -> None:
    with pytest.raises(ValueError, match="render_mode"):
        AGVEnv(render_mode="human")
    with pytest.raises(ValueError, match="unknown world"):
        AGVEnv(world="lego")
    env = AGVEnv()
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action must be 0..3"):
        env.step(7)
