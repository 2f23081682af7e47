"""PIBT's step: the vectorised, stack-driven step plans exactly as the textbook recursion does, and long chains of
pushes (an aisle of 1,010 AGVs) go through where recursion would stop at Python's limit."""

from __future__ import annotations

import numpy as np
import pytest

from agv_mujoco.fleet import FleetGrid
from agv_mujoco.fleet.planners.base import actions_between, neighbour_cells
from agv_mujoco.fleet.planners.pibt import CANDIDATES, PIBTStep, candidate_table
from agv_mujoco.maps.generators import warehouse_layout
from agv_mujoco.maps.layout import Layout


def recursive_pibt(moves, cells, dist, priority, noise, allow_rotations, blocked):
    """PIBT as published (Okumura et al.), one recursive call per pushed AGV, with the project's rotation rule:
    the reference the step is checked against."""
    n = len(cells)
    occupant = {c: i for i, c in enumerate(cells)}
    nxt, reserved, deciding = [-1] * n, set(), [False] * n

    def choose(agv, parent):
        here = cells[agv]
        options = sorted((dist[agv][v] + noise[agv][k], v) for k, v in enumerate((here, *moves[here])))
        deciding[agv] = True
        for _, v in options:
            if v in reserved or (parent >= 0 and v == cells[parent]) or (v in blocked and v != here):
                continue
            other = occupant.get(v, -1)
            if not allow_rotations and other >= 0 and other != agv and deciding[other]:
                continue
            reserved.add(v)
            nxt[agv] = v
            if other >= 0 and other != agv and nxt[other] < 0 and not choose(other, agv):
                continue
            deciding[agv] = False
            return True
        reserved.add(here)
        nxt[agv] = here
        deciding[agv] = False
        return False

    for agv in sorted(range(n), key=priority.__getitem__, reverse=True):
        if nxt[agv] < 0:
            choose(agv, -1)
    return nxt


@pytest.mark.parametrize("allow_rotations", [False, True])
def test_the_step_plans_as_the_recursion_on_crowded_warehouse_configurations(allow_rotations):
    layout = warehouse_layout(20, 30, seed=0)
    moves = neighbour_cells(layout)
    step = PIBTStep(candidate_table(moves), allow_rotations)
    for seed in range(30):
        fleet = FleetGrid(layout, 60, seed=seed)
        rng = np.random.default_rng(seed)
        dist = [list(fleet.distances.row(int(g))) for g in fleet.goals]
        priority = rng.random(fleet.n).tolist()
        noise = rng.random((fleet.n, CANDIDATES))
        blocked = set(rng.choice(fleet.free.nonzero()[0], 10).tolist())
        expected = recursive_pibt(moves, fleet.cells.tolist(), dist, priority, noise.tolist(), allow_rotations,
                                  blocked)
        assert step(fleet.cells, fleet.goal_distances_at, priority, noise, blocked) == expected


def test_a_push_down_an_aisle_of_1010_agvs_moves_every_one():
    aisle = Layout.from_text("#" * 1024 + "\nS" + "." * 1022 + "G\n" + "#" * 1024 + "\n")
    fleet = FleetGrid(aisle, 1010, seed=0)
    fleet.place(1024 + np.arange(1010), np.full(1010, 2 * 1024 - 1))
    priority = np.linspace(0.0, 1.0, 1010)[::-1].tolist()  # the AGV at the back pushes everyone ahead
    nxt = PIBTStep(candidate_table(neighbour_cells(aisle)), False)(
        fleet.cells, fleet.goal_distances_at, priority, np.zeros((1010, CANDIDATES)))
    assert nxt == (fleet.cells + 1).tolist()


def test_actions_between_refuse_cells_that_are_not_neighbours():
    assert actions_between(np.array([10, 10, 10, 10, 10]), np.array([0, 20, 9, 11, 10]), 10).tolist() == [
        0, 1, 2, 3, 4]
    with pytest.raises(ValueError, match="not next to"):
        actions_between(np.array([10]), np.array([12]), 10)
