"""The rangefinder rays: physical geometry only (never the rack meshes or markers), a range limit, fresh readings."""

from __future__ import annotations

import numpy as np
import pytest

from agv_mujoco.maps.layout import Layout
from agv_mujoco.worlds.mujoco import MujocoWorld
from agv_mujoco.worlds.mujoco.builder import COLLIDER_GROUP, PHYSICAL_GROUP, RAY_GEOMGROUP
from agv_mujoco.worlds.mujoco.rangefinders import MISS

# isort: split
import mujoco  # after agv_mujoco.worlds.mujoco, which picks the headless GL backend

pytestmark = pytest.mark.mujoco

CORRIDOR = Layout.from_text("S...#\n....G\n")


def _world(layout: Layout = CORRIDOR, **options) -> MujocoWorld:
    world = MujocoWorld(**options)
    world.reset(layout, layout.start, np.random.default_rng(0))
    return world


def test_every_geom_a_ray_can_hit_is_physical_and_every_visual_geom_is_masked():
    world = _world()
    m = world.model
    for g in range(m.ngeom):
        seen = bool(RAY_GEOMGROUP[m.geom_group[g]])
        collides = m.geom_contype[g] != 0 or m.geom_conaffinity[g] != 0
        assert seen == collides, m.geom(g).name
    assert set(np.flatnonzero(RAY_GEOMGROUP)) == {PHYSICAL_GROUP, COLLIDER_GROUP}


def test_front_ray_reads_the_shelf_collider_face_not_the_rack_mesh():
    world = _world()
    world.place((0, 3), 0.0)  # facing +x, the shelf (0, 4) one cell ahead: its collider face is at x = 4
    front = world.ranges()[0]
    x, _, _ = world.controller.pose()
    site_x = x + world.model.site("range_front").pos[0]
    assert front == pytest.approx(4.0 - site_x, abs=1e-6)
    # MuJoCo's own unmasked ray from the same site hits the same face or the rack mesh in front of it.
    d = world.data
    site = world.model.site("range_front").id
    unmasked = mujoco.mj_ray(world.model, d, d.site_xpos[site], np.array([1.0, 0, 0]), None, 1,
                             world.model.body("agv").id, np.zeros(1, np.int32))
    assert unmasked <= front + 1e-9


def test_surfaces_beyond_the_range_limit_read_as_a_miss():
    layout = Layout(np.zeros((2, 8), bool), (0, 0), (1, 7))
    far, near = _world(layout), _world(layout, rangefinder_range=3.0)
    far.place((0, 0), 0.0)
    near.place((0, 0), 0.0)
    assert 8.0 > far.ranges()[0] > 3.0  # the east wall, 7.25 m ahead of the front sensor
    assert near.ranges()[0] == MISS


def test_a_range_limit_too_short_for_the_cell_is_refused():
    with pytest.raises(ValueError, match="rangefinder_range"):
        _world(Layout.from_text("S...#\n....G\n", cell_size=4.0), rangefinder_range=3.0)


def test_readings_follow_the_agv_after_a_move():
    world = _world()
    before = world.ranges()
    world.move(3)
    assert world.ranges() != before and world.ranges()[0] == pytest.approx(before[0] - 1.0, abs=0.01)
