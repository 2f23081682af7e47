"""The fleet policy: its observation's channels, a short seeded training that beats random moves, its policy file."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from agv_mujoco.agents import load_policy
from agv_mujoco.fleet import FleetGrid, LearnedPlanner, make_planner, run_grid
from agv_mujoco.fleet.observation import (
    CHANNELS,
    FLEET_OBS_DIM,
    channel,
    fleet_heuristic_observations,
    precedence,
)
from agv_mujoco.fleet.training import FLEET_ACTIONS, save_fleet_policy, train_fleet_policy
from agv_mujoco.maps.layout import Layout
from agv_mujoco.maps.specs import load_named

UP, DOWN, LEFT, RIGHT = range(4)


def corridor(length: int = 7) -> Layout:
    """One free row between two shelf rows: AGVs meet head-on and cannot pass."""
    grid = np.ones((3, length), dtype=bool)
    grid[1] = False
    return Layout(grid, (1, 0), (1, length - 1), name="corridor")


def flat(layout: Layout, r: int, c: int) -> int:
    return r * layout.cols + c


def test_heuristic_channels_follow_the_distance_field_and_the_neighbours():
    layout = load_named("warehouse-20x30")
    fleet = FleetGrid(layout, 3, seed=0)
    # Open top rows. AGV 0 at (1, 5) heading right; AGV 1 at (1, 6) heading left (head-on with AGV 0); AGV 2 at
    # (2, 7) heading for (0, 7), so its way up passes (1, 7), AGV 1's right neighbour.
    fleet.place(np.array([flat(layout, 1, 5), flat(layout, 1, 6), flat(layout, 2, 7)]),
                np.array([flat(layout, 1, 12), flat(layout, 1, 0), flat(layout, 0, 7)]))
    obs = fleet_heuristic_observations(fleet)
    assert obs.shape == (3, FLEET_OBS_DIM) and len(CHANNELS) == 6
    assert channel(obs, "toward")[0].tolist() == [False, False, False, True]  # only right shortens AGV 0's path
    assert channel(obs, "toward")[2].tolist() == [True, False, False, False]
    assert channel(obs, "agv")[0].tolist() == [False, False, False, True]
    assert obs[0, 2 + RIGHT] == -1  # Eq. 2: another AGV reads as an obstacle
    assert channel(obs, "agv_wants_mine")[0, RIGHT] and channel(obs, "agv_wants_mine")[1, LEFT]
    # Equal task ages: the lower id has precedence, so of the two head-on AGVs only AGV 1 sees the other first.
    assert precedence(fleet)[0] > precedence(fleet)[1] > precedence(fleet)[2]
    assert channel(obs, "agv_first")[1, LEFT] and not channel(obs, "agv_first")[0, RIGHT]
    assert obs[1, -1] == 1.0 and obs[0, -1] == 0.0  # AGV 1 is pushed: AGV 0 wants its cell and ranks above it
    # (1, 7), right of AGV 1, is next to AGV 2, which wants it but ranks below AGV 1 (even before the push).
    assert channel(obs, "rival_wants")[1, RIGHT] and not channel(obs, "rival_first")[1, RIGHT]
    # ... and for AGV 2, its way up (1, 7) is next to AGV 1, which ranks above it: the right of way is AGV 1's.
    assert channel(obs, "rival_first")[2, UP]


def test_a_pushed_agv_ranks_just_below_its_pusher():
    layout = corridor()
    fleet = FleetGrid(layout, 2, seed=0)
    fleet.place(np.array([flat(layout, 1, 2), flat(layout, 1, 3)]), np.array([flat(layout, 1, 6), flat(layout, 1, 0)]))
    obs = fleet_heuristic_observations(fleet)
    # Head-on in a corridor: AGV 1 is pushed (it must back off), AGV 0 still sees it as not first.
    assert obs[1, -1] == 1.0 and obs[0, -1] == 0.0
    assert channel(obs, "agv_first")[1, LEFT] and not channel(obs, "agv_first")[0, RIGHT]


@pytest.fixture(scope="module")
def short_training():
    layout = load_named("warehouse-20x30")
    learner, summary = train_fleet_policy(layout, [(4, 400), (8, 600)], seed=0)
    return layout, learner, summary


def test_a_short_seeded_training_beats_random_moves(short_training, tmp_path):
    layout, learner, summary = short_training
    assert [row["agvs"] for row in summary["history"]] == [4] * 4 + [8] * 6
    path = tmp_path / "fleet.pt"
    save_fleet_policy(path, learner, summary)
    policy = load_policy(path)
    assert policy.module.spec.n_actions == len(FLEET_ACTIONS) == 5
    assert policy.spec["actions"] == ["up", "down", "left", "right", "wait"]  # what an ONNX export records
    assert policy.meta["fleet_observation"] == "fleet-heuristic"
    learned = [run_grid(layout, 8, LearnedPlanner(policy), 300, seed=s).report for s in (0, 1)]
    random = [run_grid(layout, 8, make_planner("random"), 300, seed=s).report for s in (0, 1)]
    learned_tasks = sum(r["tasks_completed"] for r in learned)
    assert learned_tasks > 3 * max(1, sum(r["tasks_completed"] for r in random))
    # Same file, same seed: the same run (greedy acting, seeded tasks).
    again = run_grid(layout, 8, LearnedPlanner(load_policy(path)), 300, seed=0).report
    assert again["tasks_completed"] == learned[0]["tasks_completed"]


def test_the_fleet_policy_runs_from_the_command_line(short_training, tmp_path, capsys):
    from tests.cli_helpers import agv

    _, learner, summary = short_training
    path = tmp_path / "fleet.pt"
    save_fleet_policy(path, learner, summary)
    out = tmp_path / "run.json"
    code, stdout, _ = agv(capsys, "fleet", "--policy", str(path), "--agvs", "4", "--steps", "50", "--json", str(out))
    assert code == 0
    assert "learned on warehouse-20x30: 4 AGVs, 50 steps" in stdout
    assert json.loads(out.read_text())["policy"] == str(path)


@pytest.mark.slow
def test_a_drawn_stage_trains_across_generated_maps_and_densities(tmp_path):
    """`drawn` AGVs: every restart is a different generated warehouse with its own crowd, reproducible from the
    seed; the weights are selected on the generated validation maps and saved with the curriculum."""
    from agv_mujoco.cli.fleet_train_cmd import stages
    from agv_mujoco.fleet.training import DRAWN

    assert stages("4:100,drawn:300") == [(4, 100), (DRAWN, 300)]
    layout = load_named("warehouse-20x30")
    _, summary = train_fleet_policy(layout, [(DRAWN, 300)], seed=3, restart=100, validate_every=300)
    crowds = [row["agvs"] for row in summary["history"]]
    assert len(set(crowds)) == 3 and min(crowds) >= 8  # one crowd per restart, three different ones
    assert len(summary["validations"]) == 1
    learner, again = train_fleet_policy(layout, [(DRAWN, 300)], seed=3, restart=100, validate_every=300)
    assert [row["agvs"] for row in again["history"]] == crowds
    path = tmp_path / "drawn.pt"
    save_fleet_policy(path, learner, again)
    assert load_policy(path).meta["fleet_training"]["stages"] == [[DRAWN, 300]]


def test_the_fleet_planner_acts_on_one_torch_thread():
    """A fleet policy's network runs every plan step on tiny batches: a second torch thread only contends with the
    rest of the machine (planning took 4-20 ms a step instead of 0.3-0.6 ms with the 2 cores loaded)."""
    import torch

    shipped = Path(__file__).resolve().parents[1] / "policies" / "fleet-heuristic-8.pt"
    torch.set_num_threads(2)
    LearnedPlanner(load_policy(shipped))
    assert torch.get_num_threads() == 1
