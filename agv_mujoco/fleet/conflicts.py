"""The rule that turns N simultaneous move requests into N outcomes on a grid, vectorised over AGVs.

Every AGV asks for one action at once (0 up, 1 down, 2 left, 3 right, 4 wait).  The outcome, in this order:

1. **Obstacle**: a move into a shelf or off the map is refused, the AGV stays (the single-AGV rule of
   `agv_mujoco.worlds.base`); that is a *bump*, not a conflict.
2. **Vertex conflict**: two or more AGVs ask for the same cell.  The AGV with the lowest id keeps its request, the
   others stay.  A move into a cell whose AGV stays (it waits, bumped, or was refused) is refused too.
3. **Swap conflict**: two AGVs ask for each other's cells (they would pass through each other).  Both stay.
4. **Rotation**: a closed chain of AGVs each moving into the next one's cell (four AGVs turning round a 2x2 block)
   is refused as a whole by default.  The grid could execute it in lockstep; a physical fleet cannot, because each
   AGV would have to enter a cell before its occupant has left it (`agv_mujoco.fleet.execution`).

Steps 2-4 repeat until nothing changes, because a refused AGV stays and so blocks whoever wanted its cell.  An AGV
may follow another into the cell it is leaving in the same step, the usual MAPF rule (a train moving down an aisle).

A *conflict* in the report is one refused request that involved another AGV: each AGV of a vertex conflict that does
not win, each AGV of a swap, each AGV moving into an AGV that stays, each AGV of a refused rotation.  Planners that
coordinate produce none; the resolution is the safety net for those that do not (the learned, decentralised ones).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from agv_mujoco.maps.layout import N_ACTIONS, WAIT

N_FLEET_ACTIONS = N_ACTIONS + 1
"""The four moves and `WAIT`: a fleet's AGVs may stay in place."""
DELTAS = np.array([(-1, 0), (1, 0), (0, -1), (0, 1), (0, 0)], dtype=np.int64)
"""Row/column change of each fleet action, in the action order of `agv_mujoco.maps.planning.ACTION_DELTAS` plus wait."""


@dataclass(frozen=True)
class Resolution:
    """What happened to one joint request: the cells afterwards and the per-AGV reason for any refusal."""

    cells: np.ndarray
    """(N,) flat cell index (row * cols + col) of every AGV after the step."""
    moved: np.ndarray
    """(N,) bool: the AGV changed cell."""
    bumped: np.ndarray
    """(N,) bool: a move into an obstacle or off the map was refused."""
    vertex: np.ndarray
    """(N,) bool: refused because another AGV claimed or kept the target cell."""
    swap: np.ndarray
    """(N,) bool: refused because it would pass through another AGV."""
    rotation: np.ndarray
    """(N,) bool: refused as part of a closed rotation."""

    @property
    def conflicts(self) -> np.ndarray:
        """(N,) bool: refused because of another AGV (vertex, swap or rotation)."""
        return self.vertex | self.swap | self.rotation


def resolve_moves(cells: np.ndarray, actions: np.ndarray, free: np.ndarray, cols: int,
                  allow_rotations: bool = False) -> Resolution:
    """Apply the module's rule to one joint action.

    Args:
        cells: (N,) flat indices of the AGVs' cells, all distinct.
        actions: (N,) fleet actions 0..4.
        free: (rows * cols,) bool, True where an AGV may stand.
        cols: map width, to step between flat indices.
        allow_rotations: execute closed rotations instead of refusing them.
    """
    cells = np.asarray(cells, dtype=np.int64)
    actions = np.asarray(actions, dtype=np.int64)
    n = len(cells)
    rows = len(free) // cols
    r, c = np.divmod(cells, cols)
    tr, tc = r + DELTAS[actions, 0], c + DELTAS[actions, 1]
    inside = (tr >= 0) & (tr < rows) & (tc >= 0) & (tc < cols)
    target = np.where(inside, tr * cols + tc, cells)
    bumped = (actions != WAIT) & ~(inside & free[np.where(inside, target, 0)])
    target = np.where(bumped, cells, target)

    occupant = np.full(len(free), -1, dtype=np.int64)
    occupant[cells] = np.arange(n)
    ids = np.arange(n)
    moving = target != cells
    vertex = np.zeros(n, dtype=bool)
    swap = np.zeros(n, dtype=bool)
    # Swaps first: both AGVs stay, whatever else happens.
    other = occupant[target]
    swapping = moving & (other >= 0) & (other != ids)
    swapping &= target[np.where(other >= 0, other, 0)] == cells
    swap |= swapping
    moving &= ~swapping
    while True:
        # A cell claimed by several movers goes to the lowest id; np.minimum.at finds it in one pass.
        claim = np.full(len(free), n, dtype=np.int64)
        np.minimum.at(claim, target[moving], ids[moving])
        lost = moving & (claim[target] != ids)
        # A mover into a cell whose occupant stays is refused.
        other = occupant[target]
        into_stayer = moving & (other >= 0) & ~moving[np.where(other >= 0, other, 0)]
        refused = lost | into_stayer
        if not refused.any():
            break
        vertex |= refused
        moving &= ~refused
    rotation = np.zeros(n, dtype=bool)
    if not allow_rotations:
        rotation = _rotations(cells, target, moving, occupant)
        moving &= ~rotation
        # Refusing a rotation makes its AGVs stay, and so refuses whoever followed one of them in.
        while True:
            other = occupant[target]
            into_stayer = moving & (other >= 0) & ~moving[np.where(other >= 0, other, 0)]
            if not into_stayer.any():
                break
            vertex |= into_stayer
            moving &= ~into_stayer
    final = np.where(moving, target, cells)
    return Resolution(final, moving, bumped, vertex, swap, rotation)


def _rotations(cells: np.ndarray, target: np.ndarray, moving: np.ndarray, occupant: np.ndarray) -> np.ndarray:
    """Movers whose chain of followed AGVs closes on itself: nobody in it moves into an empty cell.

    A mover into an empty cell heads a chain; whoever moves into a head's cell is settled too, and so on backwards.
    Each pass settles one more link, so a chain of length L takes L passes; what never settles is a cycle.
    """
    ahead = occupant[target]  # the AGV in the cell this one is moving into, -1 for an empty cell
    ahead = np.where(moving & (ahead >= 0), ahead, -1)
    settled = moving & (ahead < 0)
    pending = moving & ~settled
    while pending.any():
        newly = pending & settled[np.where(ahead >= 0, ahead, 0)]
        if not newly.any():
            break
        settled |= newly
        pending &= ~newly
    return pending
