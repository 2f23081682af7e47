"""Replay: PER samples in proportion to p^alpha with the importance weights of Eq. 5; uniform is a FIFO."""

import numpy as np
import pytest

from agv_mujoco.agents.replay import PrioritizedReplay, UniformReplay


def filled(buffer, n):
    for i in range(n):
        buffer.add(np.full(6, i, np.float32), i % 4, float(i), np.full(6, i + 1, np.float32), i % 2 == 0)
    return buffer


def test_per_samples_in_proportion_to_priority_to_the_alpha():
    buffer = filled(PrioritizedReplay(8, 6, alpha=0.6, beta=0.4), 8)
    td = np.array([0.1, 0.5, 1.0, 2.0, 4.0, 0.0, 3.0, 1.5])
    buffer.update_priorities(np.arange(8), td)
    expected = (np.abs(td) + buffer.priority_eps) ** 0.6
    expected /= expected.sum()
    np.testing.assert_allclose(buffer.probabilities(), expected)
    rng = np.random.default_rng(0)
    n = 200_000
    counts = np.bincount(np.concatenate([buffer.sample(1000, rng).indices for _ in range(n // 1000)]), minlength=8)
    # chi-square goodness of fit, 7 degrees of freedom: 24.3 is the 0.999 quantile
    chi2 = ((counts - n * expected) ** 2 / (n * expected)).sum()
    assert chi2 < 24.3
    assert counts[5] < 0.002 * n  # |delta| = 0 leaves only the small priority eps


def test_per_importance_weights_follow_eq5_normalised_by_the_batch_max():
    buffer = filled(PrioritizedReplay(8, 6, alpha=0.6, beta=0.4), 5)
    buffer.update_priorities(np.arange(5), np.array([1.0, 2.0, 3.0, 4.0, 5.0]))
    batch = buffer.sample(64, np.random.default_rng(3))
    probs = buffer.probabilities()[batch.indices]
    raw = (1.0 / (5 * probs)) ** 0.4  # Eq. 5 with C = the number of stored transitions
    np.testing.assert_allclose(batch.weights, raw / raw.max(), rtol=1e-5)
    assert batch.weights.max() == pytest.approx(1.0)
    # rarer transitions get larger weights
    order = np.argsort(probs)
    assert np.all(np.diff(batch.weights[order]) <= 1e-6)


def test_new_transitions_get_the_largest_priority_so_far():
    buffer = filled(PrioritizedReplay(8, 6), 3)
    buffer.update_priorities(np.array([0]), np.array([7.0]))
    filled(buffer, 1)
    assert buffer.scaled[3] == pytest.approx((7.0 + buffer.priority_eps) ** buffer.alpha)


def test_uniform_buffer_is_a_ring_and_samples_what_it_holds():
    buffer = filled(UniformReplay(4, 6), 6)
    assert len(buffer) == 4
    assert sorted(buffer.rewards.tolist()) == [2.0, 3.0, 4.0, 5.0]
    batch = buffer.sample(32, np.random.default_rng(0))
    np.testing.assert_array_equal(batch.next_obs[:, 0], batch.obs[:, 0] + 1)
    assert set(batch.rewards.tolist()) <= {2.0, 3.0, 4.0, 5.0}
    np.testing.assert_array_equal(batch.weights, 1.0)


def test_state_round_trip():
    buffer = filled(PrioritizedReplay(8, 6), 5)
    buffer.update_priorities(np.arange(5), np.arange(5.0))
    copy = PrioritizedReplay(8, 6)
    copy.load_state(buffer.state())
    rng_a, rng_b = np.random.default_rng(9), np.random.default_rng(9)
    np.testing.assert_array_equal(buffer.sample(16, rng_a).indices, copy.sample(16, rng_b).indices)
