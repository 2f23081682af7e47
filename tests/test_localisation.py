"""Localisation as one choice (`PhysicsConfig.localisation`, `MDPConfig.pose_error`): the AGV decides on its own
estimate, a belief off the map is clamped and counted, the scan matcher recovers a pose error, the grid's error
model is seeded and off by default, and the older flags still mean what they meant."""

from __future__ import annotations

import math

import numpy as np
import pytest

from agv_mujoco.envs.agv_env import AGVEnv
from agv_mujoco.envs.mdp import MDPConfig
from agv_mujoco.maps.generators import random_layout, warehouse_layout
from agv_mujoco.maps.layout import Layout
from agv_mujoco.maps.scan import beam_angles, cast_on_grid, cast_rays
from agv_mujoco.maps.scan_matching import ScanMatcher
from agv_mujoco.worlds import GridWorld
from agv_mujoco.worlds.base import locate
from agv_mujoco.worlds.mujoco.config import PhysicsConfig

MEMORY = MDPConfig(observation="memory", visit_decay=0.8)


def test_localisation_is_one_field_and_the_older_flags_are_its_aliases():
    assert PhysicsConfig().localisation_mode == "truth"
    assert PhysicsConfig(odometry=True).localisation_mode == "odometry"
    assert PhysicsConfig(odometry=True, map_ranging=True).localisation_mode == "odometry+map"
    assert PhysicsConfig(odometry=True, floor_codes=True).localisation_mode == "floor_codes"
    scan = PhysicsConfig(localisation="odometry+scan")
    assert scan.scan_matching and scan.dead_reckoning and not scan.map_ranging_on(world_default=True)
    # the fleet's default: odometry alone re-localises against the map there, as before; given explicitly, not
    assert PhysicsConfig(odometry=True).map_ranging_on(world_default=True)
    assert not PhysicsConfig(localisation="odometry").map_ranging_on(world_default=True)
    assert PhysicsConfig(localisation="odometry+scan", odometry=True).scan_matching  # an alias that agrees
    with pytest.raises(ValueError, match="contradicts"):
        PhysicsConfig(localisation="truth", odometry=True)
    with pytest.raises(ValueError, match="localisation"):
        PhysicsConfig(localisation="gps")


def test_a_belief_off_the_map_is_clamped_and_one_in_a_shelf_is_flagged():
    layout = Layout.from_text("S#.\n...\n..G")
    assert locate(layout, (-1, 1)) == ((0, 1), "off_map")
    assert locate(layout, (1, 5)) == ((1, 2), "off_map")
    assert locate(layout, (0, 1)) == ((0, 1), "in_shelf")
    assert locate(layout, (1, 1)) == ((1, 1), "ok")


def test_the_memory_refuses_a_cell_off_the_map_with_a_clear_error():
    env = AGVEnv(warehouse_layout(10, 10, (1, 3), 1, 0, seed=0), mdp_config=MEMORY, task="random")
    env.reset(seed=0)
    scan = env.world.scan(32, 8.0)
    with pytest.raises(ValueError, match="outside the map"):
        env.memory.record(99, (-1, 3), (0.0, 0.0), scan.angles, _no_hits(scan), 8.0)


def _no_hits(scan):
    from agv_mujoco.maps.scan import read_hits

    return read_hits((0.0, 0.0), scan.angles, np.asarray(scan.ranges), scan.max_range)


def test_the_grid_error_model_is_off_by_default_and_seeded():
    layout = random_layout(15, 15, 0.2, seed=3)
    plain = AGVEnv(layout, mdp_config=MEMORY, task="random")
    assert isinstance(plain.world, GridWorld) and not plain.world.erring
    noisy = MDPConfig(observation="memory", visit_decay=0.8, pose_error=0.3, heading_error_deg=3.0)

    def run(config: MDPConfig, seed: int) -> tuple[list[np.ndarray], list[tuple], list[tuple]]:
        env = AGVEnv(layout, mdp_config=config, task="random")
        obs, info = env.reset(seed=seed)
        observations, beliefs, truths = [obs], [], []
        rng = np.random.default_rng(seed)
        for _ in range(40):
            obs, _, terminated, truncated, info = env.step(int(rng.integers(4)))
            observations.append(obs)
            beliefs.append(info["cell"])
            truths.append(info["true_cell"])
            if terminated or truncated:
                break
        return observations, beliefs, truths

    base = run(MEMORY, 1)
    assert base[1] == base[2]  # off: the AGV knows its cell
    a, b, other = run(noisy, 1), run(noisy, 1), run(noisy, 2)
    assert all(np.array_equal(x, y) for x, y in zip(a[0], b[0], strict=True)) and a[1] == b[1]  # seeded
    assert a[1] != a[2]  # a 0.3-cell error puts the belief in another cell now and then
    assert a[2] == base[2]  # the moves are the truth's: the same actions take the AGV through the same cells
    assert a[1] != other[1]  # another seed, other errors


