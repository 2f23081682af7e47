"""Every channel round-trips through the stock `mcap` reader with Foxglove's exact schema names, and holds what a
Foxglove user needs: the whole scene in every `/scene`, a coloured map, paths, poses, sensor frames."""

from __future__ import annotations

import json

import numpy as np
import pytest
from mcap.reader import make_reader
from recording_helpers import START_NS, record_run

from agv_mujoco.maps.planning import shortest_length
from agv_mujoco.maps.specs import resolve
from agv_mujoco.recording import read_messages, scene, topics
from agv_mujoco.recording.reader import protobuf_decoder
from agv_mujoco.recording.scene import MAP_RGBA, cell_centre

LAYOUT = resolve("paper-10").layouts[0]
AGV = topics.ROOT


@pytest.fixture(scope="module")
def grid_log(tmp_path_factory):
    path = tmp_path_factory.mktemp("grid") / "run.mcap"
    return path, record_run(path)


@pytest.fixture(scope="module")
def physical_log(tmp_path_factory):
    path = tmp_path_factory.mktemp("physical") / "run.mcap"
    return path, record_run(path, physical=True, episodes=2)


def stock_messages(path):
    with path.open("rb") as f:
        reader = make_reader(f)
        return [(s, c, m) for s, c, m in reader.iter_messages(log_time_order=False)], reader.get_summary()


def test_stock_reader_sees_foxglove_schemas(grid_log, physical_log):
    json_names = {topics.STEP: topics.STEP_SCHEMA, topics.EPISODE: topics.EPISODE_SCHEMA,
                  AGV.wheels: topics.WHEELS_SCHEMA}
    shared = {topics.MAP, topics.SCENE, AGV.tf, AGV.pose, AGV.path, topics.STEP, topics.EPISODE}
    for path, expected in ((grid_log[0], shared), (physical_log[0], shared | {AGV.wheels})):
        messages, summary = stock_messages(path)
        seen = {c.topic: s.name for s, c, _ in messages}
        assert set(seen) == expected
        for topic, schema in seen.items():
            assert schema == (topics.foxglove_schema(topic) or json_names[topic])
        assert summary.statistics.message_count == len(messages)


def test_log_time_never_goes_back_and_episodes_follow_each_other(physical_log):
    times = [t for _, t, _ in read_messages(physical_log[0])]
    assert times == sorted(times) and times[0] == START_NS
    starts = [t for topic, t, m in read_messages(physical_log[0], [topics.STEP]) if m["step"] == 1]
    assert len(starts) == 2 and starts[1] > starts[0]


def test_step_records_carry_what_the_loop_sent(grid_log):
    path, sent = grid_log
    steps = [m for _, _, m in read_messages(path, [topics.STEP])]
    assert len(steps) == len(sent)
    for got, want in zip(steps, sent, strict=True):
        assert (got["episode"], got["step"], got["action"], got["cell"]) == (
            want["episode"], want["step"], want["action"], want["cell"])
        assert got["q_values"] == pytest.approx(want["q"]) and got["reward"] == pytest.approx(want["reward"])
        assert got["terms"] == pytest.approx({k: getattr(want["terms"], k) for k in ("r1", "r2", "r3", "r4", "rho")})
        assert (got["epsilon"], got["tau"]) == (0.5, 2.0) and len(got["state"]) == 6
        assert set(got["neighbours"]) == {"up", "down", "left", "right"}


def test_the_step_schema_follows_the_observation(tmp_path):
    from agv_mujoco.envs.agv_env import AGVEnv
    from agv_mujoco.envs.mdp import MDPConfig
    from agv_mujoco.recording import RecordingWrapper
    from agv_mujoco.recording.inspection import check, csv_columns, export_csv, state_dim

    env = RecordingWrapper(AGVEnv("paper-10", mdp_config=MDPConfig(observation_extension="position", max_steps=3)),
                           tmp_path / "x.mcap")
    env.reset(seed=0)
    while not any(env.step(3)[2:4]):
        pass
    env.close()
    assert state_dim(tmp_path / "x.mcap") == 10
    assert check(tmp_path / "x.mcap").problems == []
    assert export_csv(tmp_path / "x.mcap", tmp_path / "x.csv") == 3
    header, *rows = [line.split(",") for line in (tmp_path / "x.csv").read_text().splitlines()]
    assert header == csv_columns(10) and all(len(row) == len(header) for row in rows)


def test_episode_summaries_match_the_steps(grid_log):
    path, sent = grid_log
    episodes = [m for _, _, m in read_messages(path, [topics.EPISODE])]
    assert [e["episode"] for e in episodes] == [0, 1, 2]
    for e in episodes:
        mine = [s for s in sent if s["episode"] == e["episode"]]
        assert e["steps"] == len(mine) and e["return"] == pytest.approx(sum(s["reward"] for s in mine))
        assert e["optimal_length"] > 0 and isinstance(e["success"], bool)


def test_pose_follows_the_cell_in_the_world_frame(grid_log):
    path, sent = grid_log
    poses = [m for _, _, m in read_messages(path, [AGV.pose])]
    transforms = [m for _, _, m in read_messages(path, [AGV.tf])]
    assert len(poses) == len(transforms) == len(sent) + 3  # one initial pose per episode
    x, y = cell_centre(tuple(sent[-1]["cell"]), LAYOUT)
    assert (poses[-1].pose.position.x, poses[-1].pose.position.y) == pytest.approx((x, y))
    assert (transforms[-1].parent_frame_id, transforms[-1].child_frame_id) == ("world", "agv")
    assert transforms[-1].translation.x == pytest.approx(x)


