"""The collision bits and the scenery body only skip tests that can never find a contact: a walk in the shipped world
and in the same world with every collidable pair tested (the old model) is the same trajectory, bit for bit."""

from __future__ import annotations

import numpy as np
import pytest

import agv_mujoco.worlds.mujoco.world as world_module
from agv_mujoco.maps.specs import load_named
from agv_mujoco.worlds.mujoco import MujocoWorld
from agv_mujoco.worlds.mujoco.builder import build_spec

pytestmark = pytest.mark.mujoco

PAPER = load_named("paper-10")


def _every_pair_tested(layout, timestep=None):
    """The warehouse as before the filter: every collidable geom against every other, the chassis-wheel overlap
    excluded as the old agv.xml did."""
    spec = build_spec(layout, timestep)
    for geom in spec.geoms:
        if geom.contype or geom.conaffinity:
            geom.contype, geom.conaffinity = 3, 3
    for side in ("left", "right"):
        spec.add_exclude(bodyname1="agv", bodyname2=f"wheel_{side}")
    return spec


def _walk(world: MujocoWorld, moves: int = 60) -> list:
    rng = np.random.default_rng(3)
    world.reset(PAPER, PAPER.start, rng)
    trace = []
    for _ in range(moves):
        action = int(rng.integers(4))
        sensed = world.sense()
        result = world.move(action)
        trace.append((sensed, result.cell, result.blocked, world.ranges(), world.data.qpos.tolist()))
    return trace


def test_filtered_pairs_leave_every_reading_and_trajectory_unchanged(monkeypatch):
    shipped = _walk(MujocoWorld())
    monkeypatch.setattr(world_module, "build_spec", _every_pair_tested)
    unfiltered = MujocoWorld()
    reference = _walk(unfiltered)
    assert unfiltered.model.geom("chassis").conaffinity[0] == 3  # the reference really tests every pair
    assert sum(not blocked for _, _, blocked, _, _ in shipped) >= 25
    assert shipped == reference


def test_the_shelves_touch_the_chassis_and_nothing_else_of_the_agv():
    model = build_spec(PAPER).compile()

    def collide(a: str, b: str) -> bool:
        ga, gb = model.geom(a), model.geom(b)
        return bool(ga.contype[0] & gb.conaffinity[0] or gb.contype[0] & ga.conaffinity[0])

    shelf = "shelf_collider_0"
    assert collide(shelf, "chassis") and collide("wall_north", "chassis")
    assert not any(collide(shelf, g) for g in ("wheel_left", "wheel_right", "caster_front", "caster_back"))
    assert all(collide("floor", g) for g in ("wheel_left", "wheel_right", "caster_front", "caster_back"))
    assert not collide("floor", "chassis") and not collide("chassis", "wheel_left")
    scenery = model.body("scenery").id
    assert all(model.geom_bodyid[model.geom(f"racks_{p}").id] == scenery for p in ("frame", "boards", "goods"))
