"""Exploration: the epsilon schedule (Eq. 9), the adaptive Boltzmann temperature (Eq. 10), and action selection
by epsilon-greedy or the paper's hybrid (Eq. 8).  `docs/explanation/learner.md` explains how the garbled equations
are read.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np


@dataclass
class EpsilonSchedule:
    """Eq. 9: eps <- max(eps * decay, floor) after every episode (or step), floor = `eps_min` during the first
    `floor_episodes` episodes and `eps_final` afterwards ("otherwise it will continue to decline")."""

    start: float = 1.0
    decay: float = 0.995
    eps_min: float = 0.2
    floor_episodes: int = 100
    eps_final: float = 0.0
    value: float = field(init=False)

    def __post_init__(self) -> None:
        self.value = self.start

    def decay_once(self, episode: int) -> float:
        """One decay step during or after `episode` (0-based); returns the new epsilon."""
        floor = self.eps_min if episode + 1 < self.floor_episodes else self.eps_final
        self.value = max(self.value * self.decay, floor)
        return self.value


@dataclass
class AdaptiveTemperature:
    """Eq. 10: compare this episode's return with the mean of the last W returns (this one included).

    Better than the window mean -> the policy is improving, exploit more: tau <- max(0.95 tau, tau_min).
    Worse -> explore more: tau <- min(1.05 tau, tau_max).  Equal -> keep.  The paper prints a bound on both
    branches; a ceiling is the only bound that means something on an increase, and without one tau runs away: returns
    are skewed (rare successes lift the window mean), so "worse than the mean" is the common case and tau grew to ~80
    in 500 episodes on paper-10, which is uniform random acting (measured).
    While fewer than W returns are known the window holds all of them (the paper's "accumulated directly").
    """

    start: float = 1.0
    window: int = 10
    down: float = 0.95
    up: float = 1.05
    tau_min: float = 0.1
    tau_max: float = 1.0
    value: float = field(init=False)

    def __post_init__(self) -> None:
        self.value = self.start
        self.recent: deque[float] = deque(maxlen=self.window)

    def end_episode(self, episode_return: float) -> float:
        self.recent.append(float(episode_return))
        average = sum(self.recent) / len(self.recent)
        if episode_return > average:
            self.value = max(self.down * self.value, self.tau_min)
        elif episode_return < average:
            self.value = min(self.up * self.value, self.tau_max)
        return self.value

    def state(self) -> dict:
        return {"value": self.value, "recent": list(self.recent)}

    def load_state(self, state: dict) -> None:
        self.value = float(state["value"])
        self.recent = deque(state["recent"], maxlen=self.window)


def softmax_probs(q: np.ndarray, tau: float | np.ndarray) -> np.ndarray:
    """Eq. 4 over the last axis (one row of Q-values or many, `tau` a number or one per row as ``[n, 1]``), shifted
    by max(Q) so exp never overflows at small tau."""
    z = (q - q.max(axis=-1, keepdims=True)) / tau
    e = np.exp(z)
    return e / e.sum(axis=-1, keepdims=True)


def masked(q: np.ndarray, allowed: np.ndarray | None) -> np.ndarray:
    """Q with disallowed actions at -inf (they then get zero probability and are never the argmax)."""
    return q if allowed is None else np.where(allowed, q, -np.inf)


def select_actions(q: np.ndarray, rngs: Sequence[np.random.Generator], epsilons: Sequence[float],
                   taus: Sequence[float | None], allowed: np.ndarray | None = None) -> np.ndarray:
    """For each row i of ``q [n, n_actions]``: with probability ``epsilons[i]`` a uniform action (over the row of
    `allowed` when given); otherwise argmax Q (``taus[i]`` None: epsilon-greedy) or a draw from softmax(Q / tau)
    (the hybrid of Eq. 8).  Row i draws from ``rngs[i]``.

    Why rows at once: evaluation and the batched learner choose for many episodes per step, and done row by row the
    small NumPy calls of the softmax cost more than the draws.  The draws stay per row and in row order (the epsilon
    draw, then the uniform action's index or the softmax draw), so rows may share a generator and a row's draws do
    not depend on the other rows; masking, softmax, cumulative sums and argmax then run on all rows at once, and give
    the same numbers as one row alone (`tests/test_agents_exploration.py`)."""
    n, n_actions = q.shape
    actions = np.zeros(n, dtype=np.int64)
    greedy, sampled = np.zeros(n, dtype=bool), np.zeros(n, dtype=bool)
    draws, row_taus = np.zeros(n), np.ones(n)
    for i in range(n):
        rng = rngs[i]
        if rng.random() < epsilons[i]:
            choices = np.flatnonzero(allowed[i]) if allowed is not None else np.arange(n_actions)
            actions[i] = choices[rng.integers(len(choices))]
        elif taus[i] is None:
            greedy[i] = True
        else:
            sampled[i], draws[i], row_taus[i] = True, rng.random(), taus[i]
    q = masked(q, allowed)
    if greedy.any():
        actions[greedy] = np.argmax(q[greedy], axis=-1)
    if sampled.all():  # the usual case once epsilon is small; indexing every row would only copy
        actions = _softmax_draw(q, row_taus, draws)
    elif sampled.any():
        actions[sampled] = _softmax_draw(q[sampled], row_taus[sampled], draws[sampled])
    return actions


def _softmax_draw(q: np.ndarray, taus: np.ndarray, draws: np.ndarray) -> np.ndarray:
    """Row i's action under softmax(q_i / tau_i) for its uniform draw u_i: searchsorted(cumsum(p_i), u_i,
    side="right"), i.e. how many cumulative probabilities are <= u_i, capped at the last action."""
    cumulative = np.cumsum(softmax_probs(q, taus[:, None]), axis=-1)
    return np.minimum((cumulative <= draws[:, None]).sum(axis=-1), q.shape[-1] - 1)

