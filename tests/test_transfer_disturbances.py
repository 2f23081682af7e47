"""The physical world's disturbances (rangefinder noise, floor friction, wheel torque limit): off by default,
applied where they claim to be, and reproducible."""

import numpy as np
import pytest

from agv_mujoco.maps.specs import load_named
from agv_mujoco.worlds.mujoco import MujocoWorld, PhysicsConfig
from agv_mujoco.worlds.mujoco.disturbances import RangeNoise

pytestmark = pytest.mark.mujoco

PAPER10 = load_named("paper-10")


def world(**options) -> MujocoWorld:
    w = MujocoWorld(**options)
    w.reset(PAPER10, PAPER10.start, np.random.default_rng(0))
    return w


def test_defaults_are_the_nominal_world():
    nominal = world()
    assert nominal.model.geom_friction[nominal.model.geom("floor").id][0] == 1.0
    assert list(nominal.model.actuator_forcerange[0]) == [-12.0, 12.0]
    assert nominal.ranges() == nominal.ranges() == nominal._rangefinders.read()


@pytest.mark.parametrize("options", [{"rangefinder_noise": -0.1}, {"floor_friction": 0.0},
                                     {"wheel_torque_limit": -2.0}])
def test_bad_values_are_refused(options):
    with pytest.raises(ValueError, match=next(iter(options))):
        PhysicsConfig(**options)


def test_friction_reaches_floor_and_tyres_and_torque_reaches_both_wheels():
    w = world(floor_friction=0.3, wheel_torque_limit=4.0)
    m = w.model
    for name in ("floor", "wheel_left", "wheel_right"):
        assert m.geom_friction[m.geom(name).id][0] == pytest.approx(0.3)
    assert m.geom_friction[m.geom("caster_front").id][0] == 1.0  # frictionless by condim 1, untouched
    for name in ("wheel_left", "wheel_right"):
        assert list(m.actuator_forcerange[m.actuator(name).id]) == [-4.0, 4.0]


def test_noise_is_one_draw_per_instant_and_a_miss_stays_a_miss():
    noise = RangeNoise(0.1, np.random.default_rng(1))
    first = noise([1.0, -1.0, 2.0, 0.5], 0.0)
    assert first == noise([1.0, -1.0, 2.0, 0.5], 0.0)  # a recorder reading telemetry sees the same measurement
    assert first[1] == -1.0 and first[0] != 1.0
    assert noise([1.0, -1.0, 2.0, 0.5], 0.02) != first


def test_noisy_world_reproduces_from_its_reset_rng():
    a, b, clean = world(rangefinder_noise=0.2), world(rangefinder_noise=0.2), world()
    assert a.ranges() == b.ranges() != clean.ranges()
    assert a.telemetry()["rangefinders"] == a.ranges()


def test_a_weak_motor_or_a_slippery_floor_shows_in_the_move_figures():
    for options in ({"wheel_torque_limit": 0.5}, {"floor_friction": 0.05}):
        w = world(**options)
        result = w.move(3)  # paper-10's start (0, 0) has a free cell to its right
        assert result.details["timeout"] or result.details["pose_error"][0] > 0.05, options
