"""Checkpoints: a saved policy loads with one call and acts exactly as the learner's network did."""

import numpy as np
import pytest
import torch

from agv_mujoco.agents import DQNLearner, load_policy, preset
from agv_mujoco.agents.policy import read_checkpoint, save_checkpoint
from agv_mujoco.mdp import MDPConfig


def test_checkpoint_round_trip(tmp_path):
    config = preset("bper", dueling=True, mask_blocked=True)
    learner = DQNLearner(config, 6, 4, seed=3)
    path = tmp_path / "policy.pt"
    save_checkpoint(path, learner.online.params, learner.spec, config, MDPConfig().to_dict(), 0.37, {"note": "x"},
                    learner_state=learner.state())
    assert set(torch.load(path, weights_only=True)) >= {"params", "spec", "config", "mdp"}  # safe to load
    policy = load_policy(path)
    obs = np.random.default_rng(0).uniform(-1, 1, (20, 6)).astype(np.float32)
    np.testing.assert_array_equal(policy.q_values(obs), learner.online.q_values(obs))
    assert policy.config == config
    assert policy.tau == pytest.approx(0.37)
    assert policy.mdp == MDPConfig().to_dict()
    assert policy.spec == {"obs_dim": 6, "n_actions": 4, "actions": ["up", "down", "left", "right"],
                           "hidden": [128, 128, 128], "dueling": True}
    restored = DQNLearner(config, 6, 4, seed=99)
    restored.load_state(read_checkpoint(path)["learner_state"])
    np.testing.assert_array_equal(restored.online.params, learner.online.params)
    assert restored.rng.random() == learner.rng.random()


def test_policy_acts_greedy_and_softmax_and_respects_masking(tmp_path):
    config = preset("dqn", mask_blocked=True)
    learner = DQNLearner(config, 6, 4, seed=0)
    path = tmp_path / "p.pt"
    save_checkpoint(path, learner.online.params, learner.spec, config, {}, 0.5, {})
    policy = load_policy(path)
    obs = np.array([1, -1, -1, 0, -1, 0], np.float32)  # only down and right are free
    rng = np.random.default_rng(0)
    assert policy.act(obs, "greedy", rng) in (1, 3)
    assert {policy.act(obs, "softmax", rng, tau=100.0) for _ in range(200)} == {1, 3}
    with pytest.raises(ValueError, match="6-D observations"):
        policy.act(np.zeros(10, np.float32), "greedy", rng)


def test_not_a_policy_is_one_clear_error(tmp_path):
    bogus = tmp_path / "x.pt"
    torch.save({"a": 1}, bogus)
    with pytest.raises(ValueError, match="not an agv-mujoco policy"):
        load_policy(bogus)
    (tmp_path / "y.pt").write_text("hello")
    with pytest.raises(ValueError, match="not a policy checkpoint"):
        load_policy(tmp_path / "y.pt")
