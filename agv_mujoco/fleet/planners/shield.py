"""The collision shield for a fleet policy: PIBT executes the network's preferences (CS-PIBT).

CS-PIBT (Veerapaneni, Wang, Li, "Improving Learnt Local MAPF Policies with Heuristic Search", ICAPS 2024) keeps a
learned local policy and takes conflict resolution away from it: every AGV's action values order its PIBT
candidates (its cell and its free neighbours), and PIBT's priority inheritance and backtracking
(`agv_mujoco.fleet.planners.pibt`, `PIBTStep`) decide who gets which cell.  An AGV gets its network's best move
whenever no AGV of higher priority needs that cell, else its next best one, and an AGV in the way of one of higher
priority is pushed along its own order of preference.  So the run has no vertex, swap or rotation conflict by
construction, whatever the network wants.

What it takes from PIBT besides the resolution: the priorities (a task's age, then the stuck rule: an AGV that has
gone `STALL_STEPS` steps without getting closer to its goal outranks the others), and, as the guided planners do,
a stuck AGV ranks its candidates by their true distance to its goal instead of the network's values, until it gets
closer again.  **The shield is centralised**: PIBT decides every AGV's move from every AGV's cell and priority in
one pass, so a fleet policy under the shield is no longer a decentralised policy; its figures say so.  The network
ranks the moves into a cell another AGV holds too (it was trained with those moves masked, so their values are its
extrapolation): pushing that AGV is PIBT's to decide.

`RuleCounts.shield` counts the AGV-steps in which the shield did not give an AGV its network's first preference
among the moves no shelf or wall blocks (`map_masks`: the candidates PIBT has), so a figure says how much of a run
was the network's choice.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from agv_mujoco.fleet.grid import FleetGrid
from agv_mujoco.fleet.observation import neighbour_table
from agv_mujoco.fleet.planners.base import Planner, actions_between
from agv_mujoco.fleet.planners.execution_rules import NO_RULES, RuleCounts
from agv_mujoco.fleet.planners.learned import LearnedPlanner
from agv_mujoco.fleet.planners.pibt import CANDIDATES, PIBTPlanner


def map_masks(table: np.ndarray, fleet: FleetGrid) -> np.ndarray:
    """(N, 5) bool: the moves no shelf or wall blocks (`neighbour_table`), and the wait; other AGVs do not block
    them, the shield pushes."""
    return np.concatenate([table[fleet.cells] >= 0, np.ones((fleet.n, 1), dtype=bool)], axis=1)


def preference_ranks(values: np.ndarray) -> np.ndarray:
    """(N, 5) the place of every action in its row's order of preference: 0 for the highest value, ties by action
    order (up, down, left, right, wait)."""
    order = np.argsort(-values, axis=1, kind="stable")
    ranks = np.empty_like(order)
    np.put_along_axis(ranks, order, np.arange(values.shape[1])[None, :].repeat(len(values), 0), axis=1)
    return ranks


class CollisionShield(PIBTPlanner):
    """PIBT whose AGVs that are not stuck rank their candidate cells by given action values (`shielded`)."""

    name = "cs-pibt"

    def shielded(self, fleet: FleetGrid, values: np.ndarray) -> np.ndarray:
        """(N,) conflict-free actions from every AGV's (N, 5) action values (up, down, left, right, wait)."""
        self._ranks = preference_ranks(values)
        return super().plan(fleet)

    def plan(self, fleet: FleetGrid) -> np.ndarray:
        raise TypeError("CollisionShield plans from action values: call shielded(fleet, values)")

    def distances(self, fleet: FleetGrid, stuck: np.ndarray) -> Callable[[np.ndarray], np.ndarray]:
        """A candidate's key is its move's preference rank (0-4, so PIBT's tie-break noise below 1 never reorders
        them); a stuck AGV's is its true distance to its goal."""
        here = np.repeat(fleet.cells, CANDIDATES)
        ranks, escaping = self._ranks, stuck[:, None]

        def keys(cells: np.ndarray) -> np.ndarray:
            moves = actions_between(here, cells.ravel(), fleet.cols).reshape(cells.shape)
            ranked = np.take_along_axis(ranks, moves, axis=1)
            return np.where(escaping, fleet.goal_distances_at(cells), ranked) if stuck.any() else ranked

        return keys


class ShieldedPlanner(Planner):
    """A fleet policy on every AGV, its moves executed through the `CollisionShield`."""

    name = "cs-pibt"

    def __init__(self, policy) -> None:
        self.network = LearnedPlanner(policy, NO_RULES)
        if not self.network.fleet_policy:
            raise ValueError("the collision shield ranks a fleet policy's five actions; this is a single-AGV policy "
                             "(its file names no fleet observation)")
        self.shield = CollisionShield()
        self.rule_counts = RuleCounts()

    def reset(self, fleet: FleetGrid, seed: int) -> None:
        self.network.reset(fleet, seed)
        self.shield.reset(fleet, seed)
        self._table = neighbour_table(fleet)
        self.rule_counts = RuleCounts()

    def plan(self, fleet: FleetGrid) -> np.ndarray:
        _, q = self.network.values(fleet)
        actions = self.shield.shielded(fleet, q)
        first = self.network.greedy(q, map_masks(self._table, fleet))
        self.rule_counts.shield += int((actions != first).sum())
        self.rule_counts.agv_steps += len(actions)
        return actions

    def diagnostics(self) -> dict:
        return {"execution_rules": {"shield": True, "right_of_way": False, "patience": None,
                                    "changed_actions": self.rule_counts.as_dict()}}
