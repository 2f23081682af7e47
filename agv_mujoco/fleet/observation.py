"""The fleet policy's observation: the Eq. 2 state plus heuristic and neighbour channels, for every AGV at once.

A reactive policy on Eq. 2 alone has to learn the map's distance field for every goal from reward, which it does not
(docs/explanation/fleet.md).  The field's learned fleet planners (PRIMAL, DHC, DCC) give each agent *heuristic channels*
instead: for each move, whether it brings the agent closer to its own goal along the shortest-path distance field
over the static map.  **That uses the map** (a breadth-first field from the goal, `FleetGrid.distances`), so every
figure of a policy on this observation names it, as the project names --loop-memory.

Per AGV, `FLEET_OBS_DIM` = 31 floats:

- ``[0:6]`` Eq. 2 as in `FleetGrid.observations` (goal offset signs; neighbour values, another AGV reads -1: the
  moves they show open are `FleetGrid.action_masks`, the learned planner's and the learner's mask);
- ``[6:30]`` six channels per move (up, down, left, right), all 0/1:
  ``toward``: the move shortens the AGV's shortest path to its goal (the map's distance field);
  ``agv``: the neighbour cell holds another AGV;
  ``agv_wants_mine``: that AGV's own ``toward`` points into this AGV's cell (it wants the cell);
  ``agv_first``: that AGV has precedence (`precedence`, after inheritance);
  ``rival_first``: another AGV next to the neighbour cell has precedence over this AGV (it may step into the
  cell this step, whatever it decides: a policy that never enters such a cell never meets another mover in one);
  ``rival_wants``: another AGV next to the neighbour cell has its ``toward`` pointing into it;
- ``[30]`` ``pushed``: the AGV's precedence was raised by inheritance (`inherited_precedence`): an AGV of precedence
  needs it out of the way.

The ``fleet-heuristic-lanes`` kind (`LANES_KIND`, `LANES_OBS_DIM` = 41) adds, for the cell the AGV stands in, its
`agv_mujoco.fleet.lanes.cell_lane_features`: the parity of its row and column and which cells one and two steps away
are free (the static map around it), so one shared network could learn lane conventions, as the learned guidance
does from the same features.

The ``fleet-heuristic-one-way`` kind (`ONE_WAY_KIND`, `ONE_WAY_OBS_DIM` = 45) adds to that, per move, how much it
lowers the AGV's least cost to its goal over the one-way streets' guidance graph (`agv_mujoco.fleet.guidance_graph`,
the graph ``one-way-pibt`` ranks by): (cost here - cost there) / `STRENGTH`, in [-1, 1], 0 for a blocked move.
Ranking the moves by it is ranking them as ``one-way-pibt`` does.  **That uses the map and the one-way streets**, so
every figure of a policy on it names them; a policy trained on it (``agv fleet train --one-way``) learns for PIBT's
guidance graph, as the field's learned planners that win learn for a classical core.

The neighbours' channels are what the AGVs around tell each other (their wanted moves and their precedence), as
PRIMAL's neighbour-goal channel and DHC's communication do: the policy stays decentralised, each AGV deciding from
its own neighbourhood of radius two.
"""

from __future__ import annotations

import numpy as np

from agv_mujoco.fleet.grid import FleetGrid
from agv_mujoco.fleet.guidance_graph import STRENGTH, GuidedCosts
from agv_mujoco.fleet.lanes import CELL_FEATURES

OBSERVATION_KIND = "fleet-heuristic"
"""The name a policy file records for this observation (its ``meta["fleet_observation"]``)."""
LANES_KIND = "fleet-heuristic-lanes"
"""The observation with the lane features of the AGV's cell appended."""
ONE_WAY_KIND = "fleet-heuristic-one-way"
"""The lanes observation with each move's drop of the one-way guidance cost appended."""
CHANNELS = ("toward", "agv", "agv_wants_mine", "agv_first", "rival_first", "rival_wants")
FLEET_OBS_DIM = 6 + 4 * len(CHANNELS) + 1
LANES_OBS_DIM = FLEET_OBS_DIM + CELL_FEATURES
ONE_WAY_OBS_DIM = LANES_OBS_DIM + 4
OBSERVATION_DIMS = {OBSERVATION_KIND: FLEET_OBS_DIM, LANES_KIND: LANES_OBS_DIM, ONE_WAY_KIND: ONE_WAY_OBS_DIM}
"""Every fleet observation kind a policy file may name, and its size."""
OPPOSITE = np.array([1, 0, 3, 2])
"""The move back: up <-> down, left <-> right (action order)."""


def channel(obs: np.ndarray, name: str) -> np.ndarray:
    """(N, 4) bool: one per-move channel of `fleet_heuristic_observations` by its name in `CHANNELS`."""
    k = CHANNELS.index(name)
    return obs[:, 6 + 4 * k:10 + 4 * k] > 0.5


def neighbour_table(fleet: FleetGrid) -> np.ndarray:
    """(cells, 4) flat index of every cell's free neighbour in action order, -1 for a shelf, a wall or the edge."""
    rows, cols = fleet.rows, fleet.cols
    flat = np.arange(rows * cols)
    r, c = np.divmod(flat, cols)
    table = np.full((rows * cols, 4), -1, dtype=np.int64)
    for action, (dr, dc) in enumerate(((-1, 0), (1, 0), (0, -1), (0, 1))):
        nr, nc = r + dr, c + dc
        inside = (nr >= 0) & (nr < rows) & (nc >= 0) & (nc < cols)
        target = np.where(inside, nr * cols + nc, 0)
        table[:, action] = np.where(inside & fleet.free[target], target, -1)
    return table


