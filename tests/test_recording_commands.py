"""Logs of all four commands (train, eval, render, transfer): every message of every channel decodes with the
official schema packages (foxglove-schemas-protobuf for Foxglove's channels, jsonschema for ours) and validates,
and `agv inspect --check` agrees."""

from __future__ import annotations

import json

import jsonschema
import pytest
from google.protobuf.unknown_fields import UnknownFieldSet

from agv_mujoco.cli import main
from agv_mujoco.recording import LogScan, read_messages, topics
from agv_mujoco.recording.inspection import check
from agv_mujoco.recording.validation import official_class

pytestmark = pytest.mark.mujoco

POLICY = "policies/bper-paper10.pt"

COMMANDS = {
    "train": ["train", "--episodes", "3", "--no-progress"],
    "eval": ["eval", "--policy", POLICY, "--world", "mujoco", "--tasks", "1"],
    "render": ["render", "--policy", POLICY, "--size", "64x48", "--fps", "2", "--no-progress"],
    "transfer": ["transfer", "--policy", POLICY, "--tasks", "1", "--no-progress"],
}


@pytest.fixture(scope="module")
def logs(tmp_path_factory):
    pytest.importorskip("agv_mujoco.worlds.mujoco")
    folder = tmp_path_factory.mktemp("commands")
    out = {}
    for name, argv in COMMANDS.items():
        extra = ["--out", str(folder / name)] if name == "train" else []
        if name == "render":
            extra = ["--out", str(folder / "render.mp4")]
        out[name] = folder / f"{name}.mcap"
        assert main([*argv, *extra, "--record", str(out[name])]) == 0
    return out


@pytest.mark.parametrize("command", list(COMMANDS))
def test_every_message_decodes_with_the_official_schemas(logs, command):
    scan = LogScan(logs[command])
    validators, decoded = {}, 0
    for channel, message in scan.messages():
        schema = scan.schemas[channel.schema_id]
        if channel.message_encoding == "protobuf":
            assert schema.name == topics.foxglove_schema(channel.topic)
            parsed = official_class(schema.name).FromString(message.data)
            assert len(UnknownFieldSet(parsed)) == 0
        else:
            validator = validators.get(channel.id)
            if validator is None:
                document = json.loads(schema.data)
                jsonschema.Draft202012Validator.check_schema(document)
                validator = validators[channel.id] = jsonschema.Draft202012Validator(document)
            validator.validate(json.loads(message.data))
        decoded += 1
    assert decoded > 0 and scan.complete
    report = check(logs[command])
    assert report.problems == [] and report.notes == []


def test_the_physical_commands_publish_rays_and_the_render_its_camera(logs):
    for command in ("eval", "render"):
        seen = {c.topic for c, _ in LogScan(logs[command]).messages()}
        assert {topics.ROOT.rays, topics.ROOT.wheels, topics.ROOT.tf} <= seen
    seen = {c.topic for c, _ in LogScan(logs["render"]).messages()}
    assert {topics.CAMERA, topics.CAMERA_CALIBRATION, topics.CAMERA_TF} <= seen
    (_, _, calibration), *_ = read_messages(logs["render"], [topics.CAMERA_CALIBRATION])
    assert (calibration.width, calibration.height, calibration.frame_id) == (64, 48, "camera")
    assert calibration.K[2] == 32 and calibration.K[5] == 24 and calibration.K[0] == calibration.K[4] > 0


def test_a_transfer_log_keeps_each_world_in_its_own_namespace(logs):
    grid, mujoco = topics.AgvNamespace("grid"), topics.AgvNamespace("mujoco")
    seen = {c.topic for c, _ in LogScan(logs["transfer"]).messages()}
    assert {grid.tf, grid.pose, grid.path, mujoco.tf, mujoco.pose, mujoco.rays, mujoco.wheels} <= seen
    assert topics.ROOT.tf not in seen and topics.ROOT.pose not in seen
    children = {m.child_frame_id for _, _, m in read_messages(logs["transfer"], [grid.tf, mujoco.tf])}
    assert {"grid/agv", "mujoco/agv", "mujoco/agv/range_front"} <= children
    *_, (_, _, last_scene) = read_messages(logs["transfer"], [topics.SCENE])
    assert {"grid/agv", "mujoco/agv", "shelves", "shortest_path"} <= {e.id for e in last_scene.entities}
