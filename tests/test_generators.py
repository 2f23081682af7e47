"""Generators: always solvable, deterministic per seed, the density that was asked for."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from agv_mujoco.maps.generators import maze_layout, random_layout, random_task, u_trap_layout, warehouse_layout
from agv_mujoco.maps.layout import LayoutError
from agv_mujoco.maps.planning import reachable, shortest_length
from agv_mujoco.maps.specs import load_named, resolve


@given(st.integers(2, 40), st.integers(2, 40), st.floats(0.0, 0.6), st.integers(0, 10_000))
@settings(max_examples=60, deadline=None)
def test_random_layouts_are_solvable_and_deterministic(rows, cols, density, seed) -> None:
    a = random_layout(rows, cols, density, seed=seed)
    b = random_layout(rows, cols, density, seed=seed)
    assert np.array_equal(a.obstacles, b.obstacles)
    assert a.start == (0, 0) and a.goal == (rows - 1, cols - 1)
    assert reachable(a.obstacles, a.start, a.goal)


@given(st.integers(40, 80), st.floats(0.05, 0.45), st.integers(0, 10_000))
@settings(max_examples=25, deadline=None)
def test_density_within_three_points_on_large_maps(side, density, seed) -> None:
    layout = random_layout(side, side, density, seed=seed)
    assert abs(layout.density - density) <= 0.03


def test_different_seeds_differ() -> None:
    assert not np.array_equal(random_layout(20, 20, seed=1).obstacles, random_layout(20, 20, seed=2).obstacles)


@given(
    st.integers(8, 40),
    st.integers(8, 40),
    st.integers(1, 3),
    st.integers(1, 6),
    st.integers(1, 2),
    st.integers(0, 2),
    st.integers(0, 1000),
)
@settings(max_examples=60, deadline=None)
def test_warehouse_layouts(rows, cols, block_rows, block_cols, aisle, docks, seed) -> None:
    try:
        layout = warehouse_layout(rows, cols, (block_rows, block_cols), aisle, docks, seed=seed)
    except LayoutError as exc:  # only a map too small for its docks may be refused
        assert "dock rows" in str(exc)
        return
    assert reachable(layout.obstacles, layout.start, layout.goal)
    assert not layout.obstacles[:docks].any() and not layout.obstacles[rows - docks :].any()
    assert layout == warehouse_layout(rows, cols, (block_rows, block_cols), aisle, docks, seed=seed)


def test_warehouse_has_shelf_blocks_and_aisles() -> None:
    layout = warehouse_layout(20, 30, (2, 5), 1, 2, seed=0)
    rows_with_shelves = [r for r in range(20) if layout.obstacles[r].any()]
    assert rows_with_shelves and layout.density > 0.3
    # every free cell is reachable from the start: aisles connect the whole floor
    free = layout.free_cells()
    assert all(shortest_length(layout.obstacles, layout.start, c) is not None for c in free)


@pytest.mark.parametrize(("name", "side", "optimal"), [("paper-10", 10, 18), ("paper-30", 30, 62)])
def test_paper_maps(name, side, optimal) -> None:
    layout = load_named(name)
    assert layout.shape == (side, side)
    assert abs(layout.density - 0.2) < 0.02
    assert shortest_length(layout.obstacles, layout.start, layout.goal) == optimal


@given(st.integers(0, 1000))
def test_random_task_is_valid(seed) -> None:
    layout = random_task(load_named("paper-10"), seed)
    assert layout.start != layout.goal and reachable(layout.obstacles, layout.start, layout.goal)


def test_map_specs(tmp_path) -> None:
    assert resolve("paper-10").fixed
    src = resolve("random:12x14:0.3")
    rng = np.random.default_rng(0)
    a, b = src.sample(rng), src.sample(rng)
    assert a.shape == (12, 14) and not np.array_equal(a.obstacles, b.obstacles)
    assert resolve("warehouse:20x30:2x5:1:2").sample(rng).shape == (20, 30)
    random_layout(5, 5, seed=1).save(tmp_path / "a.txt")
    random_layout(6, 6, seed=1).save(tmp_path / "b.txt")
    assert len(resolve(str(tmp_path)).layouts) == 2
    for bad in ("random:10", "random:10x10:abc", "nowhere", str(tmp_path / "missing.txt")):
        with pytest.raises(LayoutError):
            resolve(bad)


@given(st.integers(8, 40), st.integers(8, 40), st.integers(0, 10_000))
@settings(max_examples=40, deadline=None)
def test_u_traps_are_solvable_deterministic_and_trap_the_greedy_line(rows, cols, seed) -> None:
    a = u_trap_layout(rows, cols, seed=seed)
    assert np.array_equal(a.obstacles, u_trap_layout(rows, cols, seed=seed).obstacles)
    assert a.shape == (rows, cols) and reachable(a.obstacles, a.start, a.goal)
    # The start sits in the cup: three of its four straight lines of sight end at a shelf, not at the map edge.
    walled = 0
    for dr, dc in ((-1, 0), (1, 0), (0, -1), (0, 1)):
        r, c = a.start
        while 0 <= r < rows and 0 <= c < cols and not a.obstacles[r, c]:
            r, c = r + dr, c + dc
        walled += 0 <= r < rows and 0 <= c < cols
    assert walled >= 3


@pytest.mark.parametrize("rows,cols", [(11, 11), (15, 21), (10, 12)])
def test_perfect_mazes_have_one_corridor_between_any_two_cells(rows, cols) -> None:
    maze = maze_layout(rows, cols, seed=3)
    free = int((~maze.obstacles).sum())
    edges = int(
        (~maze.obstacles[1:] & ~maze.obstacles[:-1]).sum() + (~maze.obstacles[:, 1:] & ~maze.obstacles[:, :-1]).sum()
    )
    assert edges == free - 1  # a spanning tree of the free cells: no loops, all connected
    braided = maze_layout(rows, cols, 0.3, seed=3)
    assert braided.obstacles.sum() < maze.obstacles.sum()


def test_trap_and_maze_specs_resolve() -> None:
    rng = np.random.default_rng(0)
    assert resolve("utrap:12x14").sample(rng).shape == (12, 14)
    assert resolve("maze:11x11:0.2").sample(rng).name == "maze-11x11"
    with pytest.raises(LayoutError):
        resolve("maze:11x11:0.2:3")
    with pytest.raises(LayoutError):
        resolve("utrap:5x5")


def test_training_mix_draws_warehouses_and_random_fields_in_the_side_range() -> None:
    source, rng = resolve("mix:10-16"), np.random.default_rng(0)
    layouts = [source.sample(rng) for _ in range(40)]
    assert {layout.name.split("-")[0] for layout in layouts} == {"warehouse", "random"}
    assert all(10 <= side <= 16 for layout in layouts for side in layout.shape)
    with pytest.raises(LayoutError):
        resolve("mix:30-10")


def test_trap_mix_shares_choose_the_kinds_and_default_to_a_fifth_each() -> None:
    def kinds(spec: str) -> list[str]:
        source, rng = resolve(spec), np.random.default_rng(3)
        return [source.sample(rng).name.split("-")[0] for _ in range(200)]

    default = kinds("mix:10-16:traps")
    assert kinds("mix:10-16:traps:utrap=0.2:maze=0.2") == default  # the shares named are the defaults' draws
    assert 25 <= default.count("maze") <= 55 and 25 <= default.count("utrap") <= 55
    more_mazes = kinds("mix:10-16:traps:maze=0.4")
    assert 60 <= more_mazes.count("maze") <= 100 and 25 <= more_mazes.count("utrap") <= 55
    assert set(kinds("mix:10-16:traps:utrap=0:maze=1")) == {"maze"}


@pytest.mark.parametrize("spec", ["mix:10-16:traps:maze=0.7:utrap=0.4", "mix:10-16:traps:maze=-0.1",
                                  "mix:10-16:traps:maze=", "mix:10-16:traps:dock=0.1", "mix:10-16:maze=0.4",
                                  "mix:10-16:traps:maze=nan"])
def test_trap_mix_refuses_shares_it_cannot_draw(spec: str) -> None:
    with pytest.raises(LayoutError):
        resolve(spec)
