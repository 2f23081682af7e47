"""Fleet planners: the coordinating ones never conflict or deadlock; the learned one runs the MDP's policy."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from cli_helpers import agv, one_line

from agv_mujoco.agents import load_policy
from agv_mujoco.fleet import LearnedPlanner, Planner, make_planner, planners, run_grid
from agv_mujoco.maps.generators import warehouse_layout

POLICIES = Path(__file__).resolve().parents[1] / "policies"


@pytest.fixture(scope="module")
def small_warehouse():
    return warehouse_layout(12, 14, seed=0)


@pytest.mark.parametrize("name", ["prioritised", "pibt"])
@pytest.mark.parametrize("agvs", [4, 12])
def test_classical_planners_never_collide_nor_deadlock(small_warehouse, name, agvs):
    run = run_grid(small_warehouse, agvs, make_planner(name), steps=300, seed=1, keep_log=True)
    report = run.report
    assert report["collisions"]["total"] == 0
    assert report["deadlocks"] == 0
    assert report["tasks_completed"] >= agvs  # every AGV keeps finishing tasks
    # The log itself: one cell per AGV at every step, moves of at most one cell, no swaps.
    cols = small_warehouse.cols
    for before, after in zip(run.cells[:-1], run.cells[1:], strict=True):
        assert len(set(after.tolist())) == agvs
        dr, dc = np.divmod(after, cols)[0] - np.divmod(before, cols)[0], after % cols - before % cols
        assert (np.abs(dr) + np.abs(dc) <= 1).all()
        pairs = {(int(a), int(b)) for a, b in zip(before, after, strict=True) if a != b}
        assert not any((b, a) in pairs for a, b in pairs)


def test_coordination_beats_random_moves(small_warehouse):
    random = run_grid(small_warehouse, 8, make_planner("random"), 200, seed=0).report
    pibt = run_grid(small_warehouse, 8, make_planner("pibt"), 200, seed=0).report
    assert random["collisions"]["total"] > 0
    assert pibt["tasks_completed"] > 5 * max(random["tasks_completed"], 1)


def test_same_seed_same_run(small_warehouse):
    a = run_grid(small_warehouse, 6, make_planner("prioritised"), 100, seed=2, keep_log=True)
    b = run_grid(small_warehouse, 6, make_planner("prioritised"), 100, seed=2, keep_log=True)
    assert np.array_equal(a.cells, b.cells)


def test_learned_planner_acts_on_each_agvs_own_observation(small_warehouse):
    policy = load_policy(POLICIES / "bper-paper10-6d.pt")
    planner = LearnedPlanner(policy)
    run = run_grid(small_warehouse, 6, planner, 100, seed=0, keep_log=True)
    fleet = run.fleet
    obs = fleet.observations()
    q = policy.q_values(obs)
    expected = np.where(obs[:, 2:6] != -1, q, -np.inf).argmax(axis=1)
    assert np.array_equal(planner.plan(fleet), expected)
    assert run.report["bumps"] == 0  # it never asks to move into what it senses as blocked


def test_unknown_planner_is_an_error():
    with pytest.raises(ValueError, match="unknown planner"):
        make_planner("astar")


def test_learned_lidar_view_sees_other_agvs_and_equals_the_single_agv_env_alone(small_warehouse):
    from types import SimpleNamespace

    from agv_mujoco.envs.agv_env import AGVEnv
    from agv_mujoco.envs.mdp import MDPConfig
    from agv_mujoco.fleet import FleetGrid

    config = MDPConfig(observation="lidar")
    planner = LearnedPlanner(SimpleNamespace(mdp=config.to_dict(), meta={}))
    fleet = FleetGrid(small_warehouse, 2, tasks="uniform", seed=0)
    cols = small_warehouse.cols
    free = [c for c in range(small_warehouse.rows * cols) if fleet.free[c]]
    # AGV 1 far away first: AGV 0's view is the single-AGV env's.
    fleet.place([free[0], free[-1]], [free[5], free[6]])
    env = AGVEnv(small_warehouse, mdp_config=config)
    single, _ = env.reset(options={"start": divmod(free[0], cols), "goal": divmod(free[5], cols)})
    alone = planner.observations(fleet)[0]
    assert np.allclose(alone, single)
    # AGV 1 right next to it (east): the neighbour value and the eastward beams now stop one cell away.
    east = free[0] + 1
    fleet.place([free[0], east], [free[5], free[6]])
    crowded = planner.observations(fleet)[0]
    assert crowded[5] == -1 and alone[5] != -1
    assert crowded[6 + 3:].sum() < alone[6 + 3:].sum()


@pytest.mark.slow
def test_parameter_shared_training_writes_a_policy_the_fleet_runs(tmp_path, small_warehouse, capsys):
    out, history = tmp_path / "shared.pt", tmp_path / "history.json"
    code, printed, err = agv(capsys, "fleet", "train", "--stages", "3:60", "--segment", "30", "--out", str(out),
                             "--history", str(history))
    assert code == 0 and f"wrote {out}" in printed, err
    policy = load_policy(out)
    assert policy.meta["fleet_training"]["command"].startswith("agv fleet train --map warehouse-20x30 --stages 3:60")
    assert len(json.loads(history.read_text())) == 2  # one row per 30-step segment
    planner = LearnedPlanner(policy)
    assert planner.fleet_policy  # acts on the fleet observation, whatever map it is run on
    report = run_grid(small_warehouse, 3, planner, 20, seed=0).report
    assert report["steps"] == 20 and report["bumps"] == 0


@pytest.mark.parametrize("argv, message", [
    (["--stages", "3:0"], "--stages: expected AGVS:STEPS,... with positive numbers"),
    (["--segment", "0"], "--segment: must be at least 1"),
    (["--map", "nowhere:3"], "--map nowhere:3"),
    (["--out", "DIR"], "--out DIR is a directory"),
])
def test_fleet_train_refuses_bad_arguments_in_one_line(tmp_path, capsys, argv, message):
    argv = [str(tmp_path) if a == "DIR" else a for a in argv]
    message = message.replace("DIR", str(tmp_path))
    code, _, err = agv(capsys, "fleet", "train", "--out", str(tmp_path / "p.pt"), *argv)
    assert code == 2 and message in one_line(err)
    assert not (tmp_path / "p.pt").exists()


def test_memory_policies_remember_per_agv_and_task(small_warehouse):
    """The "memory" kind in the fleet: an AGV alone sees what the single-AGV env shows over the same moves (its own
    scans and visits accumulate alike), and a new goal starts a new memory, as a new episode does."""
    from types import SimpleNamespace

    from agv_mujoco.envs.agv_env import AGVEnv
    from agv_mujoco.envs.mdp import MDPConfig
    from agv_mujoco.fleet import FleetGrid
    from agv_mujoco.maps.planning import shortest_path

    config = MDPConfig(observation="memory")
    planner = LearnedPlanner(SimpleNamespace(mdp=config.to_dict(), meta={}))
    fleet = FleetGrid(small_warehouse, 2, tasks="uniform", seed=0)
    cols = small_warehouse.cols
    free = [c for c in range(small_warehouse.rows * cols) if fleet.free[c]]
    start, goal = divmod(free[0], cols), divmod(free[40], cols)
    fleet.place([free[0], free[-1]], [free[40], free[-2]])
    env = AGVEnv(small_warehouse, mdp_config=config)
    single, _ = env.reset(options={"start": start, "goal": goal})
    assert np.array_equal(planner.observations(fleet)[0], single)
    path = shortest_path(small_warehouse.obstacles, start, goal)
    moves = {(-1, 0): 0, (1, 0): 1, (0, -1): 2, (0, 1): 3}
    for a, b in list(zip(path, path[1:], strict=False))[:6] + [(path[6], path[5])]:  # six steps on, one back
        action = moves[(b[0] - a[0], b[1] - a[1])]
        fleet.step(np.array([action, 4]))
        single, *_ = env.step(action)
        assert np.array_equal(planner.observations(fleet)[0], single)
    remembered = planner.observations(fleet)[0]
    here = int(fleet.cells[0])
    fleet.place([here, int(fleet.cells[1])], [free[41], free[-2]])  # a new task from where it stands
    single, _ = env.reset(options={"start": divmod(here, cols), "goal": divmod(free[41], cols)})
    fresh = planner.observations(fleet)[0]
    assert not np.array_equal(fresh, remembered)
    assert np.array_equal(fresh, single)


class _StayPut(Planner):
    """A planner a user adds: every AGV waits."""

    name = "stay"

    def plan(self, fleet):
        return np.full(fleet.n, 4, dtype=np.int64)


def test_a_registered_planner_is_made_by_name(small_warehouse, monkeypatch):
    monkeypatch.setattr(planners, "PLANNERS", planners.PLANNERS.copy())  # register_planner writes this global
    planners.register_planner("stay", _StayPut)
    run = run_grid(small_warehouse, 4, make_planner("stay"), steps=20, seed=0)
    assert run.report["planner"] == "stay" and run.report["tasks_completed"] == 0
    with pytest.raises(ValueError, match="letters, digits"):
        planners.register_planner("two words", _StayPut)


def test_planner_names_take_either_spelling():
    assert type(make_planner("prioritized")) is type(make_planner("prioritised"))
    with pytest.raises(ValueError, match="unknown planner 'astar'; choose one of prioritised, pibt"):
        make_planner("astar")
