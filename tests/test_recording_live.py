"""`--live`: a real WebSocket client (the `websockets` package, loopback only) speaks the Foxglove WebSocket protocol
to the recorder's server, subscribes to every channel, and decodes what it receives with the official schemas."""

from __future__ import annotations

import json
import struct
import time

import jsonschema
import pytest

from agv_mujoco.envs.agv_env import AGVEnv
from agv_mujoco.envs.mdp import MDPConfig
from agv_mujoco.recording import RecordingWrapper, open_recorder, topics
from agv_mujoco.recording.inspection import check
from agv_mujoco.recording.live import Address, parse_address
from agv_mujoco.recording.validation import official_class

websockets_sync = pytest.importorskip("websockets.sync.client")

SUBPROTOCOL = "foxglove.sdk.v1"
"""What foxglove-sdk 0.30 serves (its successor to the older "foxglove.websocket.v1"; the framing is the same)."""
MESSAGE_DATA = 0x01


def _wait(condition, seconds: float = 10.0) -> None:
    deadline = time.monotonic() + seconds
    while not condition():
        assert time.monotonic() < deadline, "timed out"
        time.sleep(0.01)


def _advertised(ws, wanted: set[str]) -> dict[int, dict]:
    channels: dict[int, dict] = {}
    while not wanted <= {c["topic"] for c in channels.values()}:
        frame = ws.recv(timeout=10)
        if isinstance(frame, str):
            message = json.loads(frame)
            if message["op"] == "advertise":
                channels.update({c["id"]: c for c in message["channels"]})
    return channels


def test_a_live_client_receives_and_decodes_every_channel(tmp_path):
    recorder = open_recorder(tmp_path / "also-recorded.mcap", command="test", live=Address("127.0.0.1", 0))
    env = RecordingWrapper(AGVEnv("paper-10", mdp_config=MDPConfig(max_steps=12)), recorder)
    try:
        env.reset(seed=0)  # opens every channel of the episode, so the client sees them advertised
        with websockets_sync.connect(str(recorder.live.address), subprotocols=[SUBPROTOCOL]) as ws:
            assert ws.subprotocol == SUBPROTOCOL
            channels = _advertised(ws, {topics.STEP, topics.SCENE, topics.MAP, topics.ROOT.tf, topics.EPISODE})
            subscriptions = dict(enumerate(channels, start=1))
            ws.send(json.dumps({"op": "subscribe",
                                "subscriptions": [{"id": s, "channelId": c} for s, c in subscriptions.items()]}))
            _wait(lambda: recorder.live.watched)
            steps = 0
            while not any(env.step(3)[2:4]):
                steps += 1
            steps += 1
            received: dict[str, list] = {}
            while len(received.get(topics.EPISODE, [])) < 1:
                frame = ws.recv(timeout=10)
                if isinstance(frame, str):
                    continue
                assert frame[0] == MESSAGE_DATA
                subscription, _log_time = struct.unpack_from("<IQ", frame, 1)
                channel = channels[subscriptions[subscription]]
                payload = frame[13:]
                if channel["encoding"] == "protobuf":
                    decoded = official_class(channel["schemaName"]).FromString(payload)
                else:
                    decoded = json.loads(payload)
                    jsonschema.validate(decoded, json.loads(channel["schema"]))
                received.setdefault(channel["topic"], []).append(decoded)
    finally:
        env.close()
        recorder.close()
    assert len(received[topics.STEP]) == steps == 12
    assert received[topics.EPISODE][0]["steps"] == 12
    assert {e.id for e in received[topics.SCENE][-1].entities} >= {"shelves", "goal", "start", "shortest_path"}
    assert received[topics.ROOT.tf][-1].child_frame_id == "agv"
    report = check(tmp_path / "also-recorded.mcap")  # written as it went, while the client watched
    assert report.problems == [] and report.notes == []


def test_a_live_only_run_with_nobody_watching_builds_nothing(tmp_path):
    recorder = open_recorder(None, command="test", live=Address("127.0.0.1", 0))
    env = RecordingWrapper(AGVEnv("paper-10", mdp_config=MDPConfig(max_steps=5)), recorder)
    env.reset(seed=0)
    while not any(env.step(3)[2:4]):
        pass
    assert recorder._pending == [] and not recorder.live.watched
    env.close()
    recorder.close()


@pytest.mark.parametrize(("text", "address"), [
    ("127.0.0.1:9000", Address("127.0.0.1", 9000)), (":9001", Address("127.0.0.1", 9001)),
    ("9002", Address("127.0.0.1", 9002)), ("0.0.0.0", Address("0.0.0.0", 8765)), ("[::1]:9003", Address("::1", 9003)),
])
def test_live_addresses(text, address):
    assert parse_address(text) == address


def test_bad_live_address_is_one_line(capsys):
    from agv_mujoco.cli import main

    with pytest.raises(SystemExit) as exc:
        main(["train", "--out", "x", "--live", "host:99999"])
    assert exc.value.code == 2 and "--live" in capsys.readouterr().err
