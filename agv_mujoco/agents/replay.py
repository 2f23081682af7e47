"""Replay buffers: uniform, and proportional prioritized replay (paper Eq. 5, Schaul et al. 2016).

Both are ring buffers of preallocated arrays.  The prioritized one keeps p_i^alpha in a flat array and samples with
`cumsum` + `searchsorted`: for the paper's 2000 entries that is a few microseconds, faster than a Python sum tree,
which only pays off from ~10^4 entries (DESIGN.md, measured).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

DTYPE = np.float32


@dataclass
class Batch:
    """A sampled mini-batch; `weights` are the importance weights (all ones for uniform replay)."""

    obs: np.ndarray
    actions: np.ndarray
    rewards: np.ndarray
    next_obs: np.ndarray
    dones: np.ndarray
    weights: np.ndarray
    indices: np.ndarray


class UniformReplay:
    """A fixed-capacity FIFO of transitions sampled uniformly with replacement."""

    def __init__(self, capacity: int, obs_dim: int) -> None:
        self.capacity = capacity
        self.obs = np.zeros((capacity, obs_dim), dtype=DTYPE)
        self.next_obs = np.zeros((capacity, obs_dim), dtype=DTYPE)
        self.actions = np.zeros(capacity, dtype=np.int64)
        self.rewards = np.zeros(capacity, dtype=DTYPE)
        self.dones = np.zeros(capacity, dtype=DTYPE)
        self.size = 0
        self.cursor = 0

    def __len__(self) -> int:
        return self.size

    def add(self, obs: np.ndarray, action: int, reward: float, next_obs: np.ndarray, done: bool) -> int:
        """Store one transition (`done` = terminated, so no bootstrap); returns the slot it went to."""
        i = self.cursor
        self.obs[i] = obs
        self.actions[i] = action
        self.rewards[i] = reward
        self.next_obs[i] = next_obs
        self.dones[i] = done
        self.cursor = (i + 1) % self.capacity
        self.size = min(self.size + 1, self.capacity)
        return i

    def _gather(self, idx: np.ndarray, weights: np.ndarray, out: Batch | None) -> Batch:
        """The transitions at `idx`, into `out`'s arrays when given (the batched learner hands each member its slice
        of one [K, B, ...] batch, so nothing is allocated or stacked per update)."""
        if out is None:
            return Batch(self.obs[idx], self.actions[idx], self.rewards[idx], self.next_obs[idx], self.dones[idx],
                         weights, idx)
        for name in ("obs", "actions", "rewards", "next_obs", "dones"):
            np.take(getattr(self, name), idx, axis=0, out=getattr(out, name))
        out.weights[...] = weights
        out.indices = idx
        return out

    def sample(self, batch_size: int, rng: np.random.Generator, out: Batch | None = None) -> Batch:
        idx = rng.integers(self.size, size=batch_size)
        return self._gather(idx, np.ones(batch_size, dtype=DTYPE), out)

    def update_priorities(self, indices: np.ndarray, td_errors: np.ndarray) -> None:
        """Uniform replay ignores TD errors; the method exists so the learner needs no branch."""

    def state(self) -> dict:
        return {k: getattr(self, k).copy() for k in ("obs", "next_obs", "actions", "rewards", "dones")} | {
            "size": self.size, "cursor": self.cursor}

    def load_state(self, state: dict) -> None:
        for key, value in state.items():
            if isinstance(value, np.ndarray):
                getattr(self, key)[...] = value
            else:
                setattr(self, key, int(value))


class PrioritizedReplay(UniformReplay):
    """Proportional PER: P(i) = p_i^alpha / sum_k p_k^alpha, w_i = (1 / (N P(i)))^beta (Eq. 5, N = stored count).

    A new transition gets the largest priority seen so far, so it is replayed at least once soon; after a replay its
    priority becomes |delta| + eps (eps keeps every transition sampleable).  Eq. 5 has no normalisation of w; we
    follow Schaul et al. and divide by the batch maximum, which only rescales the step size (w <= 1) and keeps the
    update bounded when a rare transition is drawn.
    """

    def __init__(self, capacity: int, obs_dim: int, alpha: float = 0.6, beta: float = 0.4,
                 priority_eps: float = 1e-5) -> None:
        super().__init__(capacity, obs_dim)
        self.alpha = alpha
        self.beta = beta
        self.priority_eps = priority_eps
        self.scaled = np.zeros(capacity, dtype=np.float64)  # p_i^alpha
        self.max_priority = 1.0

    def add(self, obs: np.ndarray, action: int, reward: float, next_obs: np.ndarray, done: bool) -> int:
        i = super().add(obs, action, reward, next_obs, done)
        self.scaled[i] = self.max_priority ** self.alpha
        return i

    def probabilities(self) -> np.ndarray:
        """P(i) over the stored transitions."""
        p = self.scaled[:self.size]
        return p / p.sum()

    def sample(self, batch_size: int, rng: np.random.Generator, out: Batch | None = None) -> Batch:
        cumulative = np.cumsum(self.scaled[:self.size])
        total = cumulative[-1]
        idx = np.searchsorted(cumulative, rng.random(batch_size) * total, side="right")
        np.minimum(idx, self.size - 1, out=idx)  # guards the float edge u * total == total
        probs = self.scaled[idx] / total
        weights = (self.size * probs) ** -self.beta
        weights /= weights.max()
        return self._gather(idx, weights.astype(DTYPE), out)

    def update_priorities(self, indices: np.ndarray, td_errors: np.ndarray) -> None:
        priorities = np.abs(td_errors).astype(np.float64) + self.priority_eps
        self.scaled[indices] = priorities ** self.alpha
        self.max_priority = max(self.max_priority, float(priorities.max()))

    def state(self) -> dict:
        return super().state() | {"scaled": self.scaled.copy(), "max_priority": self.max_priority}

    def load_state(self, state: dict) -> None:
        state = dict(state)
        self.max_priority = float(state.pop("max_priority"))
        super().load_state(state)
