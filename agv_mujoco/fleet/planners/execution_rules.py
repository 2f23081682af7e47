"""Two rules a fleet policy's AGVs follow around the network's greedy choice: the right of way, and unjamming.

A greedy reactive policy fails a warehouse in two ways (docs/explanation/fleet.md): it now and then steps into a free
cell that an AGV of precedence enters in the same step (a vertex conflict the resolution must refuse; a fleet policy
never moves into an AGV's cell, that move reads as blocked and is masked), and the fleet can settle into a jam,
everybody waiting for somebody (a head-on meeting in a one-cell gap between shelves that nobody backs out of) or
stepping back and forth in an aisle without getting anywhere.  Both rules are decided by each AGV from its own fleet
observation and its own count of steps without progress, so acting stays as decentralised as the policy itself:

- **right of way**: a move into a cell next to another AGV of precedence (the observation's ``rival_first``
  channel) is masked before the greedy choice, as a blocked move is.  It is the rule the policy was trained to keep
  (`FleetShaping.right_of_way` penalises exactly these moves); masking makes it hold every time.  Only the AGV of
  highest precedence next to a free cell may enter it, so two AGVs never claim one free cell (up to a tie between
  two precedences inherited from one pusher, which the observation leaves equal).
- **unjam**: an AGV that has not come closer to its goal for `ExecutionRules.patience` steps acts by priority
  inheritance instead of the network: a free step toward its goal with no rival of precedence if there is one;
  else, when an AGV of precedence wants its cell or it is pushed, a step out of the way into such a free cell,
  drawn from its own seeded stream, aside rather than ahead of a neighbour of precedence (ahead along that AGV's
  line it would still be in its way, and in a dead end for good); else it waits.  Once it makes progress, the
  network acts again.  Waiting, not the network's choice, is the fallback because two AGVs head-on in an aisle
  otherwise back off together and meet again, for hundreds of steps (a livelock found on development seeds).

Neither rule uses anything beyond the fleet observation (which already holds the map's distance field) and the AGV's
own progress.  `RuleCounts` says how often each one changed the network's action, so a figure says how much of a
run was the network's own.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from agv_mujoco.fleet.conflicts import WAIT
from agv_mujoco.fleet.observation import OPPOSITE, channel


@dataclass(frozen=True)
class ExecutionRules:
    """Which rules a fleet policy's AGVs follow (`agv fleet --policy` uses the defaults; `NO_RULES` is the
    network alone)."""

    right_of_way: bool = True
    patience: int | None = 5
    """Steps without coming closer to the goal before the unjam rule acts; None turns it off."""

    def __post_init__(self) -> None:
        if self.patience is not None and self.patience < 1:
            raise ValueError(f"patience must be at least 1 step, got {self.patience}")


NO_RULES = ExecutionRules(right_of_way=False, patience=None)


@dataclass
class RuleCounts:
    """AGV-steps in which each rule changed the network's greedy action, out of `agv_steps` (`shield`: the
    collision shield, `agv_mujoco.fleet.planners.shield`, which replaces the other two)."""

    agv_steps: int = 0
    right_of_way: int = 0
    unjam: int = 0
    shield: int = 0

    def as_dict(self) -> dict:
        return {"agv_steps": self.agv_steps, "right_of_way": self.right_of_way, "unjam": self.unjam,
                "shield": self.shield}


@dataclass
class ProgressClock:
    """Each AGV's steps since it last came closer to its current goal than ever before (what it knows of itself)."""

    best: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    goals: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    since: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))

    def tick(self, goals: np.ndarray, distances: np.ndarray) -> np.ndarray:
        """Update with every AGV's goal and distance to it now; returns the steps each has gone without progress."""
        if len(self.goals) != len(goals):
            self.best, self.goals, self.since = distances.copy(), goals.copy(), np.zeros(len(goals), dtype=np.int64)
            return self.since
        fresh = goals != self.goals
        progress = fresh | (distances < self.best)
        self.best = np.where(fresh, distances, np.minimum(self.best, distances))
        self.goals = goals.copy()
        self.since = np.where(progress, 0, self.since + 1)
        return self.since


def right_of_way_mask(obs: np.ndarray) -> np.ndarray:
    """(N, 4) bool: moves the right-of-way rule allows (no other AGV of precedence next to the target cell)."""
    return ~channel(obs, "rival_first")


def unjam(obs: np.ndarray, open_moves: np.ndarray, actions: np.ndarray, stuck: np.ndarray,
          rng: np.random.Generator) -> np.ndarray:
    """The unjam rule's actions for every AGV: `actions` where it does not apply; `open_moves` (N, 4) bool are the
    moves no shelf or AGV blocks (`FleetGrid.action_masks`), `stuck` (N,) bool marks the AGVs past their patience."""
    free = open_moves & right_of_way_mask(obs)                 # no shelf, no AGV, no rival of precedence
    toward = channel(obs, "toward") & free
    wanted = (channel(obs, "agv_wants_mine") & channel(obs, "agv_first")).any(axis=1) | (obs[:, -1] > 0.5)
    # Stepping aside clears the way; stepping ahead of an AGV of precedence (away from it along its line) stays in it.
    aside = free & ~(channel(obs, "agv") & channel(obs, "agv_first"))[:, OPPOSITE]
    out = actions.copy()
    for i in np.flatnonzero(stuck):
        if toward[i].any():
            out[i] = int(np.flatnonzero(toward[i])[0])
        elif wanted[i] and free[i].any():
            out[i] = int(rng.choice(np.flatnonzero(aside[i] if aside[i].any() else free[i])))
        else:
            out[i] = WAIT
    return out