def test_the_grid_error_model_casts_from_the_truth_and_registers_from_the_belief():
    layout = random_layout(12, 12, 0.2, seed=5)
    world = GridWorld(pose_error=0.2, heading_error_deg=4.0)
    world.reset(layout, layout.start, np.random.default_rng(0))
    world.move(0)
    world.move(3)
    x, y, yaw = world.believed_pose()
    scan = world.scan(32, 8.0)
    assert scan.origin == (x, y) and scan.heading == yaw and np.allclose(scan.angles, beam_angles(32))
    truth = world.last_scan  # the physical scan: from the true cell centre, in the directions the beams took
    assert truth.origin == layout.centre(world.true_cell)
    assert np.allclose(truth.angles, beam_angles(32) - yaw)
    assert np.array_equal(truth.ranges, scan.ranges)


def test_cast_rays_agrees_with_the_grid_caster_from_cell_centres():
    layout = random_layout(20, 20, 0.25, seed=1)
    for r, c in np.argwhere(~layout.obstacles)[:25]:
        exact = cast_on_grid(layout.obstacles, (int(r), int(c)), 32, 8.0)
        anywhere = cast_rays(layout.obstacles, (c + 0.5, layout.rows - r - 0.5), beam_angles(32), 8.0)
        assert np.allclose(exact, anywhere)


