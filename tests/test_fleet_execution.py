"""The execution layer keeps the plan's order of cell visits when AGVs run late, so late AGVs never meet."""

from __future__ import annotations

import numpy as np
import pytest

from agv_mujoco.fleet import make_planner, run_grid
from agv_mujoco.fleet.execution import VisitOrder
from agv_mujoco.fleet.physical_run import execute_plan
from agv_mujoco.maps.generators import warehouse_layout

pytestmark = pytest.mark.mujoco


@pytest.fixture(scope="module")
def plan():
    layout = warehouse_layout(12, 14, seed=0)
    return layout, run_grid(layout, 10, make_planner("pibt"), 120, seed=4, keep_log=True)


@pytest.mark.parametrize("seed", range(5))
def test_random_move_durations_keep_visit_order_and_never_share_a_cell(plan, seed):
    """A discrete-event fleet: every move takes 1-6 ticks at random, some AGVs pause; the layer alone schedules."""
    _, run = plan
    order = VisitOrder.from_plan(run.cells)
    rng = np.random.default_rng(seed)
    n = run.cells.shape[1]
    remaining = [0] * n  # ticks left of the move under way, 0 when at rest
    entries = {c: [] for c in order.order}
    for agv in range(n):
        entries[int(run.cells[0, agv])].append(agv)
    for _ in range(100_000):
        if all(order.done(i) for i in range(n)):
            break
        for agv in rng.permutation(n).tolist():
            if remaining[agv] == 0 and order.may_enter(agv) and rng.random() > 0.3:
                remaining[agv] = int(rng.integers(1, 7))
                entries[order.next_cell(agv)].append(agv)
        claimed = []  # a moving AGV holds both its cells
        for agv in range(n):
            claimed.append(order.visits[agv][order.progress[agv]])
            if remaining[agv]:
                claimed.append(order.next_cell(agv))
        assert len(claimed) == len(set(claimed)), "two AGVs in one cell"
        assert any(remaining) or any(order.may_enter(i) for i in range(n)), "deadlock"
        for agv in range(n):
            if remaining[agv]:
                remaining[agv] -= 1
                if remaining[agv] == 0:
                    order.arrived(agv)
    assert all(order.done(i) for i in range(n))
    assert entries == order.order


def test_visit_lists_drop_waits_and_order_cells_by_plan_step():
    cells = np.array([[0, 2], [1, 2], [1, 2], [2, 3], [3, 3]])  # AGV 0 follows AGV 1 into cell 2, then into 3
    order = VisitOrder.from_plan(cells)
    assert order.visits == [[0, 1, 2, 3], [2, 3]]
    assert order.order[2] == [1, 0] and order.order[3] == [1, 0]
    assert order.may_enter(0) and order.may_enter(1)
    order.arrived(0)  # AGV 0 in cell 1: cell 2 is still AGV 1's
    assert not order.may_enter(0)
    order.arrived(1)
    assert order.may_enter(0)


def test_physical_fleet_with_late_agvs_has_no_contacts_and_keeps_the_order():
    layout = warehouse_layout(8, 10, block=(2, 3), seed=0)
    run = run_grid(layout, 4, make_planner("pibt"), 14, seed=1, keep_log=True)
    report = execute_plan(layout, run, pause_probability=0.4, max_pause=2.0, slow_agvs=1, slow_factor=0.5, seed=2)
    assert report["finished"] and not report["deadlock"]
    assert report["moves_executed"] == report["moves_planned"] > 20
    assert report["agv_agv_contacts"] == 0 and report["agv_shelf_contacts"] == 0
    assert report["visit_order_kept"]
    assert report["tasks_completed"] == report["tasks_planned"]
    assert report["pauses"] > 0 and report["retries"] == 0


