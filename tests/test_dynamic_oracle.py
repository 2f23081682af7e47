"""The planners that know the moving obstacles' future (the optimum rows among people and forklifts), the memory's
motion channel, and DAgger imitating them."""

from __future__ import annotations

import numpy as np
import pytest

from agv_mujoco.agents.baseline_registry import make_baseline
from agv_mujoco.envs.agv_env import AGVEnv
from agv_mujoco.envs.mdp import MDPConfig, observation_dim
from agv_mujoco.envs.memory import MOTION_DECAY, EpisodeMemory
from agv_mujoco.maps.scan import read_hits
from agv_mujoco.runs.evaluation import evaluate

MEMORY = MDPConfig(observation="memory")
CROWD = "warehouse:20x20+dynamic:people=4,forklifts=1"


def test_the_oracle_reaches_every_goal_without_a_contact_it_is_at_fault_for():
    """The same tasks and people where A*, which ignores them, drives into someone: knowing their future, the
    oracle never does, and waits or detours only a little."""
    oracle = evaluate(make_baseline("oracle", MEMORY), CROWD, tasks=12, seed=3, task="random")["dynamic"]
    astar = evaluate(make_baseline("astar", MEMORY), CROWD, tasks=12, seed=3, task="random")["dynamic"]
    assert oracle["success_rate"] == 1.0 and oracle["collision_rate"] == 0.0
    assert astar["collision_rate"] > 0.0
    assert 1.0 <= oracle["time_ratio"]["mean"] < 1.3


def test_the_seen_oracle_plans_around_only_the_bodies_its_lidar_has_seen():
    env = AGVEnv(CROWD, task="random", mdp_config=MEMORY)
    obs, info = env.reset(seed=1)
    oracle = make_baseline("oracle_seen", MEMORY)
    oracle.start_episode(env)
    assert not oracle.known.any()
    seen_over_time = []
    for _ in range(30):
        obs, _, terminated, truncated, info = env.step(oracle.act(obs, action_mask=info["action_mask"]))
        seen_over_time.append(oracle.known.copy())
        if terminated or truncated:
            break
    counts = [int(known.sum()) for known in seen_over_time]
    assert counts == sorted(counts)  # once seen, a body stays known
    full = make_baseline("oracle", MEMORY)
    full.start_episode(env)
    assert full.known.all()


@pytest.mark.parametrize("spec, words", [("warehouse:20x20", "moving obstacles"),
                                         ("warehouse:20x20+dynamic:people=2,reactive=true", "non-reactive")])
def test_the_oracles_refuse_a_world_whose_future_they_cannot_know(spec, words):
    env = AGVEnv(spec, task="random", mdp_config=MEMORY)
    env.reset(seed=0)
    for name in ("oracle", "oracle_seen"):
        with pytest.raises(ValueError, match=words):
            make_baseline(name, MEMORY).start_episode(env)


def test_the_motion_channel_marks_a_cell_that_was_free_and_fades_the_trail():
    """East of the AGV a beam passes 2.5 cells, then a person stands 1.5 cells away, then walks on: the motion
    channel reads 1 at the scan that found the free cell occupied, MOTION_DECAY at the next; a shelf seen from the
    first scan on never shows."""
    angles = np.array([0.0, np.pi])
    clear = read_hits((0.0, 0.0), angles, np.array([2.5, 3.5]), 8.0)  # west: a shelf 3.5 cells away, always
    person = read_hits((0.0, 0.0), angles, np.array([1.5, 3.5]), 8.0)
    memory = EpisodeMemory((20, 20), 9, 8.0, evidence_decay=0.5, motion=True)
    memory.record(0, (10, 10), (0.0, 0.0), angles, clear, 8.0)
    window = memory.window((10, 10), (0, 0))
    assert window.shape == (3, 9, 9) and not window[2].any()
    memory.record(1, (10, 10), (0.0, 0.0), angles, person, 8.0)
    assert memory.window((10, 10), (0, 0))[2][4, 6] == 1.0
    memory.record(2, (10, 10), (0.0, 0.0), angles, clear, 8.0)
    motion = memory.window((10, 10), (0, 0))[2]
    assert motion[4, 6] == MOTION_DECAY and motion[4, 0] == 0.0  # the shelf's face cell, west
    assert EpisodeMemory((20, 20), 9, 8.0).window((10, 10), (0, 0)).shape == (2, 9, 9)


def test_the_motion_channel_is_an_option_of_the_memory_observation():
    with_motion = MDPConfig(observation="memory", memory_motion=True)
    assert observation_dim(with_motion) == observation_dim(MEMORY) + MEMORY.local_size ** 2
    env = AGVEnv(CROWD, task="random", mdp_config=with_motion)
    obs, _ = env.reset(seed=0)
    assert obs.shape == (observation_dim(with_motion),)
    with pytest.raises(ValueError, match="memory_motion needs observation='memory'"):
        MDPConfig(observation="local", memory_motion=True)


def test_dagger_imitates_the_oracle_with_the_wait_among_moving_obstacles(tmp_path):
    from agv_mujoco.agents import load_policy
    from agv_mujoco.agents.policy import save_checkpoint
    from agv_mujoco.runs.imitation import DaggerConfig, dagger

    start = load_policy("policies/agv-generalist.pt")
    config = DaggerConfig(map=CROWD, task="random", expert="oracle", iterations=1, episodes=3, epochs=1,
                          wait_weight=5.0, memory_motion=True)
    policy, rows = dagger(start, config)
    assert policy.actions[-1] == "wait" and policy.module.spec.n_actions == 5
    assert policy.mdp["memory_motion"] and policy.meta["imitation"]["expert"] == "oracle"
    assert [row["iteration"] for row in rows] == [0, 1] and rows[0]["success"] == 1.0  # the oracle drove
    path = tmp_path / "policy.pt"
    save_checkpoint(path, policy.module.state_dict(), policy.module.spec, policy.config, policy.mdp, policy.tau,
                    policy.meta, actions=policy.actions)
    report = evaluate(load_policy(path), CROWD, tasks=2, seed=0, task="random")
    assert "dynamic" in report
    with pytest.raises(ValueError, match="unknown expert"):
        dagger(start, DaggerConfig(map=CROWD, expert="astar", iterations=0, episodes=1))


def test_the_untrained_row_is_the_learned_planners_network_with_fresh_weights():
    from agv_mujoco.agents.baseline_registry import untrained_policy
    from agv_mujoco.agents.dqn import DQNConfig
    from agv_mujoco.experiments.dynamic_set import contender

    learned = untrained_policy(MDPConfig(observation="memory", memory_motion=True),
                               DQNConfig(mask_blocked=True, hidden=(32,)), seed=7, actions=5)
    untrained, loop_memory = contender("untrained", MEMORY, learned)
    assert loop_memory and untrained.module.spec == learned.module.spec and untrained.mdp["memory_motion"]
    assert untrained.actions == learned.actions and untrained.config == learned.config
    weights = zip(untrained.module.state_dict().values(), learned.module.state_dict().values(), strict=True)
    assert not all(np.array_equal(a, b) for a, b in weights)
    alone, _ = contender("untrained", MEMORY)
    assert alone.module.spec.n_actions == 5 and not alone.mdp["memory_motion"]