@pytest.mark.parametrize(("dx", "dy", "dyaw_deg"), [(0.2, 0.0, 5.0), (0.0, -0.2, -5.0), (0.14, 0.14, 5.0)])
def test_the_scan_matcher_recovers_an_injected_pose_error_on_a_known_scan(dx, dy, dyaw_deg):
    """A sweep mapped at a known pose, the same place seen again with the prediction 0.2 m and 5 degrees off (told
    as the prediction's uncertainty): the match lands within a centimetre and a quarter degree of the truth."""
    layout = warehouse_layout(20, 20, (2, 5), 1, 1, seed=3)
    angles = beam_angles(180)
    free = np.argwhere(~layout.obstacles)
    row, col = free[len(free) // 2]
    true = (col + 0.5, layout.rows - row - 0.5, 0.3)

    def sweep(pose):
        return cast_rays(layout.obstacles, pose[:2], angles + pose[2], 8.0)

    matcher = ScanMatcher(layout.cols, layout.rows, 8.0)
    matcher.insert(true, angles, sweep(true))
    prior = (true[0] + dx, true[1] + dy, true[2] + math.radians(dyaw_deg))
    match = matcher.match(prior, angles, sweep(true), (0.2, math.radians(5.0)))
    assert math.hypot(match.pose[0] - true[0], match.pose[1] - true[1]) < 0.01
    assert abs(math.degrees(match.pose[2] - true[2])) < 0.25
    assert match.fit > 0.9
    unmatched = ScanMatcher(layout.cols, layout.rows, 8.0).match(prior, angles, sweep(true))
    assert unmatched.pose == prior and unmatched.support == 0  # nothing mapped yet: the prediction stands


EXACT_ODOMETRY = {"localisation": "odometry", "odometry_noise": 0.0, "gyro_noise_density": 0.0, "gyro_bias": 0.0,
                  "gyro_scale_error": 0.0}


def _blocked_step(env: AGVEnv, shift: tuple[float, float, float] | None) -> tuple[np.ndarray, np.ndarray, dict]:
    """Reset on the map's top row, shift the AGV's estimate, push against the wall above (a move the rangefinders
    refuse, so nothing physical changes) and return what the memory gained from the step's scan and the visits."""
    env.reset(seed=0, options={"start": (0, 4), "goal": (9, 9)})
    if shift is not None:
        estimate = env.world.controller.estimate
        estimate.x, estimate.y, estimate.yaw = estimate.x + shift[0], estimate.y + shift[1], estimate.yaw + shift[2]
    before = env.memory.hits.copy(), env.memory.frees.copy()
    _, _, _, _, info = env.step(0)
    assert info["blocked"]
    gained = np.stack([env.memory.hits - before[0], env.memory.frees - before[1]])
    return gained, env.memory.visits.copy(), info


@pytest.mark.mujoco
def test_moving_the_estimate_moves_the_memory():
    """The physical AGV registers its LiDAR from its estimate: shift the estimate one cell east and the same scan
    lands one cell east in the memory, and the visit is counted there; turn it 20 degrees and the hits land
    elsewhere; the true pose is the same in all three."""
    layout = warehouse_layout(10, 10, (1, 3), 1, 0, seed=2)
    assert not layout.obstacles[0, 3:7].any()

    def env() -> AGVEnv:
        return AGVEnv(layout, world="mujoco", mdp_config=MEMORY, world_options=EXACT_ODOMETRY)

    still, visits, info = _blocked_step(env(), None)
    east, east_visits, east_info = _blocked_step(env(), (layout.cell_size, 0.0, 0.0))
    assert east_info["cell"] == (0, 5) and east_info["true_cell"] == info["true_cell"] == (0, 4)
    assert still.any() and np.array_equal(np.roll(still, 1, axis=2), east)
    margin = env().memory.margin
    assert east_visits[margin, margin + 5] == 1 and visits[margin, margin + 5] == 0
    turned, _, turned_info = _blocked_step(env(), (0.0, 0.0, math.radians(20)))
    assert turned_info["cell"] == (0, 4) and not np.array_equal(turned, still)


@pytest.mark.mujoco
def test_a_belief_off_the_map_is_clamped_counted_and_the_episode_goes_on():
    """The crash of an estimate that drifted past the map's edge (the memory's arrays indexed off the map): the
    belief is clamped to the nearest map cell, flagged in info and counted, and the episode goes on."""
    layout = warehouse_layout(10, 10, (1, 3), 1, 0, seed=2)
    env = AGVEnv(layout, world="mujoco", mdp_config=MEMORY, world_options=EXACT_ODOMETRY)
    _, _, info = _blocked_step(env, (0.0, 1.5 * layout.cell_size, 0.0))  # believed a cell and a half above row 0
    assert info["belief"] == "off_map" and info["cell"] == (0, 4) and info["belief_off_map"] == 1
    obs, *_ = env.step(3)
    assert np.isfinite(obs).all()


def _maze_walks(config: PhysicsConfig, mazes: int, moves: int) -> list[dict]:
    """The details of every move of random walks in 11x11 mazes (seeds 0 .. mazes - 1) on the physical AGV."""
    from agv_mujoco.maps.generators import maze_layout
    from agv_mujoco.worlds.mujoco import MujocoWorld

    world = MujocoWorld(config)
    details = []
    for seed in range(mazes):
        layout = maze_layout(11, 11, seed=seed)
        rng = np.random.default_rng(seed)
        world.reset(layout, layout.start, rng)
        for _ in range(moves):
            free = [a for a, v in enumerate(world.sense()) if v != -1]
            details.append(world.move(int(rng.choice(free))).details)
    return details


@pytest.mark.mujoco
@pytest.mark.slow
def test_with_noisy_lidar_the_scan_matched_heading_stays_within_a_fraction_of_a_degree():
    """5 cm range noise on every LiDAR hit, random walks of 60 moves in four 11x11 mazes (short sight lines, the
    hardest family for the matcher): the odometry+scan estimate keeps its heading within a quarter degree on average
    and its position within 4.5 cm.  Taking each noisy surface normal as a half-degree heading measurement turned the
    heading by up to 1.5 degrees (0.35 on average) and let the position stray 6 cm."""
    moves = _maze_walks(PhysicsConfig(rangefinder_noise=0.05, localisation="odometry+scan"), 4, 60)
    position, heading = np.array([move["odometry_error"] for move in moves]).T
    assert np.mean(heading) < 0.25
    assert max(position) < 0.045


@pytest.mark.mujoco
def test_sweeps_averaged_at_rest_trade_standing_time_for_a_better_estimate():
    """With 5 cm range noise, 16 sweeps averaged at rest after each move (25 Hz) keep the odometry+scan estimate
    well under half as far from the truth as one sweep does, and each move stands 15 / 25 s longer for it."""
    def walk(sweeps: int) -> tuple[float, float]:
        moves = _maze_walks(PhysicsConfig(rangefinder_noise=0.05, localisation="odometry+scan",
                                          scan_match_sweeps=sweeps), 2, 25)
        return (float(np.mean([move["odometry_error"][0] for move in moves])),
                float(np.mean([move["move_time"] for move in moves])))

    single_error, single_time = walk(1)
    averaged_error, averaged_time = walk(16)
    assert averaged_error < 0.5 * single_error
    assert averaged_time - single_time == pytest.approx(15 / 25, abs=0.1)


def test_a_sweep_rate_beyond_the_control_rate_is_refused():
    with pytest.raises(ValueError, match="scan_match_sweep_hz 100.0 is faster than control_hz 50.0"):
        PhysicsConfig(scan_match_sweep_hz=100.0)
