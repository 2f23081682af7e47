"""Replay: PER samples in proportion to p^alpha with the importance weights of Eq. 5; uniform is a FIFO; the rows of
one batched replay are each exactly the member's buffer alone."""

import numpy as np
import pytest

from agv_mujoco.agents.replay import FIELDS, MemberBuffer, MemberReplay, ReplaySpec

ONE = np.array([0])


def buffer(capacity, prioritized=True, **spec):
    return MemberBuffer(MemberReplay([ReplaySpec(capacity, prioritized, **spec)], 6), 0)


def filled(buf, n):
    for i in range(n):
        buf.add(np.full(6, i, np.float32), i % 4, float(i), np.full(6, i + 1, np.float32), i % 2 == 0)
    return buf


def batch_arrays(k, b, obs_dim=6):
    return {name: np.zeros((k, b, obs_dim) if name in ("obs", "next_obs") else (k, b),
                           np.int64 if name == "actions" else np.float32) for name in (*FIELDS, "weights")}


def sample(buf, b, rng):
    out = batch_arrays(1, b)
    idx = buf.replay.sample(ONE, b, [rng], out)
    return idx[0], {name: a[0] for name, a in out.items()}


def test_per_samples_in_proportion_to_priority_to_the_alpha():
    buf = filled(buffer(8, alpha=0.6, beta=0.4), 8)
    td = np.array([0.1, 0.5, 1.0, 2.0, 4.0, 0.0, 3.0, 1.5])
    buf.replay.update_priorities(ONE, np.arange(8)[None], td[None])
    expected = (np.abs(td) + 1e-5) ** 0.6
    expected /= expected.sum()
    np.testing.assert_allclose(buf.replay.probabilities(0), expected)
    rng = np.random.default_rng(0)
    n = 200_000
    counts = np.bincount(np.concatenate([sample(buf, 1000, rng)[0] for _ in range(n // 1000)]), minlength=8)
    # chi-square goodness of fit, 7 degrees of freedom: 24.3 is the 0.999 quantile
    chi2 = ((counts - n * expected) ** 2 / (n * expected)).sum()
    assert chi2 < 24.3
    assert counts[5] < 0.002 * n  # |delta| = 0 leaves only the small priority eps


def test_per_importance_weights_follow_eq5_normalised_by_the_batch_max():
    buf = filled(buffer(8, alpha=0.6, beta=0.4), 5)
    buf.replay.update_priorities(ONE, np.arange(5)[None], np.array([[1.0, 2.0, 3.0, 4.0, 5.0]]))
    idx, batch = sample(buf, 64, np.random.default_rng(3))
    probs = buf.replay.probabilities(0)[idx]
    raw = (1.0 / (5 * probs)) ** 0.4  # Eq. 5 with C = the number of stored transitions
    np.testing.assert_allclose(batch["weights"], raw / raw.max(), rtol=1e-5)
    assert batch["weights"].max() == pytest.approx(1.0)
    # rarer transitions get larger weights
    order = np.argsort(probs)
    assert np.all(np.diff(batch["weights"][order]) <= 1e-6)
    # the batch holds the transitions drawn
    np.testing.assert_array_equal(batch["obs"][:, 0], idx)
    np.testing.assert_array_equal(batch["rewards"], idx)


def test_new_transitions_get_the_largest_priority_so_far():
    buf = filled(buffer(8), 3)
    buf.replay.update_priorities(ONE, np.array([[0]]), np.array([[7.0]]))
    filled(buf, 1)
    assert buf.max_priority == pytest.approx(7.0 + 1e-5)
    assert buf.replay.scaled[0, 3] == pytest.approx((7.0 + 1e-5) ** 0.6)


def test_uniform_buffer_is_a_ring_and_samples_what_it_holds():
    buf = filled(buffer(4, prioritized=False), 6)
    assert len(buf) == 4
    assert sorted(buf.replay.rewards[0].tolist()) == [2.0, 3.0, 4.0, 5.0]
    _, batch = sample(buf, 32, np.random.default_rng(0))
    np.testing.assert_array_equal(batch["next_obs"][:, 0], batch["obs"][:, 0] + 1)
    assert set(batch["rewards"].tolist()) <= {2.0, 3.0, 4.0, 5.0}
    np.testing.assert_array_equal(batch["weights"], 1.0)


def test_state_round_trip():
    buf = filled(buffer(8), 5)
    buf.replay.update_priorities(ONE, np.arange(5)[None], np.arange(5.0)[None])
    copy = buffer(8)
    copy.load_state(buf.state())
    assert copy.max_priority == buf.max_priority
    np.testing.assert_array_equal(sample(buf, 16, np.random.default_rng(9))[0],
                                  sample(copy, 16, np.random.default_rng(9))[0])


def test_each_row_of_a_batched_replay_is_the_member_alone_bit_for_bit():
    """Three members with different kinds, capacities, alphas and betas in one replay against each alone, through
    inserts past the ring's end, samples, priority updates, a beta change and a sample of some rows only."""
    specs = [ReplaySpec(16, True, 0.6, 0.4), ReplaySpec(8, False), ReplaySpec(12, True, 0.5, 1.0, 1e-3)]
    batched = MemberReplay(specs, 6)
    alone = [MemberReplay([s], 6) for s in specs]
    data = np.random.default_rng(0)
    seeds = [3, 4, 5]
    rngs_b = [np.random.default_rng(s) for s in seeds]
    rngs_a = [np.random.default_rng(s) for s in seeds]
    rows = np.arange(3)
    for step in range(40):
        obs, nxt = data.standard_normal((2, 3, 6))
        actions, rewards, dones = data.integers(4, size=3), data.standard_normal(3), data.random(3) < 0.2
        batched.add(rows, obs, actions, rewards, nxt, dones)
        for k, replay in enumerate(alone):
            replay.add(ONE, obs[k:k + 1], actions[k:k + 1], rewards[k:k + 1], nxt[k:k + 1], dones[k:k + 1])
        if step < 4:
            continue
        if step == 20:
            batched.beta[0] = alone[0].beta[0] = 0.7
        some = rows if step % 3 else np.array([0, 2])  # an inactive member is left out of the draw
        out = batch_arrays(3, 5)
        idx = batched.sample(some, 5, [rngs_b[k] for k in some], out)
        td = data.standard_normal((len(some), 5)).astype(np.float32)
        batched.update_priorities(some, idx, td)
        for j, k in enumerate(some):
            own = batch_arrays(1, 5)
            own_idx = alone[k].sample(ONE, 5, [rngs_a[k]], own)
            alone[k].update_priorities(ONE, own_idx, td[j:j + 1])
            np.testing.assert_array_equal(idx[j], own_idx[0])
            for name in own:
                np.testing.assert_array_equal(out[name][k], own[name][0], err_msg=name)
    for k, replay in enumerate(alone):
        mine, theirs = batched.member_state(k), replay.member_state(0)
        assert mine.keys() == theirs.keys()
        for key in mine:
            np.testing.assert_array_equal(mine[key], theirs[key], err_msg=key)
