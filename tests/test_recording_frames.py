"""Sensor readings are drawn from where they were measured: a rangefinder's ray in the log, carried into the world
through the AGV's transform, ends where MuJoCo's own sensor site and reading put the hit."""

from __future__ import annotations

import math

import numpy as np
import pytest

from agv_mujoco.recording import read_messages, topics
from agv_mujoco.recording.sensors import RANGEFINDER_SITES

pytestmark = pytest.mark.mujoco


def _to_world(transform, point):
    q, t = transform.rotation, transform.translation
    yaw = 2 * math.atan2(q.z, q.w)
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([t.x + c * point.x - s * point.y, t.y + s * point.x + c * point.y, t.z + point.z])


def _transforms(path):
    """The world -> agv transform at each log time, and the static transforms below `agv` by child frame."""
    moving, static = {}, {}
    for _, t, message in read_messages(path, [topics.ROOT.tf]):
        if message.parent_frame_id == "world":
            moving[t] = message
        else:
            static[message.child_frame_id] = message
    return moving, static


def test_rays_end_on_what_the_rangefinders_hit(tmp_path):
    pytest.importorskip("agv_mujoco.worlds.mujoco")
    from agv_mujoco.envs.agv_env import AGVEnv
    from agv_mujoco.envs.mdp import MDPConfig
    from agv_mujoco.recording import RecordingWrapper

    env = RecordingWrapper(AGVEnv("paper-10", world="mujoco", mdp_config=MDPConfig(max_steps=4)), tmp_path / "m.mcap")
    env.reset(seed=0)
    world = env.unwrapped.world
    truth = []  # per step: MuJoCo's hit points, for the sensors that hit something
    for action in (3, 1, 3, 1):
        env.step(action)
        hits = []
        for name, distance in zip(RANGEFINDER_SITES, world.ranges(), strict=True):
            site = world.data.site(f"range_{name}")
            if distance >= 0:
                hits.append(site.xpos + distance * site.xmat.reshape(3, 3)[:, 2])
        truth.append(hits)
    env.close()

    steps = [t for _, t, _ in read_messages(tmp_path / "m.mcap", [topics.STEP])]
    moving_at, static = _transforms(tmp_path / "m.mcap")
    assert set(static) == {f"agv/range_{n}" for n in RANGEFINDER_SITES}
    assert all(f.parent_frame_id == "agv" for f in static.values())
    rays = {t: m for _, t, m in read_messages(tmp_path / "m.mcap", [topics.ROOT.rays])}
    assert len(steps) == 4
    for t, hits in zip(steps, truth, strict=True):
        moving = moving_at[t]
        (entity,) = rays[t].entities
        assert entity.frame_id == "agv" and entity.frame_locked
        ends = entity.lines[0].points[1::2] if entity.lines else []
        drawn = [_to_world(moving, p) for p in ends]
        assert len(drawn) == len(hits) > 0
        for got, want in zip(drawn, hits, strict=True):
            assert np.linalg.norm(got - want) < 0.01  # within a centimetre of MuJoCo's hit point


def test_a_lidar_scan_is_a_laser_scan_in_its_own_frame(tmp_path):
    from agv_mujoco.envs.agv_env import AGVEnv
    from agv_mujoco.envs.mdp import MDPConfig
    from agv_mujoco.recording import RecordingWrapper

    env = RecordingWrapper(AGVEnv("paper-10", mdp_config=MDPConfig(observation="lidar", max_steps=3)),
                           tmp_path / "l.mcap")
    env.reset(seed=0)
    scans = []
    for action in (1, 3, 0):  # down, right, up: the grid AGV faces each way in turn
        env.step(action)
        scans.append(env.unwrapped.world.last_scan)
    env.close()
    steps = [t for _, t, _ in read_messages(tmp_path / "l.mcap", [topics.STEP])]
    moving_at, static = _transforms(tmp_path / "l.mcap")
    mount = static["agv/lidar"]
    lasers = {t: m for _, t, m in read_messages(tmp_path / "l.mcap", [topics.ROOT.lidar])}
    for t, scan in zip(steps, scans, strict=True):
        laser = lasers[t]
        assert laser.frame_id == "agv/lidar" and len(laser.ranges) == len(scan.ranges)
        moving = moving_at[t]
        step = (laser.end_angle - laser.start_angle) / (len(laser.ranges) - 1)
        for i in (0, 7, len(scan.ranges) - 1):
            bearing = laser.start_angle + i * step
            beam = type(moving.translation)(x=mount.translation.x + laser.ranges[i] * math.cos(bearing),
                                            y=mount.translation.y + laser.ranges[i] * math.sin(bearing), z=0.0)
            got = _to_world(moving, beam)[:2]
            want = np.asarray(scan.origin) + scan.ranges[i] * np.array([math.cos(scan.angles[i]),
                                                                       math.sin(scan.angles[i])])
            assert np.linalg.norm(got - want) < 1e-6
