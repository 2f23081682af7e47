"""ROS 2 logs of every command that records (train, eval on the physical world, transfer, render, the physical
fleet): rosbags reads each back and deserialises every message, every channel offers QoS, the tf tree reaches
every AGV's base_link from map, and `agv inspect --check` finds nothing wrong."""

from __future__ import annotations

import pytest
from rosbags.rosbag2 import Reader

from agv_mujoco.cli import main
from agv_mujoco.recording.inspection import check
from agv_mujoco.recording.ros2_log import typestore

pytestmark = [pytest.mark.mujoco, pytest.mark.slow]

POLICY = "policies/bper-paper10.pt"

COMMANDS = {
    "train": ["train", "--episodes", "2", "--no-progress", "--set", "mdp.max_steps=30"],
    "eval": ["eval", "--policy", POLICY, "--world", "mujoco", "--tasks", "1"],
    "transfer": ["transfer", "--policy", POLICY, "--tasks", "1", "--no-progress"],
    "render": ["render", "--policy", POLICY, "--size", "64x48", "--fps", "2", "--no-progress"],
    "fleet": ["fleet", "--agvs", "3", "--steps", "12", "--world", "mujoco", "--set", "physics.odometry=true"],
}
BASES = {"train": ["base_link"], "eval": ["base_link"], "render": ["base_link"],
         "transfer": ["grid/base_link", "mujoco/base_link"], "fleet": ["agv0/base_link", "agv1/base_link",
                                                                      "agv2/base_link"]}


@pytest.fixture(scope="module")
def logs(tmp_path_factory):
    pytest.importorskip("agv_mujoco.worlds.mujoco")
    folder = tmp_path_factory.mktemp("ros2-commands")
    out = {}
    for name, argv in COMMANDS.items():
        extra = {"train": ["--out", str(folder / name)], "render": ["--out", str(folder / "render.mp4")]}
        out[name] = folder / f"{name}.mcap"
        assert main([*argv, *extra.get(name, []), "--record", str(out[name]), "--profile", "ros2"]) == 0
    return out


@pytest.mark.parametrize("command", list(COMMANDS))
def test_rosbags_deserialises_every_message_and_the_tf_tree_holds(logs, command):
    store = typestore()
    parents: dict[str, str] = {}
    deserialised = 0
    with Reader(logs[command]) as reader:
        assert all(c.ext.offered_qos_profiles for c in reader.connections)
        total = sum(c.msgcount for c in reader.connections)
        last: dict[str, int] = {}
        for connection, t, raw in reader.messages():
            message = store.deserialize_cdr(raw, connection.msgtype)
            deserialised += 1
            assert t >= last.get(connection.topic, 0)
            last[connection.topic] = t
            for stamped in getattr(message, "transforms", []):
                parents[stamped.child_frame_id] = stamped.header.frame_id
    assert deserialised == total > 0
    for base in BASES[command]:
        chain = [base]
        while chain[-1] in parents:
            chain.append(parents[chain[-1]])
        assert chain == [base, base.replace("base_link", "odom"), "map"]
    assert check(logs[command]).problems == []
