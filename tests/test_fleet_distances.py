"""The fleet's distance fields: compact fields on free cells equal the wavefront's, shared per goal, kept while an
AGV heads there and evicted least recently used after."""

from __future__ import annotations

import numpy as np
import pytest

from agv_mujoco.fleet import FleetGrid
from agv_mujoco.fleet.distances import DistanceTable
from agv_mujoco.maps.benchmark_maps import benchmark_layout
from agv_mujoco.maps.generators import warehouse_layout
from agv_mujoco.maps.layout import Layout
from agv_mujoco.maps.planning import UNREACHABLE, FreeCellGraph, distance_field

POCKET = Layout.from_text("""\
S.........
.##..#.##.
.#...#..#.
.#.###..#.
....#....G
######.###
...#......
""")
"""Two regions (the bottom-left pocket is cut off) and corridors one cell wide."""


@pytest.mark.parametrize("layout", [POCKET, warehouse_layout(20, 30, seed=0),
                                    benchmark_layout("wfi_warehouse")],
                         ids=["pocket", "warehouse-20x30", "wfi_warehouse"])
def test_breadth_first_fields_equal_the_wavefront_on_every_free_cell(layout):
    graph = FreeCellGraph(layout.obstacles)
    sources = graph.cells[:: max(1, len(graph.cells) // 25)]
    for source in sources.tolist():
        expected = distance_field(layout.obstacles, divmod(source, layout.cols)).ravel()
        assert np.array_equal(graph.distances_from(source), expected[graph.cells])


def test_a_field_from_an_obstacle_reaches_nothing():
    graph = FreeCellGraph(POCKET.obstacles)
    assert (graph.distances_from(POCKET.cols + 1) == UNREACHABLE).all()  # (1, 1) is a wall


def test_lookup_and_rows_give_the_wavefront_distances_with_minus_one_off_the_region():
    table = DistanceTable(POCKET)
    goal = POCKET.cols * 4 + 9
    expected = distance_field(POCKET.obstacles, divmod(goal, POCKET.cols)).ravel()
    row = table.pin(goal)
    cells = np.arange(POCKET.rows * POCKET.cols)
    assert np.array_equal(table.lookup(np.array([row]), cells), expected)
    assert list(table.row(goal)) == expected.tolist()
    assert table.dtype == np.uint16


def test_a_pinned_field_stays_and_released_ones_leave_least_recent_first():
    one_field = (len(FreeCellGraph(POCKET.obstacles).cells) + 1) * 2
    table = DistanceTable(POCKET, cache_bytes=one_field)
    a, b, c = 0, 9, POCKET.cols * 4 + 9
    table.pin(a)
    table.pin(b)
    table.pin(b)
    table.unpin(b)                  # still pinned once
    table.pin(c)
    table.unpin(a)                  # cached: the cache holds one field
    table.unpin(c)                  # cached, and a leaves
    assert table.computed == 3
    table.pin(c)
    table.pin(b)
    assert table.computed == 3      # c was cached, b pinned all along
    table.pin(a)
    assert table.computed == 4      # a was evicted
    assert np.array_equal(table.lookup(np.array([table.pin(a)]), np.array([a, b])), [0, 9])


def test_the_fleet_reads_every_agvs_distance_from_its_own_goal_field():
    layout = warehouse_layout(20, 30, seed=0)
    fleet = FleetGrid(layout, 12, seed=3)
    for _ in range(40):
        fleet.step(np.random.default_rng(fleet.t).integers(5, size=fleet.n))
    fields = np.stack([distance_field(layout.obstacles, divmod(int(g), layout.cols)).ravel() for g in fleet.goals])
    assert np.array_equal(fleet.goal_distances(), fields[np.arange(fleet.n), fleet.cells])
    around = np.random.default_rng(0).integers(layout.rows * layout.cols, size=(fleet.n, 5))
    assert np.array_equal(fleet.goal_distances_at(around), np.take_along_axis(fields, around, axis=1))
