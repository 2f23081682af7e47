"""Map ranging: the rangefinders read against the known map bring a drifted pose estimate back, and a reading
blocked by another AGV is not mistaken for the shelf face behind it."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from agv_mujoco.fleet import make_planner, run_grid
from agv_mujoco.fleet.physical_run import execute_plan
from agv_mujoco.fleet.physics import MujocoFleet, agv_prefix
from agv_mujoco.maps.generators import warehouse_layout
from agv_mujoco.maps.layout import Layout
from agv_mujoco.worlds.mujoco.builder import RAY_GEOMGROUP
from agv_mujoco.worlds.mujoco.config import PhysicsConfig
from agv_mujoco.worlds.mujoco.map_ranging import GATE, MapRanging, range_sites
from agv_mujoco.worlds.mujoco.rangefinders import Rangefinders

pytestmark = pytest.mark.mujoco

# An aisle (row 2) between two shelf rows: AGV 0 at (2, 2) has a shelf face 0.32 m to each side and the walls at
# the map's ends 4.25 m ahead and 2.25 m behind its front and back sensors.
AISLE = "S......\n.#####.\n.......\n.#####.\n......G\n"


def _fleet(starts: list[tuple[int, int]]) -> tuple[MujocoFleet, list[MapRanging], list[Rangefinders]]:
    layout = Layout.from_text(AISLE)
    # The fleet's own map ranging off: the test drives the corrections itself.
    fleet = MujocoFleet(layout, starts, PhysicsConfig(odometry=True, odometry_noise=0.0, map_ranging=False))
    rays = [Rangefinders(fleet.model, fleet.data, 8.0, agv_prefix(i)) for i in range(len(starts))]
    ranging = [MapRanging(layout, range_sites(fleet.model, agv_prefix(i)), 8.0) for i in range(len(starts))]
    return fleet, ranging, rays


def _error(fleet: MujocoFleet, agv: int) -> tuple[float, float]:
    estimate, truth = fleet.controllers[agv].estimate, fleet.true_pose(agv)
    return estimate.x - truth[0], estimate.y - truth[1]


def test_injected_drift_is_corrected_on_both_axes_to_millimetres():
    fleet, ranging, rays = _fleet([(2, 2)])
    estimate = fleet.controllers[0].estimate
    estimate.x += 0.15  # along the aisle: the walls ahead and behind tell
    estimate.y -= 0.12  # across it: the shelf faces either side tell
    assert ranging[0].correct(estimate, rays[0].read()) == 2
    ex, ey = _error(fleet, 0)
    assert abs(ex) < 0.005 and abs(ey) < 0.005
    assert estimate.range_fixes == 2 and ranging[0].rejected == 0


def test_a_reading_blocked_by_another_agv_is_rejected():
    """AGV 1 stands in the aisle ahead of AGV 0. This AGV's rangefinders ride 2 cm above the other AGVs' chassis
    (agv.xml: sites at 0.21 m, chassis top 0.195 m), so in this model they look over it; a sensor at chassis height
    would meet AGV 1 (2.5 m) instead of the wall (4.25 m). That reading, cast in the physics from the front sensor
    lowered to 0.15 m, is rejected; the back ray alone corrects the position along the aisle. Had it been used, the
    mean of the two would put the estimate 0.9 m off."""
    fleet, ranging, rays = _fleet([(2, 2), (2, 5)])
    estimate = fleet.controllers[0].estimate
    estimate.x -= 0.1
    site = fleet.model.site(f"{agv_prefix(0)}range_front").id
    origin = fleet.data.site_xpos[site].copy()
    origin[2] = 0.15
    direction = fleet.data.site_xmat[site].reshape(3, 3)[:, 2].copy()
    body = int(fleet.model.site_bodyid[site])
    blocked = mujoco.mj_ray(fleet.model, fleet.data, origin, direction, RAY_GEOMGROUP, 1, body, np.zeros(1, np.int32))
    ranges = rays[0].read()
    assert ranges[0] == pytest.approx(4.25, abs=0.01) and blocked == pytest.approx(2.5, abs=0.01)
    assert ranging[0].correct(estimate, [blocked, *ranges[1:]]) == 2
    assert ranging[0].rejected == 1
    assert abs(_error(fleet, 0)[0]) < 0.005


def test_drift_beyond_the_gate_needs_both_sides_to_agree():
    """An estimate 0.3 m off across the aisle, more than the gate: one side's reading alone is not trusted (it could
    be another AGV in the way); the left and right rays agreeing on the same offset are, since nothing can stand in
    the way of both."""
    fleet, ranging, rays = _fleet([(2, 2)])
    estimate = fleet.controllers[0].estimate
    estimate.y += GATE + 0.1
    front, left, back, _ = rays[0].read()
    ranging[0].correct(estimate, [front, left, back, -1.0])  # the right ray sees nothing
    assert _error(fleet, 0)[1] == pytest.approx(GATE + 0.1, abs=1e-6) and ranging[0].rejected == 2
    ranging[0].correct(estimate, rays[0].read())
    assert abs(_error(fleet, 0)[1]) < 0.005


def test_the_fleet_without_floor_codes_stays_on_its_cells_with_map_ranging():
    """Latency and dead reckoning at the default noise, no floor codes: with map ranging (the fleet's default) the
    estimates stay within centimetres and the plan runs without a contact; turned off, the same run drifts more."""
    layout = warehouse_layout(8, 10, block=(2, 3), seed=0)
    run = run_grid(layout, 4, make_planner("pibt"), 30, seed=1, keep_log=True)
    disturbed = PhysicsConfig(actuator_latency=0.06, odometry=True)
    ranged = execute_plan(layout, run, disturbed, seed=2)
    assert ranged["disturbances"]["map_ranging"] and ranged["map_ranging_fixes"]["axes"] > ranged["moves_planned"] / 2
    assert ranged["finished"] and ranged["agv_agv_contacts"] == 0 and ranged["agv_shelf_contacts"] == 0
    assert ranged["odometry_error_m"]["worst"] < 0.1
    bare = execute_plan(layout, run, PhysicsConfig(actuator_latency=0.06, odometry=True, map_ranging=False), seed=2)
    assert not bare["disturbances"]["map_ranging"] and bare["map_ranging_fixes"]["axes"] == 0
    assert bare["odometry_error_m"]["worst"] > ranged["odometry_error_m"]["worst"]


@pytest.mark.parametrize("stops", [(4,), (2, 3, 4)], ids=["one drive", "cell by cell"])
def test_a_heading_error_is_measured_by_the_lateral_drift_of_a_straight_drive(stops):
    """The estimate's heading is put 1.5 degrees off; the AGV, steering on it, drives 3 m along the aisle and ends
    8 cm to the side of where it believes it is. The lateral correction at arrival measures that, and over the 3 m
    baseline gives the heading error back; cell by cell, the corrections of the first two cells (2.6 cm each) are
    summed, and over their 2 m baseline give it back."""
    fleet, ranging, rays = _fleet([(2, 1)])
    estimate = fleet.controllers[0].estimate
    ranging[0].correct(estimate, rays[0].read())  # at the start cell: the anchor of the lateral coordinate
    estimate.yaw += math.radians(1.5)
    for col in stops:
        fleet.start_move(0, (2, col))
        while fleet.busy(0):
            fleet.tick()
        if col == stops[0]:
            assert abs(_error(fleet, 0)[1]) > 0.02 * (col - 1)  # off its line, unseen by the odometry
        ranging[0].correct(estimate, rays[0].read())
    heading_error = math.degrees(math.remainder(estimate.yaw - fleet.true_pose(0)[2], 2 * math.pi))
    assert abs(heading_error) < 0.2
    assert max(abs(e) for e in _error(fleet, 0)) < 0.005


def test_noisy_rangefinders_are_weighted_against_a_fresh_fix():
    """With the rangefinders' noise declared (2 cm), a reading right after a fix, without moving, changes the
    estimate only by the Kalman share of what it says (the estimate is known to 5 mm, the reading to 1.4 cm);
    with exact rangefinders it is taken in full."""
    layout = Layout.from_text(AISLE)
    fleet, _, rays = _fleet([(2, 2)])
    estimate = fleet.controllers[0].estimate
    for noise, share in ((0.0, 1.0), (0.02, 0.005**2 / (0.005**2 + 0.02**2 / 2))):
        ranging = MapRanging(layout, range_sites(fleet.model, agv_prefix(0)), 8.0, noise=noise)
        ranging.correct(estimate, rays[0].read())  # the fix
        estimate.y += 0.05
        ranging.correct(estimate, rays[0].read())
        assert _error(fleet, 0)[1] == pytest.approx(0.05 * (1.0 - share), abs=1e-4)
        estimate.y = fleet.true_pose(0)[1]
