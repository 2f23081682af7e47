"""The fleet as environments: PettingZoo's own parallel API test, and gymnasium's checker on the one-AGV view."""

from __future__ import annotations

import numpy as np
from gymnasium.utils.env_checker import check_env
from pettingzoo.test import parallel_api_test

from agv_mujoco.fleet.env import FleetAgentEnv, FleetParallelEnv
from agv_mujoco.maps.generators import warehouse_layout


def test_parallel_env_passes_pettingzoo_api_test():
    env = FleetParallelEnv(warehouse_layout(12, 14, seed=0), agvs=5, max_steps=60)
    parallel_api_test(env, num_cycles=80)


def test_parallel_env_truncates_everyone_and_is_seeded():
    env = FleetParallelEnv(warehouse_layout(12, 14, seed=0), agvs=3, max_steps=10)
    first, _ = env.reset(seed=5)
    again, _ = FleetParallelEnv(warehouse_layout(12, 14, seed=0), agvs=3, max_steps=10).reset(seed=5)
    assert all(np.array_equal(first[a], again[a]) for a in first)
    for t in range(10):
        _, rewards, terms, truncs, _ = env.step(dict.fromkeys(env.agents, 4))
        assert not any(terms.values())
        assert all(truncs.values()) == (t == 9)
    assert env.agents == []


def test_single_agent_view_passes_gymnasium_checker_and_ends_on_the_goal():
    env = FleetAgentEnv(warehouse_layout(12, 14, seed=0), agvs=4)
    check_env(env, skip_render_check=True)
    obs, info = env.reset(seed=0)
    from agv_mujoco.maps.planning import distance_field

    dist = distance_field(env.layout.obstacles, info["goal"])
    for _ in range(200):
        here = info["cell"]
        moves = [(dist[r, c], a) for a, (r, c) in enumerate(((here[0] - 1, here[1]), (here[0] + 1, here[1]),
                                                             (here[0], here[1] - 1), (here[0], here[1] + 1)))
                 if 0 <= r < env.layout.rows and 0 <= c < env.layout.cols and dist[r, c] >= 0]
        obs, reward, terminated, truncated, info = env.step(min(moves)[1])
        if terminated or truncated:
            break
    assert terminated


def test_every_agent_is_told_its_action_mask():
    env = FleetParallelEnv(warehouse_layout(12, 14, seed=0), agvs=6, max_steps=20)
    _, infos = env.reset(seed=2)
    for _ in range(5):
        sensed = env.fleet.sense()  # -1 where a shelf, a wall or another AGV is
        for i, agent in enumerate(env.possible_agents):
            assert infos[agent]["action_mask"].tolist() == [*(sensed[i] != -1), True]  # wait is always allowed
        _, _, _, _, infos = env.step({a: env.action_space(a).sample(mask=infos[a]["action_mask"]) for a in env.agents})
        assert not any(info["bumped"] for info in infos.values())  # a masked draw never walks into a shelf
    single = FleetAgentEnv(warehouse_layout(12, 14, seed=0), agvs=4)
    _, info = single.reset(seed=1)
    np.testing.assert_array_equal(info["action_mask"], single.action_masks())
