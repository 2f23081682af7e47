"""The planar LiDAR: exact on the grid (hand-computed ranges), the same scan on the physical AGV, and the observation
kinds built from it (issue 11)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from agv_mujoco.envs.agv_env import AGVEnv
from agv_mujoco.envs.mdp import GOAL_DIMS, OBS_DIM, MDPConfig, observation_dim
from agv_mujoco.maps.generators import random_layout, warehouse_layout
from agv_mujoco.maps.layout import Layout
from agv_mujoco.maps.scan import (
    AMBIGUOUS_GAP,
    WINDOW_FREE,
    WINDOW_GOAL,
    WINDOW_OBSTACLE,
    WINDOW_UNKNOWN,
    beam_angles,
    cast_on_grid,
    local_window,
    read_hits,
)
from agv_mujoco.worlds import GridWorld

pytestmark = pytest.mark.mujoco

SIN, COS = math.sin(math.pi / 8), math.cos(math.pi / 8)

RANGE_TOLERANCE_M = 0.1
"""Physical ranges may differ from the grid's by the AGV's offset from its cell centre (<= 2 cm) divided by the sine
of the angle between beam and surface: up to ~6 cm measured on 1 m cells for the shallowest of 32 beams."""


def _grid_scan(text: str, cell: tuple[int, int], beams: int, max_range: float, cell_size: float = 1.0):
    layout = Layout.from_text(text, cell_size=cell_size)
    world = GridWorld()
    world.reset(layout, cell, np.random.default_rng(0))
    return world.scan(beams, max_range)


def test_beams_are_world_aligned_half_a_beam_off_the_axes():
    np.testing.assert_allclose(np.degrees(beam_angles(8)), [22.5, 67.5, 112.5, 157.5, 202.5, 247.5, 292.5, 337.5])


def test_grid_ranges_equal_hand_computed_ray_box_intersections():
    # 5x5 map, AGV in the centre (2, 2), one shelf up-right at (1, 3), one at (3, 0), 8 beams.
    text = ".....\n...#.\n..S..\n#....\n....G"
    scan = _grid_scan(text, (2, 2), 8, 10.0)
    expected = [
        0.5 / SIN,  # 22.5 deg: crosses y = 0.5 at x = 1.21, into the shelf cell (1, 3)
        0.5 / SIN,  # 67.5 deg: crosses x = 0.5 at y = 1.21, into the same shelf cell
        2.5 / COS,  # 112.5 deg: north wall
        2.5 / COS,  # 157.5 deg: the west wall x = -2.5 (y = 1.04)
        1.5 / COS,  # 202.5 deg: x = -1.5 at y = -0.62, which is the shelf cell (3, 0)
        2.5 / COS,  # 247.5 deg: south wall
        2.5 / COS,  # 292.5 deg: south wall
        2.5 / COS,  # 337.5 deg: east wall
    ]
    np.testing.assert_allclose(scan.ranges, expected, rtol=1e-12)
    assert scan.origin == (2.5, 2.5)


def test_grid_ranges_scale_with_the_cell_size_and_stop_at_the_range():
    text = "S....\n....G"
    near = _grid_scan(text, (0, 0), 8, 3.0, cell_size=2.0)  # the map is 10 m x 4 m, the range 3 m
    assert near.ranges[0] == pytest.approx(2 * 0.5 / SIN)  # up-right: the north wall, 1 m up
    assert near.ranges[7] == pytest.approx(3.0)  # down-right: the south wall lies 3 m / sin = 7.8 m away
    assert near.max_range == 3.0


def test_local_window_marks_hits_passes_and_the_goal():
    # 3x5 map: the AGV at (1, 1), a shelf at (1, 3), the goal at (2, 3), one row down and two columns right.
    layout = Layout.from_text(".....\n.S.#.\n...G.")
    world = GridWorld()
    world.reset(layout, (1, 1), np.random.default_rng(0))
    scan = world.scan(32, 8.0)
    reading = read_hits((0.0, 0.0), scan.angles, scan.ranges, 8.0)
    window = local_window((0.0, 0.0), reading, scan.angles, 5, (1, 2))
    assert window[2, 4] == WINDOW_OBSTACLE  # the shelf, two cells to the right
    assert window[2, 3] == WINDOW_FREE  # the free cell before it
    assert window[0, 2] == WINDOW_OBSTACLE  # above the top row lies the wall
    assert window[3, 4] == WINDOW_GOAL
    assert window[2, 0] == WINDOW_OBSTACLE  # left of column 0: the wall
    assert window[4, 2] == WINDOW_OBSTACLE  # below the bottom row: the wall
    assert (window != WINDOW_UNKNOWN).sum() >= 15


def test_sensing_kinds_start_with_eq2_and_fit_the_observation_space():
    layout = random_layout(10, 10, 0.2, seed=0)
    for kind, payload in (("lidar", 32), ("local", 81)):
        config = MDPConfig(observation=kind)
        env = AGVEnv(layout, mdp_config=config, task="random")
        paper = AGVEnv(layout, task="random")
        obs, _ = env.reset(seed=3)
        eq2, _ = paper.reset(seed=3)
        assert obs.shape == (observation_dim(config),) == (OBS_DIM + GOAL_DIMS + payload,)
        np.testing.assert_array_equal(obs[:OBS_DIM], eq2)
        assert env.observation_space.contains(obs)


def test_bad_sensing_settings_are_refused():
    with pytest.raises(ValueError, match="observation"):
        MDPConfig(observation="camera")
    with pytest.raises(ValueError, match="local_size"):
        MDPConfig(observation="local", local_size=4)
    with pytest.raises(ValueError, match="corners"):
        MDPConfig(observation="local", local_size=15, lidar_range=5.0)


def walk_both(grid: AGVEnv, physical: AGVEnv, seed: int, moves: int):
    """Drive both envs through the same random moves from the same reset; before each move assert that their
    observations are equal, and yield (grid ranges, physical ranges) of that step's scan; after it, that both AGVs
    are in the same cell."""
    obs_g, _ = grid.reset(seed=seed)
    obs_p, _ = physical.reset(seed=seed)
    rng = np.random.default_rng(seed)
    for _ in range(moves):
        np.testing.assert_array_equal(obs_p, obs_g)
        yield grid.world.last_scan.ranges, physical.world.last_scan.ranges
        action = int(rng.integers(4))
        obs_g, _, done, _, info_g = grid.step(action)
        obs_p, _, _, _, info_p = physical.step(action)
        assert info_p["cell"] == info_g["cell"]
        if done:
            break


@pytest.mark.parametrize("kind", ["local", "memory"])
@pytest.mark.parametrize(
    "layout", [random_layout(10, 10, 0.25, seed=4), warehouse_layout(12, 14, seed=5)], ids=["random", "warehouse"]
)
def test_physical_lidar_observations_equal_the_grid_under_random_moves(layout, kind):
    """The physical AGV drives random moves; at every step its observation (the local window, or the memory built
    from its own scans and cell) equals the grid's exactly and its ranges match within RANGE_TOLERANCE_M (the racks
    are visual meshes the beams must not hit)."""
    config = MDPConfig(observation=kind)
    grid = AGVEnv(layout, mdp_config=config, task="random")
    physical = AGVEnv(layout, world="mujoco", mdp_config=config, task="random")
    for grid_ranges, physical_ranges in walk_both(grid, physical, seed=7, moves=25):
        np.testing.assert_allclose(physical_ranges, grid_ranges, atol=RANGE_TOLERANCE_M)
    telemetry = physical.world.telemetry()["lidar"]
    assert len(telemetry["angles"]) == len(telemetry["ranges"]) == 32
    assert telemetry["origin"][2] > 0.2  # above the wheels and the deck, below the walls


@pytest.mark.parametrize(
    "layout", [random_layout(12, 12, 0.25, seed=6), warehouse_layout(14, 16, seed=8)], ids=["random", "warehouse"]
)
def test_noisy_physical_memory_equals_the_grid_under_random_moves(layout):
    """With 5 cm noise on every LiDAR hit (the issue's `rangefinder_noise`), the physical AGV's memory observation
    still equals the grid's at every step of random moves: `read_hits` keeps noise out of the cell evidence.  The
    noise is really there: the ranges differ from the grid's by more than the pose offset explains."""
    config = MDPConfig(observation="memory")
    grid = AGVEnv(layout, mdp_config=config, task="random")
    physical = AGVEnv(layout, world="mujoco", mdp_config=config, task="random",
                      world_options={"rangefinder_noise": 0.05})
    worst = max(float(np.abs(physical_ranges - grid_ranges).max())
                for grid_ranges, physical_ranges in walk_both(grid, physical, seed=3, moves=40))
    assert worst > RANGE_TOLERANCE_M


def test_the_lidar_only_tests_physical_geometry():
    """Every geom in the LiDAR's groups, other than the AGV's own, collides: no picture can stop a beam."""
    from agv_mujoco.worlds.mujoco import MujocoWorld
    from agv_mujoco.worlds.mujoco.builder import PHYSICAL_GROUPS

    world = MujocoWorld()
    layout = warehouse_layout(10, 12, seed=1)
    world.reset(layout, layout.start, np.random.default_rng(0))
    model = world.model
    agv = model.body("agv").id
    seen = [g for g in range(model.ngeom) if model.geom_group[g] in PHYSICAL_GROUPS and model.geom_bodyid[g] != agv]
    assert any(model.geom(g).name.startswith("shelf_collider") for g in seen)
    for g in seen:
        assert model.geom_contype[g] or model.geom_conaffinity[g], model.geom(g).name


def test_hits_are_read_at_the_nearest_cell_face():
    """A shelf face 1.5 cells east: the first beam (5.625 degrees) enters it at 1.5 / cos, and the next face it
    crosses lies a whole cell on; a range 4 cm long or short reads as a hit on that face."""
    angles = beam_angles(32)
    exact = 1.5 / np.cos(angles[0])
    for measured in (exact, exact + 0.04, exact - 0.04):
        reading = read_hits((0.0, 0.0), angles[:1], np.array([measured]), 8.0)
        np.testing.assert_allclose(reading.reach, [exact])
        assert reading.hit.tolist() == [True]


def test_a_hit_beside_a_cell_corner_marks_no_obstacle():
    """The second beam (16.875 degrees) from the centre of (1, 1) enters (1, 3) at 1.5 / cos = 1.567 cells and
    (0, 3) at 0.5 / sin = 1.722: 0.155 apart, closer than 5 cm noise on both faces lets one tell.  A range read
    anywhere near either face says only that the way up to (1, 3) is free; the shelf at (1, 3) is still marked,
    by the first beam, whose hit is unambiguous."""
    angles = beam_angles(32)
    near, far = 1.5 / np.cos(angles[1]), 0.5 / np.sin(angles[1])
    assert far - near < AMBIGUOUS_GAP
    for measured in (near, far, near + 0.04, far - 0.04, far + 0.04):
        reading = read_hits((0.0, 0.0), angles[1:2], np.array([measured]), 8.0)
        np.testing.assert_allclose(reading.reach, [near])
        assert reading.hit.tolist() == [False]
    layout = Layout.from_text("....\n.S.#\n...G")
    world = GridWorld()
    world.reset(layout, (1, 1), np.random.default_rng(0))
    scan = world.scan(32, 8.0)
    assert scan.ranges[1] == pytest.approx(near)  # the second beam does hit the shelf, at the near face
    reading = read_hits((0.0, 0.0), scan.angles, scan.ranges, 8.0)
    assert not reading.hit[1] and reading.hit[0]
    only_second = local_window((0.0, 0.0), type(reading)(reading.reach[1:2], reading.hit[1:2]), angles[1:2], 5, None)
    assert (only_second != WINDOW_OBSTACLE).all()
    assert only_second[2, 3] == WINDOW_FREE  # the cell before the shelf
    assert local_window((0.0, 0.0), reading, scan.angles, 5, None)[2, 4] == WINDOW_OBSTACLE


def test_the_last_stretch_before_the_range_is_not_read():
    """A hit 0.16 cells short of the 8-cell range and a miss give the same evidence: free up to 8 - AMBIGUOUS_GAP,
    no obstacle (5 cm noise pushes such a hit past the range half the time)."""
    angles = beam_angles(32)
    face = 7.5 / np.cos(angles[1])  # 7.84 cells; the beam's other faces lie at 5.17 and 8.61
    reading = read_hits((0.0, 0.0), angles[1:3], np.array([face, 8.0]), 8.0)
    np.testing.assert_allclose(reading.reach, [8.0 - AMBIGUOUS_GAP] * 2)
    assert not reading.hit.any()


def test_noise_below_half_the_ambiguous_gap_never_changes_the_reading():
    """Exact grid scans and the same scans with every hit off by up to 0.12 cells (a hit pushed past the range
    reads as a miss, as on the physical LiDAR) give identical evidence, beam for beam; exact hits are read where
    they lie."""
    rng = np.random.default_rng(7)
    angles = beam_angles(32)
    layout = random_layout(16, 16, 0.3, seed=5)
    for cell in layout.free_cells()[:40]:
        exact = cast_on_grid(layout.obstacles, cell, 32, 8.0)
        hit = exact < 8.0
        noisy = np.where(hit, np.minimum(exact + rng.uniform(-0.12, 0.12, 32), 8.0), 8.0)
        truth, seen = read_hits((0.0, 0.0), angles, exact, 8.0), read_hits((0.0, 0.0), angles, noisy, 8.0)
        np.testing.assert_array_equal(seen.reach, truth.reach)
        np.testing.assert_array_equal(seen.hit, truth.hit)
        assert set(np.flatnonzero(truth.hit)) <= set(np.flatnonzero(hit))
        np.testing.assert_array_equal(truth.reach[truth.hit], exact[truth.hit])  # exact hits are read in place
