"""Exploration: the epsilon schedule (Eq. 9), the temperature rule (Eq. 10), the hybrid selection (Eq. 8)."""

import numpy as np
import pytest

from agv_mujoco.agents.exploration import AdaptiveTemperature, EpsilonSchedule, select_action, softmax_probs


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
    counts = np.bincount([select_action(q, rng, eps, 0.5) for _ in range(n)], minlength=4) / n
    np.testing.assert_allclose(counts, eps / 4 + (1 - eps) * p, atol=0.01)
    greedy = np.bincount([select_action(q, rng, 0.2, None) for _ in range(n)], minlength=4) / n
    np.testing.assert_allclose(greedy, [0.05, 0.85, 0.05, 0.05], atol=0.01)


def test_masked_actions_are_never_chosen():
    q = np.array([5.0, 0.0, 0.0, 0.0])
    allowed = np.array([False, True, False, True])
    rng = np.random.default_rng(0)
    chosen = {select_action(q, rng, 0.5, 0.3, allowed) for _ in range(2000)}
    assert chosen == {1, 3}
