"""Shortest paths: BFS lengths and A* paths agree, and paths are valid 4-connected walks."""

from __future__ import annotations

from hypothesis import given
from strategies import layouts

from agv_mujoco.maps.planning import distance_field, optimal_action, shortest_length, shortest_path


@given(layouts())
def test_astar_path_matches_bfs_length(layout) -> None:
    path = shortest_path(layout.obstacles, layout.start, layout.goal)
    assert path[0] == layout.start and path[-1] == layout.goal
    assert len(path) - 1 == shortest_length(layout.obstacles, layout.start, layout.goal)
    for a, b in zip(path, path[1:], strict=False):
        assert abs(a[0] - b[0]) + abs(a[1] - b[1]) == 1 and layout.is_free(b)


@given(layouts())
def test_following_optimal_actions_reaches_the_goal_in_the_optimal_number_of_moves(layout) -> None:
    from agv_mujoco.maps.planning import ACTION_DELTAS

    field = distance_field(layout.obstacles, layout.goal)
    cell, moves = layout.start, 0
    while (action := optimal_action(layout.obstacles, field, cell)) is not None:
        cell = (cell[0] + ACTION_DELTAS[action][0], cell[1] + ACTION_DELTAS[action][1])
        moves += 1
    assert cell == layout.goal and moves == field[layout.start]
