"""The AGV as built: tyres whose spin friction acts (condim 4, one contact patch), compliant casters that
leave the load on the drive wheels, wheels inside the footprint; payload, actuator latency and wheel odometry."""

from __future__ import annotations

import math

import numpy as np
import pytest

from agv_mujoco.maps.layout import Layout
from agv_mujoco.worlds.mujoco import MujocoWorld, PhysicsConfig
from agv_mujoco.worlds.mujoco.builder import agv_model_path

# isort: split
import mujoco  # after agv_mujoco.worlds.mujoco, which picks the headless GL backend

pytestmark = pytest.mark.mujoco

OPEN = Layout.from_text("....\n.S..\n...G\n")


def _world(**options) -> MujocoWorld:
    world = MujocoWorld(**options)
    world.reset(OPEN, OPEN.start, np.random.default_rng(0))
    return world


def _normal_loads(world: MujocoWorld) -> dict[str, float]:
    m, d = world.model, world.data
    force, load = np.zeros(6), {}
    for i in range(d.ncon):
        mujoco.mj_contactForce(m, d, i, force)
        names = [m.geom(g).name for g in d.contact[i].geom]
        part = names[1] if names[0] == "floor" else names[0]
        load[part] = load.get(part, 0.0) + float(force[0])
    return load


def test_tyres_use_spin_and_rolling_friction_and_touch_at_one_point_each():
    world = _world()
    mujoco.mj_step(world.model, world.data, 200)
    for name in ("wheel_left", "wheel_right"):
        geom = world.model.geom(name)
        assert geom.condim == 4 and geom.friction[1] > 0  # torsional friction applies from condim 4 up
    load = _normal_loads(world)
    assert sorted(load) == ["caster_back", "caster_front", "wheel_left", "wheel_right"]
    tyre_contacts = [c for c in world.data.contact[:world.data.ncon] if "wheel" in world.model.geom(c.geom[1]).name]
    assert len(tyre_contacts) == 2


def test_compliant_casters_leave_most_of_the_weight_on_the_drive_wheels():
    world = _world()
    mujoco.mj_step(world.model, world.data, 400)
    load = _normal_loads(world)
    weight = world.model.body_subtreemass[world.model.body("agv").id] * 9.81
    assert sum(load.values()) == pytest.approx(weight, rel=0.02)
    assert (load["wheel_left"] + load["wheel_right"]) / weight > 0.6  # 68 %; 35 % on rigid casters


def test_nothing_sticks_out_of_the_chassis_footprint():
    spec = mujoco.MjSpec.from_file(str(agv_model_path()))
    half_width = spec.geom("chassis").size[1]
    for side in ("left", "right"):
        assert abs(spec.body(f"wheel_{side}").pos[1]) + spec.geom(f"wheel_{side}").size[2] <= half_width


def test_payload_adds_its_mass_and_latency_holds_commands_back():
    nominal, loaded = _world(), _world(payload_mass=30.0)
    agv = nominal.model.body("agv").id
    assert loaded.model.body_subtreemass[agv] == pytest.approx(nominal.model.body_subtreemass[agv] + 30.0)
    lagging = _world(actuator_latency=0.06)  # 3 ticks at 50 Hz
    for _ in range(3):
        lagging.controller.tick(0.5, 0.0)
        assert lagging.data.ctrl[0] == 0.0
    lagging.controller.tick(0.5, 0.0)
    assert lagging.data.ctrl[0] > 0
    with pytest.raises(ValueError):
        PhysicsConfig(actuator_latency=-0.1)


def test_odometry_tracks_a_straight_move_and_the_cell_comes_from_it():
    world = _world(odometry=True, odometry_noise=0.0)
    result = world.move(3)
    assert not result.blocked and result.cell == (1, 2)
    error_m, error_deg = result.details["odometry_error"]
    assert error_m < 0.01 and error_deg < 0.5
    estimate = world.controller.estimate
    estimate.x += OPEN.cell_size  # the AGV now believes it is a cell further right
    assert world.cell == (1, 3)
    assert "odometry_error" not in _world().move(3).details  # off by default


def test_odometry_noise_reproduces_from_the_reset_rng_and_drifts_the_estimate():
    a, b = _world(odometry=True, odometry_noise=0.05), _world(odometry=True, odometry_noise=0.05)
    for world in (a, b):
        world.move(3)
        world.move(1)
    assert a.controller.estimate.pose() == b.controller.estimate.pose()
    clean = _world(odometry=True, odometry_noise=0.0)
    clean.move(3)
    clean.move(1)
    assert not math.isclose(a.controller.estimate.pose()[0], clean.controller.estimate.pose()[0], abs_tol=1e-6)


def test_training_takes_physics_settings_for_the_physical_world_only(tmp_path, capsys):
    from agv_mujoco.cli import main
    from agv_mujoco.runs.training import TrainConfig, make_env

    env = make_env(TrainConfig(world="mujoco", physics=PhysicsConfig(rangefinder_noise=0.2), out=str(tmp_path / "r")))
    assert env.world.config.rangefinder_noise == 0.2
    env.close()
    assert main(["train", "--physics", "rangefinder_noise=0.2", "--out", str(tmp_path / "g")]) == 2
    assert "--world mujoco" in capsys.readouterr().err