def test_contacts_between_agvs_and_with_shelves_are_counted():
    from agv_mujoco.fleet.physics import MujocoFleet
    from agv_mujoco.maps.layout import Layout
    from agv_mujoco.worlds.mujoco.config import PhysicsConfig

    layout = Layout.from_text("S...#\n....G\n")
    fleet = MujocoFleet(layout, [(0, 0), (0, 2), (1, 0)], PhysicsConfig(timeout_factor=0.5, timeout_slack=0.8))
    assert fleet.model.body("agv2_agv") is not None
    fleet.start_move(0, (0, 1))
    while fleet.busy(0):
        fleet.tick()
    assert fleet.cell(0) == (0, 1) and fleet.agv_contacts == 0
    fleet.start_move(0, (0, 2))  # into AGV 1's cell: the physics does not let it through
    while fleet.busy(0):
        fleet.tick()
    assert fleet.agv_contacts >= 1 and fleet.shelf_contacts == 0
    fleet.start_move(1, (0, 3))
    while fleet.busy(1):
        fleet.tick()
    fleet.start_move(1, (0, 4))  # into the shelf
    while fleet.busy(1):
        fleet.tick()
    assert fleet.shelf_contacts >= 1


def test_straight_runs_drive_through_without_stopping_at_every_cell():
    from agv_mujoco.fleet.runner import FleetRun
    from agv_mujoco.maps.layout import Layout

    layout = Layout.from_text("S.....\n.....G\n")

    def seconds(path: list[int]) -> float:
        cells = np.array(path)[:, None]
        run = FleetRun({}, cells, np.full((len(path) - 1, 1), path[-1]))
        report = execute_plan(layout, run)
        assert report["finished"] and report["tasks_completed"] == 1
        return report["sim_seconds"]

    one, three = seconds([0, 1]), seconds([0, 1, 2, 3])
    assert three < 0.85 * 3 * one  # one braking profile over three cells, not three stops


def test_agvs_start_on_the_floor_and_odometry_tracks_a_straight_drive():
    """Each AGV stands on its wheels at t = 0 (a spawn in the air spun the wheels at the first move and fooled the
    encoders by 3 %), so its wheel odometry follows a straight drive within a centimetre."""
    from agv_mujoco.fleet.physics import MujocoFleet
    from agv_mujoco.maps.layout import Layout
    from agv_mujoco.worlds.mujoco.config import PhysicsConfig

    layout = Layout.from_text("S....\n....G\n")
    fleet = MujocoFleet(layout, [(0, 0), (1, 0)], PhysicsConfig(odometry=True, odometry_noise=0.0))
    ride = float(fleet.model.body("agv0_agv").pos[2])
    assert fleet.data.qpos[2] == pytest.approx(ride, abs=1e-3)
    fleet.start_move(0, (0, 3))
    while fleet.busy(0):
        fleet.tick()
    assert fleet.cell(0) == (0, 3)
    assert fleet.odometry_errors()[0] < 0.01 and fleet.odometry_errors()[1] < 0.001


def test_odometry_with_latency_and_floor_codes_keeps_the_fleet_apart():
    """The physics issue's disturbances on every AGV (3 control ticks of actuator latency, dead reckoning at the
    default noise, re-anchored on the floor codes): each AGV steers on its own estimate, which drifts between codes;
    the plan still runs to the end with no contact, in the plan's order."""
    from agv_mujoco.worlds.mujoco.config import PhysicsConfig

    layout = warehouse_layout(8, 10, block=(2, 3), seed=0)
    run = run_grid(layout, 4, make_planner("pibt"), 30, seed=1, keep_log=True)
    disturbed = PhysicsConfig(actuator_latency=0.06, odometry=True, floor_codes=True)
    report = execute_plan(layout, run, disturbed, seed=2)
    assert report["disturbances"]["odometry"] and report["disturbances"]["actuator_latency"] == 0.06
    assert report["finished"] and report["moves_executed"] == report["moves_planned"] > 40
    assert report["agv_agv_contacts"] == 0 and report["agv_shelf_contacts"] == 0 and report["visit_order_kept"]
    assert report["floor_code_fixes"] > report["moves_planned"]  # codes are read at every cell passed
    assert 0.0 < report["odometry_error_m"]["worst"] < 0.1  # the estimates drifted, and were re-anchored
