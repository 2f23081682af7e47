"""Dead reckoning with the AGV's own sensors: encoders + gyro keep the believed cell right over long walks at the
default noise, floor codes re-anchor the estimate to millimetres, and each sensor reads only what it could see."""

from __future__ import annotations

import math

import numpy as np
import pytest

from agv_mujoco.maps.layout import Layout
from agv_mujoco.maps.specs import load_named
from agv_mujoco.worlds.mujoco import MujocoWorld
from agv_mujoco.worlds.mujoco.builder import VISUAL_GROUP, cell_at, cell_centre
from agv_mujoco.worlds.mujoco.controller import wrap

# isort: split
import mujoco  # after agv_mujoco.worlds.mujoco, which picks the headless GL backend

pytestmark = pytest.mark.mujoco

PAPER = load_named("paper-10")


def _walk(world: MujocoWorld, moves: int, seed: int = 0) -> list[tuple[float, float, bool]]:
    """A random walk of `moves` executed moves on paper-10: (odometry error m, deg, believed cell == true cell)."""
    rng = np.random.default_rng(seed)
    world.reset(PAPER, PAPER.start, rng)
    out = []
    while len(out) < moves:
        free = [a for a, v in enumerate(world.sense()) if v != -1]
        result = world.move(int(rng.choice(free)))
        x, y, _ = world.controller.pose()
        error_m, error_deg = result.details["odometry_error"]
        out.append((error_m, error_deg, result.cell == cell_at(PAPER, x, y)))
    return out


def test_encoders_and_gyro_keep_the_cell_over_a_long_walk_at_the_default_noise():
    walk = _walk(MujocoWorld(odometry=True), 60)
    assert all(same for _, _, same in walk)
    assert max(m for m, _, _ in walk) < 0.15
    assert max(d for _, d, _ in walk) < 2.0


def test_floor_codes_re_anchor_the_estimate_to_millimetres():
    world = MujocoWorld(odometry=True, floor_codes=True)
    walk = _walk(world, 60)
    assert all(same for _, _, same in walk)
    assert max(m for m, _, _ in walk) < 0.015 and max(d for _, d, _ in walk) < 1.0
    assert world.controller.estimate.fix_count >= 60  # at least one reading per cell reached
    codes = world.model.geom("floor_codes")
    assert codes.group[0] == VISUAL_GROUP and codes.contype[0] == 0 and codes.conaffinity[0] == 0
    plain = MujocoWorld(odometry=True)
    plain.reset(PAPER, PAPER.start, np.random.default_rng(0))
    assert "floor_codes" not in [plain.model.geom(i).name for i in range(plain.model.ngeom)]  # drawn only when on


def test_the_floor_camera_reads_a_code_only_within_its_range_and_with_its_noise():
    open_map = Layout.from_text("...\n.S.\n..G\n")
    world = MujocoWorld(odometry=True, floor_codes=True, floor_code_noise=0.0, floor_code_heading_noise_deg=0.0)
    world.reset(open_map, open_map.start, np.random.default_rng(0))
    reader = world.controller.estimate.fixes
    cx, cy = cell_centre(open_map, open_map.start)
    root = world.model.joint("agv_root").qposadr[0]
    for offset, seen in ((0.02, True), (0.06, False)):
        world.data.qpos[root:root + 2] = [cx + offset, cy]
        world.data.qpos[root + 3:root + 7] = [math.cos(0.1), 0, 0, math.sin(0.1)]  # yaw 0.2 rad
        mujoco.mj_forward(world.model, world.data)
        fix = reader.read()
        assert (fix is not None) == seen
        if seen:
            assert fix == pytest.approx((cx + offset, cy, 0.2), abs=1e-9)  # noise off: exactly the true pose
    noisy = MujocoWorld(odometry=True, floor_codes=True)
    noisy.reset(open_map, open_map.start, np.random.default_rng(0))
    readings = np.array([noisy.controller.estimate.fixes.read() for _ in range(400)])
    assert readings[:, 0].std() == pytest.approx(noisy.config.floor_code_noise, rel=0.2)
    assert np.degrees(readings[:, 2]).std() == pytest.approx(noisy.config.floor_code_heading_noise_deg, rel=0.2)


def test_gyro_bias_drifts_the_heading_at_rest_and_reproduces_from_the_reset_rng():
    def drift(seed: int, **options) -> float:
        world = MujocoWorld(odometry=True, **options)
        world.reset(PAPER, PAPER.start, np.random.default_rng(seed))
        for _ in range(500):  # 10 s standing still
            world.controller.tick(0.0, 0.0)
        return math.degrees(wrap(world.controller.estimate.pose()[2] - world.controller.pose()[2]))

    assert drift(0) == drift(0)
    biased = [drift(seed, gyro_bias=0.1, gyro_noise_density=0.0) for seed in range(4)]
    assert 0.05 < np.mean(np.abs(biased)) < 3.0  # 0.1 deg/s std over 10 s: about 1 degree
    assert abs(drift(0, gyro_bias=0.0, gyro_noise_density=0.0, gyro_scale_error=0.0)) < 1e-6


def test_encoder_heading_is_the_fallback_without_the_gyro():
    world = MujocoWorld(odometry=True, odometry_gyro=False, odometry_noise=0.0)
    world.reset(PAPER, PAPER.start, np.random.default_rng(0))
    assert world.controller.estimate.gyro is None
    result = world.move(3)
    assert result.details["odometry_error"][0] < 0.01
