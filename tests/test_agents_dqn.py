"""The learner: double-DQN vs vanilla targets on a hand-built batch, masking, presets, one update's direction."""

import numpy as np
import pytest

from agv_mujoco.agents import PRESETS, DQNLearner, preset
from agv_mujoco.agents.replay import Batch


def hand_built_batch(next_obs: np.ndarray) -> Batch:
    n = len(next_obs)
    return Batch(obs=np.zeros((n, 6), np.float32), actions=np.zeros(n, np.int64),
                 rewards=np.array([1.0, -1.0], np.float32)[:n], next_obs=next_obs,
                 dones=np.array([0.0, 1.0], np.float32)[:n], weights=np.ones(n, np.float32), indices=np.arange(n))


class Fixed:
    """A stand-in network returning fixed Q-values for the batch."""

    def __init__(self, q):
        self.q = np.asarray(q, np.float32)

    def q_values(self, obs):
        return self.q


def test_double_target_evaluates_the_online_argmax_with_the_target_network():
    next_obs = np.zeros((2, 6), np.float32)
    batch = hand_built_batch(next_obs)
    target_q = [[1.0, 5.0, 2.0, 0.0], [3.0, 0.0, 0.0, 9.0]]
    online_q = [[0.0, 0.0, 7.0, 0.0], [0.0, 0.0, 0.0, 1.0]]
    results = {}
    for double in (False, True):
        learner = DQNLearner(preset("dqn", double=double), 6, 4, seed=0)
        learner.target, learner.online = Fixed(target_q), Fixed(online_q)
        results[double] = learner.targets(batch)
    # vanilla: r + gamma max_a Q_target = 1 + 0.99 * 5; done transitions keep only r
    np.testing.assert_allclose(results[False], [1 + 0.99 * 5.0, -1.0], rtol=1e-6)
    # double: online picks action 2, the target network values it at 2
    np.testing.assert_allclose(results[True], [1 + 0.99 * 2.0, -1.0], rtol=1e-6)


def test_masking_removes_blocked_actions_from_the_bootstrap():
    next_obs = np.array([[0, 0, 0, -1, 0, 0]], np.float32)  # action 1 (down) is blocked in s'
    batch = hand_built_batch(next_obs)
    learner = DQNLearner(preset("dqn", mask_blocked=True), 6, 4, seed=0)
    learner.target = learner.online = Fixed([[1.0, 5.0, 2.0, 0.0]])
    np.testing.assert_allclose(learner.targets(batch), [1 + 0.99 * 2.0], rtol=1e-6)


def test_an_update_moves_q_towards_the_target():
    learner = DQNLearner(preset("per"), 6, 4, seed=0)
    for _ in range(40):
        learner.buffer.add(np.full(6, 0.5, np.float32), 2, 1.0, np.zeros(6, np.float32), True)
    before = learner.online.q_values(np.full(6, 0.5, np.float32))[2]
    for _ in range(30):
        learner.update(learner.buffer.sample(32, learner.rng))
    after = learner.online.q_values(np.full(6, 0.5, np.float32))[2]
    assert abs(after - 1.0) < abs(before - 1.0) * 0.5
    assert learner.buffer.max_priority > 0


def test_presets_differ_only_in_what_they_are_named_after():
    assert PRESETS["ddqn"].double and not PRESETS["dqn"].double
    assert PRESETS["dueling"].dueling
    assert PRESETS["per"].replay == "prioritized" and PRESETS["per"].exploration == "epsilon"
    assert PRESETS["bper"].replay == "prioritized" and PRESETS["bper"].exploration == "hybrid"
    c = PRESETS["dqn"]
    assert (c.gamma, c.lr, c.hidden, c.batch_size, c.target_sync, c.buffer_size, c.learning_starts) == (
        0.99, 1e-3, (128, 128, 128), 32, 100, 2000, 256)
    assert (PRESETS["per"].per_alpha, PRESETS["per"].per_beta, PRESETS["per"].per_beta_final) == (0.6, 0.4, None)
    with pytest.raises(ValueError, match="unknown learner options"):
        preset("bper", nonsense=1)
    with pytest.raises(ValueError, match="unknown algorithm"):
        preset("a3c")


def test_target_network_syncs_every_100_updates():
    learner = DQNLearner(preset("dqn", learning_starts=32), 6, 4, seed=0)
    rng = np.random.default_rng(0)
    for _ in range(33):
        learner.buffer.add(rng.standard_normal(6), int(rng.integers(4)), 1.0, rng.standard_normal(6), False)
    for i in range(100):
        learner.update(learner.buffer.sample(32, learner.rng))
        synced = np.array_equal(learner.target.params, learner.online.params)
        assert synced == (i == 99)
