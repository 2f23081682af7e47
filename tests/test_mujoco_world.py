"""MujocoWorld against the grid: same sensing, same moves, primitives within tolerance, no contacts, honest timeouts."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

from agv_mujoco import GRID_ENV_ID, MUJOCO_ENV_ID
from agv_mujoco.maps.generators import random_layout
from agv_mujoco.maps.layout import Layout
from agv_mujoco.maps.planning import shortest_path
from agv_mujoco.worlds import GridWorld, make_world
from agv_mujoco.worlds.mujoco import MujocoWorld, PhysicsConfig

# isort: split
import mujoco  # after agv_mujoco.worlds.mujoco, which picks the headless GL backend

pytestmark = pytest.mark.mujoco

TOLERANCE_M = PhysicsConfig().position_tolerance
TOLERANCE_DEG = PhysicsConfig().heading_tolerance_deg


def _pair(layout: Layout, **options) -> tuple[MujocoWorld, GridWorld]:
    world, grid = MujocoWorld(**options), GridWorld()
    rng = np.random.default_rng(0)
    world.reset(layout, layout.start, rng)
    grid.reset(layout, layout.start, rng)
    return world, grid


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_sensed_neighbours_equal_the_grid_at_every_cell_and_heading(seed):
    layout = random_layout(6, 7, 0.3, seed=seed)
    world, grid = _pair(layout)
    for cell in layout.free_cells():
        grid.reset(layout, cell, None)
        for heading in (0.0, 90.0, 180.0, -90.0, 1.5, 268.5):
            world.place(cell, heading)
            assert world.sense() == grid.sense(), (cell, heading, world.ranges())


def _walk(world: MujocoWorld, grid: GridWorld, moves: int, rng: np.random.Generator) -> list[dict]:
    """A random walk in both worlds, checking they agree after every move; the physical moves' details."""
    details = []
    for _ in range(moves):
        action = int(rng.integers(4))
        physical, ideal = world.move(action), grid.move(action)
        assert (physical.cell, physical.blocked) == (ideal.cell, ideal.blocked)
        assert world.sense() == grid.sense()
        details.append(physical.details)
    return details


@pytest.mark.parametrize(("seed", "cell_size"), [(3, 1.0), (4, 1.0), (5, 1.0), (6, 1.5)])
def test_random_walks_match_the_grid_and_every_primitive_ends_within_tolerance(seed, cell_size):
    layout = random_layout(5, 5, 0.25, seed=seed, cell_size=cell_size)
    world, grid = _pair(layout)
    details = _walk(world, grid, 80, np.random.default_rng(seed))
    moved = [d for d in details if d["physics_steps"] > 0]
    assert len(moved) > 20
    for d in details:
        assert not d["timeout"]
        position, heading = d["pose_error"]
        assert position < TOLERANCE_M and heading < TOLERANCE_DEG


def test_no_contact_over_a_200_move_walk_on_a_10x10_map():
    layout = random_layout(10, 10, 0.25, seed=7)
    world, grid = _pair(layout)
    details = _walk(world, grid, 200, np.random.default_rng(7))
    assert details[-1]["contacts_total"] == 0
    assert sum(d["contacts"] for d in details) == 0


def test_the_contact_sensor_counts_a_touch():
    """Drive into a shelf with the wheels directly (bypassing the sensing rule) to see the sensor fire."""
    layout = Layout.from_text("S#\n.G\n")
    world, _ = _pair(layout)
    world.place((0, 0), 0.0)  # facing the shelf at (0, 1)
    ctl = world.controller
    for _ in range(100):
        ctl.tick(0.5, 0.0)
    assert ctl.touches >= 1


def test_a_blocked_move_leaves_the_pose_unchanged():
    layout = Layout.from_text("S#.\n...\n..G\n")
    world, _ = _pair(layout)
    before = world.data.qpos.copy(), world.data.time
    result = world.move(3)  # right, into the shelf
    assert result.blocked and result.cell == (0, 0)
    assert np.array_equal(world.data.qpos, before[0]) and world.data.time == before[1]
    assert result.details["physics_steps"] == 0 and result.details["move_time"] == 0.0
    assert world.move(0).blocked  # up, off the map: the boundary wall


def test_the_agv_moves_because_its_wheels_turn():
    layout = Layout.from_text("S..\n..G\n")
    world, _ = _pair(layout)
    turns_before = world.data.qpos[world.model.joint("wheel_left").qposadr[0]]
    result = world.move(3)
    turned = world.data.qpos[world.model.joint("wheel_left").qposadr[0]] - turns_before
    # One cell of 1 m on wheels of radius r is 1/r radians of wheel rotation.
    assert turned == pytest.approx(1.0 / world.controller.wheel_radius, rel=0.03)
    assert result.cell == (0, 1) and result.details["physics_steps"] > 0


