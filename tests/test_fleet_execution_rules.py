"""A fleet policy's execution rules: the right of way keeps two AGVs out of one cell, unjamming backs a jammed AGV
out of the way, and the rules alone (the `inheritance` planner) coordinate a fleet."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from agv_mujoco.agents import load_policy
from agv_mujoco.fleet import FleetGrid, LearnedPlanner, make_planner, run_grid
from agv_mujoco.fleet.conflicts import WAIT
from agv_mujoco.fleet.observation import channel
from agv_mujoco.fleet.planners.execution_rules import NO_RULES, ExecutionRules, ProgressClock
from agv_mujoco.maps.layout import Layout
from agv_mujoco.maps.specs import load_named

POLICIES = Path(__file__).resolve().parents[1] / "policies"
UP, DOWN, LEFT, RIGHT = range(4)


class Scripted:
    """A stand-in for a fleet policy's network with a fixed preference, so a test knows what the network wants:
    "toward" puts the highest value on a move toward the goal and the next on waiting, "wait" on waiting."""

    def __init__(self, prefer: str) -> None:
        shipped = load_policy(POLICIES / "fleet-heuristic-8.pt")
        self.mdp, self.meta, self.module = shipped.mdp, shipped.meta, shipped.module
        self.prefer = prefer

    def q_values(self, obs: np.ndarray) -> np.ndarray:
        q = np.zeros((len(obs), 5))
        q[:, WAIT] = 0.5
        if self.prefer == "toward":
            q[:, :WAIT] = channel(obs, "toward")
        return q


def layout_of(rows: list[str], name: str) -> Layout:
    grid = np.array([[ch == "#" for ch in row] for row in rows])
    return Layout(grid, (len(rows) - 1, 0), (len(rows) - 1, 1), name=name)


def at(layout: Layout, r: int, c: int) -> int:
    return r * layout.cols + c


def test_the_right_of_way_keeps_two_agvs_out_of_one_free_cell():
    # Two AGVs either side of one free cell, each with its goal beyond it: both want the cell at once.
    layout = layout_of(["#####", "....."], "two-ways")
    fleet = FleetGrid(layout, 2, "uniform", seed=0)
    fleet.place(np.array([at(layout, 1, 1), at(layout, 1, 3)]), np.array([at(layout, 1, 4), at(layout, 1, 0)]))
    alone = LearnedPlanner(Scripted("toward"), NO_RULES)
    alone.reset(fleet, 0)
    assert alone.plan(fleet).tolist() == [RIGHT, LEFT]  # a vertex conflict if both are sent
    ruled = LearnedPlanner(Scripted("toward"))
    ruled.reset(fleet, 0)
    actions = ruled.plan(fleet)
    # AGV 0 has precedence (equal task ages, lower id): it goes, AGV 1 waits for it.
    assert actions.tolist() == [RIGHT, WAIT]
    assert ruled.rule_counts.right_of_way == 1
    assert not fleet.step(actions).resolution.conflicts.any()


def test_unjamming_backs_the_agv_of_lower_precedence_out_of_a_corridor():
    # A corridor with a pocket above its middle, AGVs 0 and 1 head-on in it: a network that only waits keeps both
    # there for ever.  AGV 1 (lower precedence) must step into the pocket: stepping ahead of AGV 0 instead, to the
    # right, would end in the dead end with AGV 0's goal behind it, stuck for good.
    layout = layout_of(["##.##", "....."], "pocket")

    def head_on(rules, seed: int) -> tuple[FleetGrid, LearnedPlanner, list[list[int]]]:
        fleet = FleetGrid(layout, 2, "uniform", seed=0)
        fleet.place(np.array([at(layout, 1, 1), at(layout, 1, 2)]), np.array([at(layout, 1, 4), at(layout, 1, 0)]))
        planner = LearnedPlanner(Scripted("wait"), rules)
        planner.reset(fleet, seed)
        cells = []
        for _ in range(20):
            fleet.step(planner.plan(fleet))
            cells.append(fleet.cells.tolist())
        return fleet, planner, cells

    fleet, _, _ = head_on(NO_RULES, 0)
    assert fleet.report()["tasks_completed"] == 0
    for seed in range(4):
        fleet, planner, cells = head_on(ExecutionRules(patience=3), seed)
        report = fleet.report()
        assert report["collisions"]["total"] == 0
        assert cells[3] == [at(layout, 1, 1), at(layout, 0, 2)]  # after 3 steps of patience: into the pocket
        assert report["tasks_completed"] >= 2  # both got past
        assert planner.rule_counts.unjam > 0 and planner.rule_counts.agv_steps == 40


def test_the_progress_clock_counts_steps_since_a_new_best_and_restarts_with_a_task():
    clock = ProgressClock()
    goals = np.array([5, 9])
    assert clock.tick(goals, np.array([4, 3])).tolist() == [0, 0]
    assert clock.tick(goals, np.array([4, 2])).tolist() == [1, 0]
    assert clock.tick(goals, np.array([5, 3])).tolist() == [2, 1]  # moving away is not progress
    assert clock.tick(np.array([6, 9]), np.array([7, 3])).tolist() == [0, 2]  # a new goal starts afresh
    with pytest.raises(ValueError, match="patience"):
        ExecutionRules(patience=0)


def test_the_rules_alone_coordinate_a_fleet_and_the_report_counts_what_they_changed():
    layout = load_named("warehouse-20x30")
    rules_only = [run_grid(layout, 8, make_planner("inheritance"), 300, seed=s).report for s in (0, 1)]
    random = [run_grid(layout, 8, make_planner("random"), 300, seed=s).report for s in (0, 1)]
    assert sum(r["tasks_completed"] for r in rules_only) > 20 * max(1, sum(r["tasks_completed"] for r in random))
    assert all(r["deadlocks"] == 0 for r in rules_only)
    assert sum(r["collisions"]["total"] for r in rules_only) <= 1  # only a tie of inherited precedences can clash
    learned = run_grid(layout, 8, LearnedPlanner(load_policy(POLICIES / "fleet-heuristic-8.pt")), 100, seed=0).report
    changed = learned["execution_rules"]["changed_actions"]
    assert changed["agv_steps"] == 800 and learned["execution_rules"]["patience"] == 5
    assert "execution_rules" not in run_grid(layout, 8, make_planner("pibt"), 10, seed=0).report