def test_map_cells_carry_distinct_colours(grid_log):
    (_, _, grid), *_ = read_messages(grid_log[0], [topics.MAP])
    assert grid.column_count == LAYOUT.cols and grid.cell_size.x == LAYOUT.cell_size
    assert [f.name for f in grid.fields] == ["value", "red", "green", "blue", "alpha"]
    cells = np.frombuffer(grid.data, dtype=np.uint8).reshape(LAYOUT.rows, LAYOUT.cols, grid.cell_stride)
    top_row = cells[-1, :, 0].view(np.int8)  # a Grid's first row is at y = 0, so the map's top row comes last
    assert top_row.tolist() == LAYOUT.values()[0].tolist()
    for value, rgba in MAP_RGBA.items():
        assert (cells[np.flipud(LAYOUT.values()) == value][:, 1:] == rgba).all()
    assert len(set(MAP_RGBA.values())) == 3


def test_every_scene_holds_the_whole_world(grid_log):
    updates = [m for _, _, m in read_messages(grid_log[0], [topics.SCENE])]
    assert len(updates) >= 3  # at least one per episode
    for update in updates:
        entities = {e.id: e for e in update.entities}
        assert set(entities) == {"shelves", "goal", "start", "shortest_path", "agv"}
        assert len(entities["shelves"].cubes) == int(LAYOUT.obstacles.sum())
        (path,) = entities["shortest_path"].lines
        assert len(path.points) == shortest_length(LAYOUT.obstacles, LAYOUT.start, LAYOUT.goal) + 1
        assert entities["agv"].frame_locked and entities["agv"].frame_id == "agv"


def test_the_scene_is_resent_within_a_long_episode(tmp_path):
    from agv_mujoco.recording.recorder import SCENE_EVERY_S

    record_run(tmp_path / "long.mcap", episodes=1, max_steps=200)
    times = [t for _, t, _ in read_messages(tmp_path / "long.mcap", [topics.SCENE])]
    gaps = np.diff(times) / 1e9
    assert len(times) >= 4 and gaps.max() <= SCENE_EVERY_S + 0.3


def test_the_driven_path_ends_where_the_agv_is(grid_log):
    path, sent = grid_log
    updates = [m for _, _, m in read_messages(path, [AGV.path])]
    (last,) = updates[-1].entities[0].lines
    x, y = cell_centre(tuple(sent[-1]["cell"]), LAYOUT)
    assert (last.points[-1].x, last.points[-1].y) == pytest.approx((x, y))
    start = cell_centre(LAYOUT.start, LAYOUT)
    assert (last.points[0].x, last.points[0].y) == pytest.approx(start)


def test_physical_channels(physical_log):
    path, sent = physical_log
    wheels = [m for _, _, m in read_messages(path, [AGV.wheels])]
    assert len(wheels) == len(sent) + 2
    assert wheels[-1]["command"] == [1.0, -1.0] and wheels[-1]["velocity"] == [0.9, -0.8]


def test_metadata_and_mjcf_attachment(physical_log):
    with physical_log[0].open("rb") as f:
        reader = make_reader(f)
        metadata = {m.name: m.metadata for m in reader.iter_metadata()}
        attachments = list(reader.iter_attachments())
    assert metadata["run"]["command"] == "test" and json.loads(metadata["seeds"]["run"]) == 0
    assert metadata["versions"]["foxglove-sdk"] and json.loads(metadata["config"]["goal_reward"]) == 50.0
    assert [a.media_type for a in attachments] == ["application/xml"]  # same MJCF both episodes: attached once
    assert attachments[0].data.startswith(b"<mujoco")


def test_protobuf_decoder_reads_schema_records(grid_log):
    messages, _ = stock_messages(grid_log[0])
    schema, _, message = next((s, c, m) for s, c, m in messages if c.topic == AGV.tf)
    assert protobuf_decoder(schema)(message.data).child_frame_id == "agv"


@pytest.mark.parametrize("agv", [topics.ROOT, topics.AgvNamespace(world="mujoco")], ids=["root", "mujoco"])
def test_reused_pose_messages_encode_as_foxglove_sdk_messages(agv):
    """The pose pair written at every sample comes from reused official protobuf messages: each encoding must equal
    foxglove-sdk's own message for the same values, zeros (omitted in proto3) and a whole second included."""
    from foxglove.messages import FrameTransform, Pose, PoseInFrame, Quaternion, Timestamp, Vector3

    poses = scene.PoseMessages(agv)
    for x, y, yaw, ns in ((1.25, 2.5, 0.3, START_NS + 123_456_789), (0.0, -3.0, 0.0, START_NS),
                          (7.5, 0.0, -np.pi, 2 * START_NS + 1), (0.1, 0.2, np.pi / 2, 999)):
        stamp = Timestamp(ns // 1_000_000_000, ns % 1_000_000_000)
        position = Vector3(x=x, y=y, z=0.0)
        rotation = Quaternion(x=0.0, y=0.0, z=float(np.sin(yaw / 2)), w=float(np.cos(yaw / 2)))
        transform = FrameTransform(timestamp=stamp, parent_frame_id=topics.WORLD_FRAME, child_frame_id=agv.frame,
                                   translation=position, rotation=rotation)
        pose = PoseInFrame(timestamp=stamp, frame_id=topics.WORLD_FRAME,
                           pose=Pose(position=position, orientation=rotation))
        assert poses.encode(x, y, yaw, ns) == (transform.encode(), pose.encode())
