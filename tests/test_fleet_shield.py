"""The collision shield (CS-PIBT) for a fleet policy: the network's best move is taken when nothing conflicts, PIBT
resolves what does, and a crowded run has no vertex, swap or rotation conflict."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from agv_mujoco.agents import load_policy
from agv_mujoco.fleet import FleetGrid, run_grid
from agv_mujoco.fleet.lanes import cell_lane_features
from agv_mujoco.fleet.observation import guided_drops, neighbour_table
from agv_mujoco.fleet.planners import policy_planner
from agv_mujoco.fleet.planners.learned import one_way_costs
from agv_mujoco.fleet.planners.shield import ShieldedPlanner, preference_ranks
from agv_mujoco.fleet.training import save_fleet_policy, train_fleet_policy
from agv_mujoco.maps.layout import Layout
from agv_mujoco.maps.specs import load_named

POLICIES = Path(__file__).resolve().parents[1] / "policies"
UP, DOWN, LEFT, RIGHT, WAIT = range(5)


class Preferring:
    """A stand-in for a fleet policy's network that prefers the same moves everywhere, in the order given, so a
    test knows what the network wants (none of them is PIBT's own choice by distance)."""

    def __init__(self, *order: int) -> None:
        shipped = load_policy(POLICIES / "fleet-heuristic-8.pt")
        self.mdp, self.meta, self.module = shipped.mdp, shipped.meta, shipped.module
        self.values = np.zeros(5)
        self.values[list(order)] = np.arange(len(order), 0, -1)

    def q_values(self, obs: np.ndarray) -> np.ndarray:
        return np.tile(self.values, (len(obs), 1))


class _Each(Preferring):
    """Preferences per AGV (by row of the observations)."""

    def __init__(self, orders: dict[int, tuple[int, ...]]) -> None:
        super().__init__(WAIT)
        self.rows = [Preferring(*orders[i]).values for i in sorted(orders)]

    def q_values(self, obs: np.ndarray) -> np.ndarray:
        return np.stack(self.rows[:len(obs)])


def open_floor() -> Layout:
    return Layout(np.zeros((5, 7), dtype=bool), (4, 0), (4, 6), name="open-floor")


def test_preference_ranks_put_the_highest_value_first():
    assert preference_ranks(np.array([[0.1, 0.9, 0.5, -1.0, 0.5]])).tolist() == [[3, 0, 1, 4, 2]]


def test_the_network_top_move_is_taken_when_nothing_conflicts():
    layout = open_floor()
    fleet = FleetGrid(layout, 2, "uniform", seed=0)
    # Two AGVs far apart, each with its goal to the right: the network wants them to go down, then left.
    fleet.place(np.array([1 * 7 + 1, 1 * 7 + 4]), np.array([1 * 7 + 6, 3 * 7 + 6]))
    planner = ShieldedPlanner(Preferring(DOWN, LEFT))
    planner.reset(fleet, 0)
    assert planner.plan(fleet).tolist() == [DOWN, DOWN]
    assert planner.rule_counts.shield == 0 and planner.rule_counts.agv_steps == 2


def test_the_shield_gives_a_contested_cell_to_one_agv_and_the_next_choice_to_the_other():
    layout = open_floor()
    fleet = FleetGrid(layout, 2, "uniform", seed=0)
    # Both AGVs want the free cell between them (1, 3): one of them gets it, the other its second choice (wait).
    fleet.place(np.array([1 * 7 + 2, 1 * 7 + 4]), np.array([4 * 7 + 6, 4 * 7 + 0]))
    both = ShieldedPlanner(_Each({0: (RIGHT, WAIT), 1: (LEFT, WAIT)}))
    both.reset(fleet, 0)
    actions = both.plan(fleet).tolist()
    assert sorted(actions) in ([LEFT, WAIT], [RIGHT, WAIT])
    assert both.rule_counts.shield == 1


def test_a_crowded_shielded_run_has_no_vertex_or_swap_conflict():
    layout = load_named("warehouse-20x30")
    # 60 AGVs on a map the shipped policy knows at 8: its own rules collide here, the shield does not.
    planner = policy_planner(load_policy(POLICIES / "fleet-heuristic-8.pt"), "shield")
    run = run_grid(layout, 60, planner, 80, seed=3, tasks="uniform", keep_log=True)
    cells = np.asarray(run.cells)
    assert run.report["collisions"]["total"] == 0
    for before, after in zip(cells[:-1], cells[1:], strict=True):
        assert len(set(after.tolist())) == len(after)  # no vertex conflict
        moved = before != after
        pairs = set(zip(before[moved].tolist(), after[moved].tolist(), strict=True))
        assert not any((b, a) in pairs for a, b in pairs)  # no swap
    assert run.report["tasks_completed"] > 0
    changed = run.report["execution_rules"]["changed_actions"]
    assert changed["agv_steps"] == 60 * 80 and 0 < changed["shield"] < changed["agv_steps"]


def test_lane_features_read_the_parities_and_the_free_cells_around():
    layout = Layout(np.array([[False, False, False], [False, True, False]]), (0, 0), (0, 2), name="hook")
    table = cell_lane_features(layout)
    # Cell (0, 1): row 0, column 1; left and right free, two steps either way off the map, up off the map, down a
    # shelf.
    assert table[1].tolist() == [0, 1, 1, 1, 0, 0, 0, 0, 0, 0]
    assert table[4].tolist() == [0] * 10  # the shelf


def test_one_way_drops_read_the_streets_cost_of_each_move():
    fleet = FleetGrid(Layout(np.zeros((3, 5), dtype=bool), (0, 0), (0, 4), name="streets"), 1, "uniform", seed=0)
    fleet.place(np.array([0]), np.array([4]))
    # Row 0 runs right and column 0 down (even ones), row 1 left: from (0, 0) the goal (0, 4) costs 4 moves along
    # row 0; from (1, 0), 3 back up column 0 against its street, then those 4.  Up and left leave the map.
    drops = guided_drops(fleet, neighbour_table(fleet), one_way_costs(fleet))
    assert drops.tolist() == [[0.0, (4 - 7) / 3, 0.0, 1 / 3]]


@pytest.mark.parametrize(("option", "kind", "dim"), [("lanes", "fleet-heuristic-lanes", 41),
                                                     ("one_way", "fleet-heuristic-one-way", 45)])
def test_a_network_trained_under_the_shield_runs_under_it(tmp_path, option, kind, dim):
    layout = load_named("warehouse-20x30")
    learner, summary = train_fleet_policy(layout, [(6, 30)], seed=0, shield=True, **{option: True})
    assert summary["shield"] and summary["shaping"]["right_of_way"] == 0.0
    save_fleet_policy(tmp_path / "p.pt", learner, summary)
    policy = load_policy(tmp_path / "p.pt")
    assert policy.meta["fleet_observation"] == kind and policy.module.spec.obs_dim == dim
    report = run_grid(layout, 20, policy_planner(policy, "shield"), 40, seed=0).report
    assert report["collisions"]["total"] == 0 and report["planner"] == "cs-pibt"