def precedence(fleet: FleetGrid) -> np.ndarray:
    """(N,) a total order of the AGVs: the older task first (as PIBT's growing priority), then the lower id (as the
    conflict rule's vertex winner).  Larger is first."""
    age = fleet.t - fleet.metrics.task_began
    return age * (fleet.n + 1) + (fleet.n - np.arange(fleet.n))


INHERITANCE_ROUNDS = 4
"""Rounds of `inherited_precedence`'s message passing: how far along a chain of AGVs a push travels."""
INHERITED_GAP = 1e-3
"""An inherited precedence sits this far below its pusher's (own precedences are integers, so after
`INHERITANCE_ROUNDS` it still ranks above every AGV the pusher ranked above): the pusher keeps the right of way."""


def inherited_precedence(own: np.ndarray, other: np.ndarray, wants_mine: np.ndarray) -> np.ndarray:
    """Precedence after priority inheritance between neighbours (as PIBT's, passed as messages): an AGV whose cell a
    neighbour of higher precedence wants, or that is next to a pushed neighbour of higher precedence, takes that
    precedence (just below it, `INHERITED_GAP`), so an AGV in the way of one that must make way makes way too."""
    first = own.astype(np.float64)
    has_agv = other >= 0
    safe_other = np.maximum(other, 0)
    for _ in range(INHERITANCE_ROUNDS):
        pushed = first > own
        pusher = has_agv & (wants_mine | pushed[safe_other]) & (first[safe_other] > first[:, None])
        first = np.maximum(first, np.where(pusher, first[safe_other] - INHERITED_GAP, first[:, None]).max(axis=1))
    return first


def toward_goal(fleet: FleetGrid, table: np.ndarray) -> np.ndarray:
    """(N, 4) bool: the move takes the AGV to a cell closer to its goal (the map's distance field)."""
    neighbours = table[fleet.cells]
    here = fleet.goal_distances()[:, None]
    there = fleet.goal_distances_at(np.maximum(neighbours, 0))
    return (neighbours >= 0) & (there >= 0) & (there < here)


def guided_drops(fleet: FleetGrid, table: np.ndarray, guided: GuidedCosts) -> np.ndarray:
    """(N, 4) how much each move lowers the AGV's least cost to its goal over `guided`'s graph, over `STRENGTH`; 0
    for a blocked move or where either end cannot reach the goal."""
    neighbours = table[fleet.cells]
    costs = guided.at(fleet, np.concatenate([fleet.cells[:, None], np.maximum(neighbours, 0)], axis=1))
    here, there = costs[:, :1], costs[:, 1:]
    reachable = (neighbours >= 0) & (there >= 0) & (here >= 0)
    return np.where(reachable, (here - there) / STRENGTH, 0.0)


def fleet_heuristic_observations(fleet: FleetGrid, table: np.ndarray | None = None,
                                 lanes: np.ndarray | None = None, guided: GuidedCosts | None = None) -> np.ndarray:
    """(N, `FLEET_OBS_DIM`) float32 for every AGV of `fleet` (see the module doc); `table` from `neighbour_table`
    saves rebuilding it every step; with `lanes` (`cell_lane_features` of the fleet's map) (N, `LANES_OBS_DIM`), the
    ``fleet-heuristic-lanes`` kind, and with `guided` too (the one-way streets' `GuidedCosts`) (N,
    `ONE_WAY_OBS_DIM`), the ``fleet-heuristic-one-way`` kind."""
    table = neighbour_table(fleet) if table is None else table
    n, cells = fleet.n, fleet.cells
    toward = toward_goal(fleet, table)
    occupant = np.full(fleet.rows * fleet.cols + 1, -1, dtype=np.int64)  # the extra slot answers index -1
    occupant[cells] = np.arange(n)
    neighbours = table[cells]                                   # (N, 4)
    other = occupant[neighbours]                                # (N, 4), -1 where free or blocked
    has_agv = other >= 0
    safe_other = np.maximum(other, 0)
    wants_mine = has_agv & toward[safe_other, OPPOSITE[None, :].repeat(n, 0)]
    own = precedence(fleet)
    first = inherited_precedence(own, other, wants_mine)
    other_first = has_agv & (first[safe_other] > first[:, None])
    # Rivals for neighbour cell c = neighbours[i, d]: AGVs k in c's own neighbours (not i) whose move into c is toward.
    around = table[np.maximum(neighbours, 0)]                   # (N, 4, 4): c's neighbours in direction e
    rival = occupant[around]                                    # (N, 4, 4)
    safe_rival = np.maximum(rival, 0)
    rival_here = (rival >= 0) & (rival != np.arange(n)[:, None, None]) & (neighbours[:, :, None] >= 0)
    rival_wants = rival_here & toward[safe_rival, OPPOSITE[None, None, :].repeat(n, 0).repeat(4, 1)]
    rival_first = rival_here & (first[safe_rival] > first[:, None, None])
    pushed = first > own
    columns = [fleet.observations(), toward, has_agv, wants_mine, other_first, rival_first.any(axis=2),
               rival_wants.any(axis=2), pushed[:, None]]
    if lanes is not None:
        columns.append(lanes[cells])
    if guided is not None:
        columns.append(guided_drops(fleet, table, guided))
    return np.concatenate(columns, axis=1, dtype=np.float32)
