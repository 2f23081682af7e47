"""Exploration: the epsilon schedule (Eq. 9), the temperature rule (Eq. 10), the hybrid selection (Eq. 8)."""

import numpy as np
import pytest

from agv_mujoco.agents.exploration import AdaptiveTemperature, EpsilonSchedule, select_actions, softmax_probs


def one(q, rng, epsilon, tau, allowed=None) -> int:
    """`select_actions` on a single row."""
    return int(select_actions(q[None], [rng], [epsilon], [tau], None if allowed is None else allowed[None])[0])


def test_epsilon_decays_by_0995_per_episode_with_the_floor_in_the_first_100():
    schedule = EpsilonSchedule()
    values = [schedule.value] + [schedule.decay_once(k) for k in range(500)]
    assert values[0] == 1.0
    assert values[1] == pytest.approx(0.995)
    assert values[100] == pytest.approx(0.995 ** 100)
    assert values[500] == pytest.approx(0.995 ** 500)  # the floor 0.2 never binds under per-episode decay
    fast = EpsilonSchedule(decay=0.9)
    early = [fast.decay_once(k) for k in range(99)]
    assert min(early) == pytest.approx(0.2)  # held at the floor during the first 100 episodes
    assert fast.decay_once(99) == pytest.approx(0.18)  # then it continues to decline
    assert EpsilonSchedule(decay=0.5, eps_final=0.05).decay_once(200) == 0.5


def test_temperature_rule_on_a_hand_made_reward_sequence():
    t = AdaptiveTemperature(start=1.0, window=3, tau_min=0.1, tau_max=1.2)
    # returns:          the window mean after adding it:        rule
    # 5                 5 (equal)                              keep 1.0
    # 7                 6 (better)                             x0.95 -> 0.95
    # 1                 13/3 (worse)                           x1.05 -> 0.9975
    # 1                 3 (window 7, 1, 1; worse)              x1.05 -> 1.047375
    # 10                4 (window 1, 1, 10; better)            x0.95 -> 0.99500625
    taus = [t.end_episode(r) for r in (5, 7, 1, 1, 10)]
    np.testing.assert_allclose(taus, [1.0, 0.95, 0.9975, 1.047375, 0.99500625])
    # the floor and the ceiling
    low = AdaptiveTemperature(start=0.104)
    low.end_episode(0.0)
    assert low.end_episode(1.0) == pytest.approx(0.1)
    high = AdaptiveTemperature(start=0.99, tau_max=1.0)
    high.end_episode(0.0)
    assert high.end_episode(-1.0) == pytest.approx(1.0)


def test_softmax_is_eq4_and_hybrid_mixes_uniform_and_boltzmann():
    q = np.array([1.0, 2.0, 0.0, 0.5])
    p = softmax_probs(q, 0.5)
    np.testing.assert_allclose(p, np.exp(q / 0.5) / np.exp(q / 0.5).sum())
    rng = np.random.default_rng(0)
    n = 40_000
    eps = 0.4
    counts = np.bincount([one(q, rng, eps, 0.5) for _ in range(n)], minlength=4) / n
    np.testing.assert_allclose(counts, eps / 4 + (1 - eps) * p, atol=0.01)
    greedy = np.bincount([one(q, rng, 0.2, None) for _ in range(n)], minlength=4) / n
    np.testing.assert_allclose(greedy, [0.05, 0.85, 0.05, 0.05], atol=0.01)


def test_masked_actions_are_never_chosen():
    q = np.array([5.0, 0.0, 0.0, 0.0])
    allowed = np.array([False, True, False, True])
    rng = np.random.default_rng(0)
    chosen = {one(q, rng, 0.5, 0.3, allowed) for _ in range(2000)}
    assert chosen == {1, 3}


def reference_select(q, rng, epsilon, tau, allowed):
    """The rule row by row as it was written before rows were batched (np.searchsorted on the cumulative softmax):
    training and evaluation figures were measured with it, so the batched rule must make the same choices."""
    if rng.random() < epsilon:
        choices = np.flatnonzero(allowed) if allowed is not None else np.arange(q.shape[-1])
        return int(choices[rng.integers(len(choices))])
    q = q if allowed is None else np.where(allowed, q, -np.inf)
    if tau is None:
        return int(np.argmax(q))
    z = (q - q.max()) / tau
    probs = np.exp(z) / np.exp(z).sum()
    return int(min(np.searchsorted(np.cumsum(probs), rng.random(), side="right"), len(probs) - 1))


@pytest.mark.parametrize("shared_generator", [False, True])
def test_rows_at_once_choose_and_draw_exactly_as_row_by_row(shared_generator):
    """Many rows with their own epsilon, tau (None: greedy) and mask, drawn from their own generators or from one
    shared by all: the same actions, and every generator left in the same state, as the rule row by row."""
    setup = np.random.default_rng(7)
    n, steps = 24, 300
    epsilons = setup.choice([0.0, 0.1, 0.5, 1.0], size=n)
    taus = [None if setup.random() < 0.25 else float(setup.choice([0.1, 0.37, 1.0])) for _ in range(n)]
    seeds = [0] * n if shared_generator else list(range(n))
    batched = [np.random.default_rng(s) for s in (seeds[:1] if shared_generator else seeds)]
    alone = [np.random.default_rng(s) for s in (seeds[:1] if shared_generator else seeds)]
    pick = (lambda gens, i: gens[0]) if shared_generator else (lambda gens, i: gens[i])
    for _ in range(steps):
        q = setup.normal(size=(n, 4)) * setup.choice([0.01, 1.0, 100.0], size=(n, 1))
        allowed = setup.random((n, 4)) < 0.7
        allowed[~allowed.any(axis=1), 0] = True
        got = select_actions(q, [pick(batched, i) for i in range(n)], epsilons, taus, allowed)
        want = [reference_select(q[i], pick(alone, i), epsilons[i], taus[i], allowed[i]) for i in range(n)]
        assert got.tolist() == want
        assert select_actions(q, [pick(batched, i) for i in range(n)], epsilons, taus).tolist() == [
            reference_select(q[i], pick(alone, i), epsilons[i], taus[i], None) for i in range(n)]
    assert [g.bit_generator.state for g in batched] == [g.bit_generator.state for g in alone]
