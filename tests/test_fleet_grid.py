"""The fleet's grid rules: conflict detection and resolution, task streams, sensing, and Eq. 3 per AGV."""

from __future__ import annotations

import numpy as np
import pytest

from agv_mujoco.envs import mdp
from agv_mujoco.fleet import FleetGrid, TaskStreams, resolve_moves
from agv_mujoco.fleet.rewards import fleet_rewards
from agv_mujoco.maps.layout import Layout
from agv_mujoco.maps.specs import load_named

UP, DOWN, LEFT, RIGHT, WAIT = range(5)
COLS = 5
OPEN = np.ones(5 * COLS, dtype=bool)


def flat(r: int, c: int) -> int:
    return r * COLS + c


def resolve(cells, actions, free=OPEN, **kw):
    return resolve_moves(np.array([flat(*c) for c in cells]), np.array(actions), free, COLS, **kw)


def test_vertex_conflict_lowest_id_wins():
    res = resolve([(2, 1), (2, 3)], [RIGHT, LEFT])
    assert res.cells.tolist() == [flat(2, 2), flat(2, 3)]
    assert res.vertex.tolist() == [False, True]


def test_swap_refuses_both():
    res = resolve([(2, 1), (2, 2)], [RIGHT, LEFT])
    assert res.cells.tolist() == [flat(2, 1), flat(2, 2)]
    assert res.swap.all() and not res.moved.any()


def test_following_is_allowed_and_refusal_cascades():
    train = resolve([(2, 0), (2, 1), (2, 2)], [RIGHT, RIGHT, RIGHT])
    assert train.moved.all() and not train.conflicts.any()
    # The head bumps the wall of a blocked cell: it stays, and so does everyone behind it.
    free = OPEN.copy()
    free[flat(2, 3)] = False
    blocked = resolve([(2, 0), (2, 1), (2, 2)], [RIGHT, RIGHT, RIGHT], free)
    assert not blocked.moved.any()
    assert blocked.bumped.tolist() == [False, False, True]
    assert blocked.vertex.tolist() == [True, True, False]


def test_moving_into_a_waiting_agv_is_refused():
    res = resolve([(0, 0), (0, 1)], [RIGHT, WAIT])
    assert res.vertex.tolist() == [True, False] and not res.moved.any()


def test_rotation_refused_unless_allowed():
    square = [(1, 1), (1, 2), (2, 2), (2, 1)]
    turn = [RIGHT, DOWN, LEFT, UP]
    refused = resolve(square, turn)
    assert refused.rotation.all() and not refused.moved.any()
    allowed = resolve(square, turn, allow_rotations=True)
    assert allowed.moved.all()
    assert sorted(allowed.cells.tolist()) == sorted(flat(*c) for c in square)
    # Someone following into the rotation is refused with it.
    tail = resolve([*square, (1, 0)], [*turn, RIGHT])
    assert not tail.moved.any() and tail.vertex[4]


def test_resolution_never_puts_two_agvs_in_one_cell():
    rng = np.random.default_rng(0)
    free = rng.random(8 * 8) > 0.2
    for _ in range(200):
        cells = rng.choice(np.flatnonzero(free), size=20, replace=False)
        res = resolve_moves(cells, rng.integers(5, size=20), free, 8)
        assert len(set(res.cells.tolist())) == 20
        assert free[res.cells].all()
        swapped = {(int(a), int(b)) for a, b in zip(cells[res.moved], res.cells[res.moved], strict=True)}
        assert not any((b, a) in swapped for a, b in swapped)


def test_task_streams_are_deterministic_by_seed_and_planner_independent():
    layout = load_named("warehouse-20x30")
    a, b = TaskStreams(layout, 8, seed=3), TaskStreams(layout, 8, seed=3)
    assert np.array_equal(a.starts, b.starts)
    goals_a = [[a.advance(i) for _ in range(5)] for i in range(8)]
    # The same AGV's goals do not depend on when the other AGVs arrive.
    goals_b = [[b.advance(i) for _ in range(5)] for i in reversed(range(8))][::-1]
    assert goals_a == goals_b
    assert not np.array_equal(TaskStreams(layout, 8, seed=4).starts, a.starts)


def test_shelf_tasks_alternate_between_shelf_faces_and_docks():
    layout = load_named("warehouse-20x30")
    streams = TaskStreams(layout, 4, kind="shelves", seed=0)
    for agv in range(4):
        for leg in range(6):
            r, c = divmod(int(streams.goals[agv]), layout.cols)
            if leg % 2 == 0:
                assert any(layout.value(n) == -1 and layout.inside(n)
                           for n in ((r - 1, c), (r + 1, c), (r, c - 1), (r, c + 1))), "a pick at a shelf face"
            else:
                assert r in (0, layout.rows - 1), "a drop at a dock"
            previous = streams.goals[agv]
            assert streams.advance(agv) != previous


def test_too_many_agvs_is_an_error():
    layout = Layout.from_text("S.\n.G\n")
    with pytest.raises(ValueError, match="do not fit"):
        FleetGrid(layout, 4)


def test_other_agvs_read_as_obstacles_and_own_goal_as_one():
    layout = Layout.from_text("S...\n....\n...G\n")
    fleet = FleetGrid(layout, 2, tasks="uniform", seed=0)
    fleet.place([1 * 4 + 1, 1 * 4 + 2], [0 * 4 + 1, 2 * 4 + 3])
    sensed = fleet.sense()
    assert sensed[0].tolist() == [1, 0, 0, -1]  # own goal above, the other AGV to the right
    assert sensed[1].tolist() == [0, 0, -1, 0]
    obs = fleet.observations()
    for i in range(2):
        cell, goal = divmod(int(fleet.cells[i]), 4), divmod(int(fleet.goals[i]), 4)
        assert np.array_equal(obs[i], mdp.observation(cell, goal, layout.shape, tuple(sensed[i]), mdp.MDPConfig()))


def test_fleet_rewards_match_the_single_agv_mdp():
    layout = load_named("warehouse-20x30")
    rng = np.random.default_rng(1)
    for config in (mdp.MDPConfig(), mdp.MDPConfig(rho="multiply", step_penalty="linear")):
        prev, cur, goal = (rng.integers(0, 20, size=(50, 2)) for _ in range(3))
        cur[:5] = goal[:5]
        blocked = rng.random(50) < 0.3
        ours = fleet_rewards(prev, cur, goal, blocked, 7, layout.rows, layout.cols, config)
        for i in range(50):
            single = mdp.reward(tuple(prev[i]), tuple(cur[i]), tuple(goal[i]), bool(blocked[i]), 7, layout.shape,
                                config)
            assert ours[i] == pytest.approx(single.total)


def test_arrival_hands_out_the_next_goal_and_counts_the_task():
    layout = Layout.from_text("S...G\n#####\n")
    fleet = FleetGrid(layout, 1, tasks="uniform", seed=0)
    fleet.place([0], [1])
    step = fleet.step(np.array([RIGHT]))
    assert step.arrived[0] and fleet.metrics.tasks == 1
    assert fleet.goals[0] != 1
    assert fleet.report()["mean_task_time_ratio"] == 1.0


def test_deadlock_counted_after_the_window_without_progress():
    layout = Layout.from_text("S...G\n#####\n")
    fleet = FleetGrid(layout, 1, tasks="uniform", seed=0, deadlock_window=5)
    for _ in range(12):
        fleet.step(np.array([WAIT]))
    assert fleet.metrics.deadlocks == 1 and fleet.metrics.global_deadlocks == 1
