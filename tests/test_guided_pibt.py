"""PIBT on a guidance graph: neutral guidance is PIBT move for move, costs follow the preferences, and a learned
guidance file trains, saves and drives `agv fleet` and `agv bench fleet`."""

from __future__ import annotations

import json

import numpy as np
import pytest
from cli_helpers import agv, one_line

from agv_mujoco.agents import load_policy
from agv_mujoco.fleet import FleetGrid, make_planner, run_grid
from agv_mujoco.fleet.guidance_graph import FIRST, SECOND, STRENGTH, OneWayStreets, move_costs
from agv_mujoco.fleet.lanes import free_cells, lane_features
from agv_mujoco.fleet.planners import policy_planner
from agv_mujoco.fleet.planners.guided import GivenPreferences, GuidedPIBTPlanner, LearnedGuidance
from agv_mujoco.maps.generators import warehouse_layout
from agv_mujoco.maps.layout import Layout
from agv_mujoco.maps.planning import FreeCellGraph

LANE = Layout.from_text("######\nS....G\n######\n")
"""One lane of six free cells, flat cells 6 to 11."""


@pytest.fixture(scope="module")
def guidance_file(tmp_path_factory):
    """A guidance file trained by the command a user runs, a few runs long."""
    from agv_mujoco.cli import main

    path = tmp_path_factory.mktemp("guidance") / "guidance.pt"
    assert main(["fleet", "train-guidance", "--runs", "4", "--draws-per-map", "2", "--steps", "20",
                 "--validate-every", "4", "--out", str(path)]) == 0
    return path


def test_a_trained_guidance_file_names_its_command(guidance_file):
    training = load_policy(guidance_file).meta["guidance_training"]
    assert training["command"].startswith("agv fleet train-guidance --runs 4 --draws-per-map 2 --steps 20")
    assert [v["run"] for v in training["validations"]] == [4]


def test_neutral_guidance_plans_exactly_as_pibt():
    layout = warehouse_layout(20, 30, seed=0)
    neutral = GuidedPIBTPlanner(GivenPreferences(np.zeros((len(free_cells(layout)), 2))))
    plain, guided = (FleetGrid(layout, 40, seed=2) for _ in range(2))
    pibt = make_planner("pibt")
    pibt.reset(plain, 2)
    neutral.reset(guided, 2)
    for _ in range(80):
        actions = pibt.plan(plain)
        assert np.array_equal(neutral.plan(guided), actions)
        plain.step(actions)
        guided.step(actions)
    assert plain.metrics.tasks > 0


def test_a_move_against_the_preference_costs_the_strength():
    preferences = np.array([[SECOND, 0]] * 6)  # every cell of the lane prefers right
    costs = move_costs(preferences)
    assert costs[:, 2].tolist() == [STRENGTH] * 6 and costs[:, [0, 1, 3]].max() == 1
    graph = FreeCellGraph(LANE.obstacles)
    reversed_costs = graph.reversed_costs(costs)
    assert graph.costs_to(6, reversed_costs).tolist() == [0, 3, 6, 9, 12, 15]     # to the left end: against
    assert graph.costs_to(11, reversed_costs).tolist() == [5, 4, 3, 2, 1, 0]       # to the right end: with it
    assert np.array_equal(graph.costs_to(8, graph.reversed_costs(np.ones((6, 4)))), graph.distances_from(8))


def test_one_way_streets_alternate_rows_and_columns():
    layout = warehouse_layout(12, 14, seed=0)
    r, c = np.divmod(free_cells(layout), layout.cols)
    preferences = OneWayStreets().preferences(layout)
    assert (preferences[r % 2 == 0, 0] == SECOND).all() and (preferences[r % 2 == 1, 0] == FIRST).all()
    assert (preferences[c % 2 == 0, 1] == SECOND).all() and (preferences[c % 2 == 1, 1] == FIRST).all()
    features = lane_features(layout)
    assert features.shape == (2 * len(r), 10)
    assert np.array_equal(features[:, 0], np.repeat([0, 1], len(r)))        # the axis of each decision
    assert np.array_equal(features[:, 1], np.concatenate([r % 2, c % 2]))  # the parity of the cell's line


@pytest.mark.slow
def test_guided_planners_never_collide_on_either_rule_set(guidance_file):
    layout = warehouse_layout(20, 30, seed=1)
    for planner in (make_planner("one-way-pibt"), policy_planner(load_policy(guidance_file))):
        for rotations in (False, True):
            report = run_grid(layout, 60, planner, 150, seed=0, allow_rotations=rotations).report
            assert report["collisions"]["total"] == 0 and report["tasks_completed"] > 0


def test_a_fleet_policy_is_not_a_guidance():
    with pytest.raises(ValueError, match="not a guidance policy"):
        LearnedGuidance(load_policy("policies/fleet-heuristic-8.pt"))


@pytest.mark.slow
def test_the_commands_run_a_guidance_file(guidance_file, tmp_path, capsys):
    out = tmp_path / "fleet.json"
    assert agv(capsys, "fleet", "--agvs", "12", "--steps", "60", "--policy", str(guidance_file),
               "--json", str(out))[0] == 0
    assert json.loads(out.read_text())["planner"] == "guided-pibt"
    code, _, err = agv(capsys, "fleet", "--agvs", "12", "--policy", str(guidance_file), "--execution", "network")
    assert code == 2 and "not a fleet policy" in one_line(err)
    code, out_text, _ = agv(capsys, "bench", "fleet", "--suite", "movingai-warehouse", "--planner", "pibt",
                            "--policy", str(guidance_file), "--agents", "20", "--seeds", "1", "--steps", "30")
    assert code == 0 and "guided-pibt:guidance (goals / step)" in out_text
    code, _, err = agv(capsys, "bench", "fleet", "--suite", "movingai-warehouse", "--policy", "missing.pt")
    assert code == 2 and "--policy missing.pt" in one_line(err)
