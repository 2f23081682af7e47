"""Replay buffers of K members in one set of arrays: uniform, and proportional prioritized replay (paper Eq. 5,
Schaul et al. 2016), member by member.

Why one object for all members: the batched learner (`agv_mujoco.agents.dqn`) stores K transitions and samples K
mini-batches on every tick.  As rows of one ``[K, capacity, ...]`` array the members' cumulative priorities are one
`cumsum` and their mini-batches one gather per field (at K = 16: one call where K buffer objects made 16 and 80);
the stores, each member's draws from its own RNG, the search in its own cumulative priorities and its powers stay
per member, because at the K of a single learner scalar stores and small calls cost less than fancy indexing
(docs/results/speed.md, "Many seeds in one process", has what it saved at K = 16 and that K = 1 lost nothing).

Each row is still exactly one member's buffer: members never mix, a row's values are what that member's buffer
alone would hold, and every elementwise operation runs on one row at a time with that member's own alpha, beta
and eps (powers are taken row by row with the member's exponent, as a buffer alone takes them).  So a member's
samples and priorities do not depend on K (`tests/test_agents_replay.py` checks a batched replay against each
member alone, bit for bit).

The prioritized rows keep p_i^alpha in a flat array and sample with `cumsum` + `searchsorted`: for the paper's 2000
entries that is a few microseconds, faster than a Python sum tree, which only pays off from ~10^4 entries
(measured).  A new transition gets the largest priority seen so far, so it is replayed at least once
soon; after a replay its priority becomes |delta| + eps (eps keeps every transition sampleable).  Eq. 5 has no
normalisation of w; we follow Schaul et al. and divide by the batch maximum, which only rescales the step size
(w <= 1) and keeps the update bounded when a rare transition is drawn.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from agv_mujoco.maps.layout import N_ACTIONS

DTYPE = np.float32
FIELDS = ("obs", "actions", "rewards", "next_obs", "dones")
"""The stored fields of a transition, in the order `add` takes them."""
MASK_FIELD = "next_masks"
"""The next state's action mask, stored beside `FIELDS` for members that mask blocked moves (`ReplaySpec.masks`):
a move masked when acting there is masked in the bootstrap target too."""


@dataclass(frozen=True)
class ReplaySpec:
    """One member's buffer: its capacity and, for prioritized replay, P(i) = p_i^alpha / sum_k p_k^alpha and
    w_i = (1 / (N P(i)))^beta (Eq. 5, N = stored count)."""

    capacity: int
    prioritized: bool = False
    alpha: float = 0.6
    beta: float = 0.4
    priority_eps: float = 1e-5
    masks: bool = False
    """Keep each transition's next action mask (`MASK_FIELD`)."""


