"""Executing a grid plan on AGVs that run late: the plan's order of cell visits, kept whatever the timing.

A grid plan says where every AGV is at every step.  Physical AGVs do not keep that clock: turns take longer than
straight moves, a slower or paused AGV falls behind.  Replaying the plan by the clock would make AGVs meet; this
layer keeps only what matters for safety, the *order* in which AGVs pass through each cell, as SMART's
action-dependency graph does (Yan et al., "Multi-agent path finding on simulated robots"):

- each AGV gets the list of distinct cells it visits in the plan (waits dropped), and each cell the list of AGVs that
  visit it, in plan order (the AGV standing on it at step 0 first);
- an AGV may start its move into a cell only when it is that cell's next visitor: every AGV planned to be there
  before it has arrived and left again (it is at rest in its following cell).

Conflict-free plans without rotations (`agv_mujoco.fleet.conflicts`) make these dependencies acyclic (every
dependency points from an earlier plan step to a later one, or along a following chain that ends in an empty cell),
so the fleet always has an AGV that may move: no deadlock, whatever the delays.  And two AGVs are never in one cell
at once, nor entering each other's, so no collision as long as a moving AGV stays within its two cells, which the
builder's minimum cell size and the line-following controller ensure.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class VisitOrder:
    """The action-dependency bookkeeping of one plan.

    `visits[i]`: AGV i's cells (flat indices) in order; `entry_step[i][k]`: the plan step at which it enters
    `visits[i][k]`; `order[c]`: the AGVs that visit cell c, in plan order; `turn[c]`: how many of them have left.
    """

    visits: list[list[int]]
    entry_step: list[list[int]]
    order: dict[int, list[int]]
    turn: dict[int, int] = field(default_factory=dict)
    progress: list[int] = field(default_factory=list)
    """Index into `visits[i]` of the cell AGV i stands in (or is leaving)."""

    @classmethod
    def from_plan(cls, cells: np.ndarray) -> VisitOrder:
        """`cells`: the plan, shape (T + 1, N), flat cell of every AGV at every step."""
        cells = np.asarray(cells)
        n = cells.shape[1]
        visits: list[list[int]] = [[int(cells[0, i])] for i in range(n)]
        entry: list[list[int]] = [[0] for _ in range(n)]
        events: list[tuple[int, int, int]] = [(0, i, int(cells[0, i])) for i in range(n)]
        for t in range(1, len(cells)):
            for i in np.flatnonzero(cells[t] != cells[t - 1]).tolist():
                visits[i].append(int(cells[t, i]))
                entry[i].append(t)
                events.append((t, i, int(cells[t, i])))
        order: dict[int, list[int]] = {}
        for _, agv, cell in sorted(events):
            order.setdefault(cell, []).append(agv)
        return cls(visits, entry, order, dict.fromkeys(order, 0), [0] * n)

    def done(self, agv: int) -> bool:
        return self.progress[agv] == len(self.visits[agv]) - 1

    def next_cell(self, agv: int) -> int | None:
        return None if self.done(agv) else self.visits[agv][self.progress[agv] + 1]

    def may_enter(self, agv: int) -> bool:
        """AGV `agv` is its next cell's next visitor: everyone planned there before it has been and gone."""
        nxt = self.next_cell(agv)
        return nxt is not None and self.order[nxt][self.turn[nxt]] == agv

    def arrived(self, agv: int) -> None:
        """AGV `agv` finished its move into its next cell: it has left the previous one."""
        left = self.visits[agv][self.progress[agv]]
        self.turn[left] += 1
        self.progress[agv] += 1

    @property
    def moves(self) -> int:
        return sum(len(v) - 1 for v in self.visits)