def test_reverse_drives_backwards_instead_of_turning_around():
    layout = Layout.from_text("...\n.S.\n..G\n")
    for reverse, turned in ((True, False), (False, True)):
        world, _ = _pair(layout, reverse=reverse)
        yaw0 = world.controller.pose()[2]  # facing +x
        world.move(2)  # left
        yaw = world.controller.pose()[2]
        assert (abs(math.remainder(yaw - yaw0, 2 * math.pi)) > 3.0) == turned


def test_a_primitive_that_cannot_finish_reports_a_timeout_and_the_true_cell():
    layout = Layout.from_text("S..\n..G\n")
    world, _ = _pair(layout, timeout_factor=0.1, timeout_slack=0.1)
    result = world.move(3)
    assert result.details["timeout"]
    assert result.cell == world.cell
    assert result.details["pose_error"][0] > TOLERANCE_M


def test_a_new_task_on_the_same_map_reuses_the_model():
    layout = random_layout(6, 6, 0.2, seed=1)
    world, _ = _pair(layout)
    model = world.model
    other = layout.with_task(layout.free_cells()[1], layout.free_cells()[-2])
    world.reset(other, other.start, np.random.default_rng(0))
    assert world.model is model and world.cell == other.start
    goal = world.data.xpos[model.body("goal").id][:2]
    assert world.cell != other.goal and np.allclose(goal, [other.goal[1] + 0.5, other.rows - other.goal[0] - 0.5])


def test_options_reach_the_physics_config_and_unknown_ones_are_refused():
    world = make_world("mujoco", timestep=0.001, control_hz=100)
    assert world.config.timestep == 0.001 and world.config.steps_per_tick == 10
    with pytest.raises(ValueError, match="unknown physics options"):
        MujocoWorld(wheel_count=3)
    with pytest.raises(ValueError, match="max_speed=0: input should be greater than 0"):
        PhysicsConfig(max_speed=0)


def test_telemetry_and_mjcf_for_recorders():
    layout = Layout.from_text("S.\n.G\n")
    world, _ = _pair(layout)
    world.move(3)
    t = world.telemetry()
    assert set(t) == {"sim_time", "x", "y", "yaw", "rangefinders", "wheel_commands", "wheel_velocities"}
    assert len(t["rangefinders"]) == 4 and len(t["wheel_commands"]) == 2 and t["sim_time"] > 0
    sample = world.motion_sample()
    assert sample == (t["sim_time"], t["x"], t["y"], t["yaw"], *t["wheel_commands"], *t["wheel_velocities"])
    xml = world.mjcf_xml()
    assert xml == world.spec.to_xml()  # written through a file, for speed: the same document
    model = mujoco.MjModel.from_xml_string(xml)
    assert model.nbody == world.model.nbody and model.ngeom == world.model.ngeom


def test_samplers_run_every_few_ticks_on_their_own_schedules_until_stopped():
    layout = random_layout(5, 5, 0.0, seed=0)
    world, _ = _pair(layout)
    controller, ticks, seen = world.controller, [0], {"five": [], "three": []}
    controller.tick_hooks.append(lambda: ticks.__setitem__(0, ticks[0] + 1))

    def five() -> None:
        seen["five"].append(ticks[0])

    controller.sample_every(5, five)
    for _ in range(7):
        controller.tick(0.0, 0.0)
    controller.sample_every(3, lambda: seen["three"].append(ticks[0]))  # joins mid-way, counts from here
    for _ in range(10):
        controller.tick(0.0, 0.0)
    controller.stop_sampling(five)
    for _ in range(10):
        controller.tick(0.0, 0.0)
    assert seen == {"five": [5, 10, 15], "three": [10, 13, 16, 19, 22, 25]}
    with pytest.raises(ValueError):
        controller.stop_sampling(five)
    with pytest.raises(ValueError):
        controller.sample_every(0, five)


def test_gym_env_has_the_grid_spaces_and_mdp():
    layout = random_layout(5, 5, 0.2, seed=2)
    physical = gym.make(MUJOCO_ENV_ID, map=layout).unwrapped
    ideal = gym.make(GRID_ENV_ID, map=layout).unwrapped
    assert physical.observation_space == ideal.observation_space
    assert physical.action_space == ideal.action_space
    obs_p, _ = physical.reset(seed=0)
    obs_g, _ = ideal.reset(seed=0)
    assert np.array_equal(obs_p, obs_g)
    path = shortest_path(layout.obstacles, layout.start, layout.goal)
    actions = [next(a for a, (dr, dc) in enumerate(((-1, 0), (1, 0), (0, -1), (0, 1)))
                    if (p[0] + dr, p[1] + dc) == q) for p, q in zip(path, path[1:], strict=False)]
    for action in [2, *actions]:  # a bump first: blocked at the top-left start
        step_p, step_g = physical.step(action), ideal.step(action)
        assert np.array_equal(step_p[0], step_g[0]) and step_p[1:4] == step_g[1:4]
        info = step_p[4]
        assert {"sim_time", "physics_steps", "pose_error", "contacts", "timeout"} <= set(info)
    assert step_p[2] and step_p[4]["contacts_total"] == 0