class MemberReplay:
    """K fixed-capacity FIFO buffers of transitions, row k being member k's; uniform rows sample with replacement,
    prioritized rows in proportion to p^alpha.  Methods take `rows`, the members concerned (an int array)."""

    def __init__(self, specs: Sequence[ReplaySpec], obs_dim: int, n_actions: int = N_ACTIONS) -> None:
        k, capacity = len(specs), max(s.capacity for s in specs)
        self.specs = list(specs)
        self.capacity = np.array([s.capacity for s in specs], dtype=np.int64)
        self.obs = np.zeros((k, capacity, obs_dim), dtype=DTYPE)
        self.next_obs = np.zeros((k, capacity, obs_dim), dtype=DTYPE)
        self.actions = np.zeros((k, capacity), dtype=np.int64)
        self.rewards = np.zeros((k, capacity), dtype=DTYPE)
        self.dones = np.zeros((k, capacity), dtype=DTYPE)
        self.masks = any(s.masks for s in specs)
        """Whether next masks are stored (for every row when any member keeps them: rows stay one array)."""
        self.fields = (*FIELDS, MASK_FIELD) if self.masks else FIELDS
        self.next_masks = np.ones((k, capacity if self.masks else 0, n_actions), dtype=bool)
        self.scaled = np.zeros((k, capacity), dtype=np.float64)
        """p_i^alpha of the prioritized rows (zero where nothing is stored, so a row's cumulative sum over the
        longest row's length equals its own over its own length)."""
        self.size = np.zeros(k, dtype=np.int64)
        self.cursor = np.zeros(k, dtype=np.int64)
        self.prioritized = np.array([s.prioritized for s in specs], dtype=bool)
        self.beta = [float(s.beta) for s in specs]
        """Per member; a member that anneals beta sets its own entry (`Member.end_episode`)."""
        self.max_priority = [1.0] * k
        self._max_scaled = [1.0 ** s.alpha for s in specs]
        """max_priority ** alpha per member, the priority a new transition gets (recomputed when the max grows)."""
        self._every = list(range(k))
        self._flat = {name: getattr(self, name).reshape(k * capacity, *getattr(self, name).shape[2:])
                      for name in self.fields}
        """Each field as one ``[K * capacity, ...]`` view, from which `sample` gathers every member's batch at once."""

    def __len__(self) -> int:
        return len(self.specs)

    def add(self, rows: np.ndarray, obs: np.ndarray, actions: np.ndarray, rewards: np.ndarray, next_obs: np.ndarray,
            dones: np.ndarray, next_masks: np.ndarray | None = None) -> None:
        """Store one transition for each member of `rows`, member m's being ``obs[m]``, ``actions[m]``... (arrays
        over all K members; `dones` = terminated, so no bootstrap; `next_masks` the next states' action masks,
        needed when the replay keeps them)."""
        if self.masks and next_masks is None:
            raise ValueError("this replay keeps the next states' action masks (a member masks blocked moves): "
                             "pass next_masks, the env's info['action_mask'] after the step")
        for m in rows.tolist():  # scalar stores: cheaper than fancy indexing at the K of one learner
            slot = int(self.cursor[m])
            self.obs[m, slot], self.actions[m, slot], self.rewards[m, slot] = obs[m], actions[m], rewards[m]
            self.next_obs[m, slot], self.dones[m, slot] = next_obs[m], dones[m]
            if self.masks:
                self.next_masks[m, slot] = next_masks[m]
            if self.prioritized[m]:
                self.scaled[m, slot] = self._max_scaled[m]
            self.cursor[m] = (slot + 1) % self.capacity[m]
            self.size[m] = min(self.size[m] + 1, self.capacity[m])

    def sample(self, rows: np.ndarray, batch_size: int, rngs: Sequence[np.random.Generator],
               out: dict[str, np.ndarray]) -> np.ndarray:
        """One mini-batch per member of `rows`, drawn with that member's own generator ``rngs[j]``, written into
        ``out[field][rows]`` (`fields` and ``"weights"``, member-major ``[K, B, ...]`` arrays); returns the slots
        drawn, ``[len(rows), B]`` (for `update_priorities`)."""
        members = rows.tolist()
        every = members == self._every
        idx = np.empty((len(members), batch_size), dtype=np.int64)
        weights = out["weights"] if every else np.ones((len(members), batch_size), dtype=DTYPE)
        prioritized = [j for j, m in enumerate(members) if self.prioritized[m]]
        if prioritized:
            longest = max(int(self.size[members[j]]) for j in prioritized)
            scaled = self.scaled[:, :longest] if every else self.scaled[[members[j] for j in prioritized], :longest]
            cumulative = np.cumsum(scaled, axis=1)
        row = 0
        for j, m in enumerate(members):
            n, rng = int(self.size[m]), rngs[j]
            if not self.prioritized[m]:
                idx[j] = rng.integers(n, size=batch_size)
                weights[j] = 1.0
                continue
            own = cumulative[j if every else row, :n]
            row += 1
            total = own[n - 1]
            drawn = np.searchsorted(own, rng.random(batch_size) * total, side="right")
            np.minimum(drawn, n - 1, out=drawn)  # guards the float edge u * total == total
            # The member's exponent as a Python float, as a buffer alone takes it: NumPy takes exact shortcuts for
            # some scalar exponents (-1: reciprocal, 0.5: sqrt, 2: square) that an array of exponents would not.
            w = (n * (self.scaled[m, drawn] / total)) ** -self.beta[m]
            weights[j] = w / w.max()
            idx[j] = drawn
        flat = idx + (rows * self.obs.shape[1])[:, None]
        for name, stored in self._flat.items():  # one gather per field for all members
            if every:
                np.take(stored, flat, axis=0, out=out[name])
            else:
                out[name][rows] = np.take(stored, flat, axis=0)
        if not every:
            out["weights"][rows] = weights
        return idx

    def update_priorities(self, rows: np.ndarray, idx: np.ndarray, td_errors: np.ndarray) -> None:
        """After a replay: p = |delta| + eps for the slots `idx` ``[len(rows), B]`` of each row; uniform rows ignore
        their TD errors (so the learner needs no branch)."""
        for j, m in enumerate(rows.tolist()):
            if not self.prioritized[m]:
                continue
            spec = self.specs[m]
            priorities = np.abs(td_errors[j]).astype(np.float64) + spec.priority_eps
            self.scaled[m, idx[j]] = priorities ** spec.alpha  # a Python float exponent: see `sample`
            largest = float(priorities.max())
            if largest > self.max_priority[m]:
                self.max_priority[m] = largest
                self._max_scaled[m] = largest ** spec.alpha

    def probabilities(self, k: int) -> np.ndarray:
        """P(i) over member k's stored transitions."""
        p = self.scaled[k, :self.size[k]]
        return p / p.sum()

    def member_state(self, k: int) -> dict:
        """Member k's buffer as a buffer alone saves it (its own capacity; priorities only when prioritized, next
        masks only when it keeps them)."""
        n = int(self.capacity[k])
        names = ("obs", "next_obs", "actions", "rewards", "dones") + ((MASK_FIELD,) if self.specs[k].masks else ())
        state = {name: getattr(self, name)[k, :n].copy() for name in names}
        state |= {"size": int(self.size[k]), "cursor": int(self.cursor[k])}
        if self.prioritized[k]:
            state |= {"scaled": self.scaled[k, :n].copy(), "max_priority": self.max_priority[k]}
        return state

    def load_member_state(self, k: int, state: dict) -> None:
        n = int(self.capacity[k])
        if self.specs[k].masks and MASK_FIELD not in state:
            raise ValueError("the saved buffer holds no next action masks, which this member's masked targets need")
        for name in (*self.fields, "scaled"):
            if name in state:
                getattr(self, name)[k, :n] = state[name]
        self.size[k], self.cursor[k] = int(state["size"]), int(state["cursor"])
        if "max_priority" in state:
            self.max_priority[k] = float(state["max_priority"])
            self._max_scaled[k] = self.max_priority[k] ** self.specs[k].alpha


class MemberBuffer:
    """Member k's row of a `MemberReplay` seen as one buffer: its length, beta, largest priority, state, and a
    single-transition `add` (what a member's own code and tests need)."""

    def __init__(self, replay: MemberReplay, k: int) -> None:
        self.replay, self.k = replay, k

    def __len__(self) -> int:
        return int(self.replay.size[self.k])

    @property
    def beta(self) -> float:
        return self.replay.beta[self.k]

    @beta.setter
    def beta(self, value: float) -> None:
        self.replay.beta[self.k] = float(value)

    @property
    def max_priority(self) -> float:
        return self.replay.max_priority[self.k]

    def add(self, obs: np.ndarray, action: int, reward: float, next_obs: np.ndarray, done: bool,
            next_mask: np.ndarray | None = None) -> None:
        values = (obs, action, reward, next_obs, done) + ((next_mask,) if next_mask is not None else ())
        every_member = [np.broadcast_to(np.asarray(v), (len(self.replay), *np.shape(v)))  # row k is what k reads
                        for v in values]
        self.replay.add(np.array([self.k]), *every_member)

    def state(self) -> dict:
        return self.replay.member_state(self.k)

    def load_state(self, state: dict) -> None:
        self.replay.load_member_state(self.k, state)

