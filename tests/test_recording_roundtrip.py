"""Every channel round-trips through the stock `mcap` reader with Foxglove's exact schema names."""

from __future__ import annotations

import json
import math

import pytest
from mcap.reader import make_reader
from recording_helpers import START_NS, record_run

from agv_mujoco.maps import resolve
from agv_mujoco.recording import read_messages, topics
from agv_mujoco.recording.reader import protobuf_decoder
from agv_mujoco.recording.scene import cell_centre

LAYOUT = resolve("paper-10").layouts[0]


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
    for path, expected in ((grid_log[0], {topics.MAP, topics.SCENE, topics.TF, topics.POSE, topics.STEP,
                                          topics.EPISODE}),
                           (physical_log[0], {topics.MAP, topics.SCENE, topics.TF, topics.POSE, topics.RANGEFINDERS,
                                              topics.WHEELS, topics.STEP, topics.EPISODE, topics.CAMERA})):
        messages, summary = stock_messages(path)
        seen = {c.topic: s.name for s, c, _ in messages}
        assert set(seen) == expected
        for topic, schema in seen.items():
            assert schema == topics.FOXGLOVE_SCHEMAS.get(topic, topics.JSON_SCHEMAS.get(topic, ("",))[0])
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
    poses = [m for _, _, m in read_messages(path, [topics.POSE])]
    transforms = [m for _, _, m in read_messages(path, [topics.TF])]
    assert len(poses) == len(transforms) == len(sent) + 3  # one initial pose per episode
    x, y = cell_centre(tuple(sent[-1]["cell"]), LAYOUT)
    assert (poses[-1].pose.position.x, poses[-1].pose.position.y) == pytest.approx((x, y))
    assert (transforms[-1].parent_frame_id, transforms[-1].child_frame_id) == ("world", "agv")
    assert transforms[-1].translation.x == pytest.approx(x)


def test_map_grid_and_shelf_cubes(grid_log):
    (_, _, grid), = read_messages(grid_log[0], [topics.MAP])
    assert grid.column_count == LAYOUT.cols and grid.cell_size.x == LAYOUT.cell_size
    rows = [grid.data[i * grid.row_stride:(i + 1) * grid.row_stride] for i in range(LAYOUT.rows)]
    top_row = [v - 256 if v > 127 else v for v in rows[-1]]  # int8 cells; a Grid's first row is at y = 0
    assert top_row == LAYOUT.values()[0].tolist()
    (_, _, update), = read_messages(grid_log[0], [topics.SCENE])
    shelves = next(e for e in update.entities if e.id == "shelves")
    assert len(shelves.cubes) == int(LAYOUT.obstacles.sum())


def test_physical_channels(physical_log):
    path, sent = physical_log
    scans = [m for _, _, m in read_messages(path, [topics.RANGEFINDERS])]
    wheels = [m for _, _, m in read_messages(path, [topics.WHEELS])]
    assert len(scans) == len(wheels) == len(sent) + 2
    assert list(scans[-1].ranges[:1]) == [0.5] and math.isinf(scans[-1].ranges[1])
    assert scans[-1].frame_id == "agv" and scans[-1].end_angle == pytest.approx(3 * math.pi / 2)
    assert wheels[-1]["command"] == [1.0, -1.0] and wheels[-1]["velocity"] == [0.9, -0.8]
    frames = [m for _, _, m in read_messages(path, [topics.CAMERA])]
    assert len(frames) == len(sent) and frames[0].format == "jpeg" and frames[0].data[:2] == b"\xff\xd8"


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
    schema, _, message = next((s, c, m) for s, c, m in messages if c.topic == topics.TF)
    assert protobuf_decoder(schema)(message.data).child_frame_id == "agv"


def test_the_mujoco_world_records_its_physical_channels(tmp_path):
    pytest.importorskip("agv_mujoco.worlds.mujoco")
    from agv_mujoco.env import AGVEnv
    from agv_mujoco.mdp import MDPConfig
    from agv_mujoco.recording import RecordingWrapper

    env = RecordingWrapper(AGVEnv("paper-10", world="mujoco", mdp_config=MDPConfig(max_steps=3)), tmp_path / "m.mcap")
    for seed in range(2):
        env.reset(seed=seed)
        while not any(env.step(3)[2:4]):
            pass
    env.close()
    scans = [m for _, _, m in read_messages(tmp_path / "m.mcap", [topics.RANGEFINDERS])]
    wheels = [m for _, _, m in read_messages(tmp_path / "m.mcap", [topics.WHEELS])]
    assert len(scans) == len(wheels) > 8 and len(scans[0].ranges) == 4  # sampled during moves, not only after
    sim = [w["sim_time"] for w in wheels]
    restart = sim.index(0.0, 1)
    assert sim[0] == 0.0 and max(sim[:restart]) > 1.0  # simulated time restarts each episode ...
    times = [t for _, t, _ in read_messages(tmp_path / "m.mcap")]
    assert times == sorted(times)  # ... the log time does not
    with (tmp_path / "m.mcap").open("rb") as f:
        (attachment,) = make_reader(f).iter_attachments()
    assert attachment.data.lstrip().startswith(b"<mujoco")


def test_a_render_records_its_video_frames(tmp_path):
    pytest.importorskip("agv_mujoco.worlds.mujoco")
    from agv_mujoco.recording import open_recorder
    from agv_mujoco.rendering import render_episode

    recorder = open_recorder(tmp_path / "r.mcap", command="test")
    video = render_episode("optimal", LAYOUT, tmp_path / "r.mp4", fps=4, observers=[recorder], width=64, height=48,
                           max_steps=2, progress=False)
    recorder.close()
    frames = [(t, m) for _, t, m in read_messages(tmp_path / "r.mcap", [topics.CAMERA])]
    assert 0 < len(frames) <= video.frames and all(m.format == "jpeg" for _, m in frames)
    steps = [t for _, t, _ in read_messages(tmp_path / "r.mcap", [topics.STEP])]
    assert frames[0][0] <= steps[0] <= frames[-1][0]  # frames sit on the same clock as the steps


def test_a_new_task_on_the_same_map_republishes_only_the_pads(tmp_path):
    from agv_mujoco.env import AGVEnv
    from agv_mujoco.recording import RecordingWrapper

    env = RecordingWrapper(AGVEnv("paper-10", task="random"), tmp_path / "t.mcap")
    for seed in range(3):
        env.reset(seed=seed)
        env.step(0)
    env.close()
    updates = [m for _, _, m in read_messages(tmp_path / "t.mcap", [topics.SCENE])]
    assert [sorted(e.id for e in u.entities) for u in updates] == [
        ["agv", "goal", "shelves", "start"], ["goal", "start"], ["goal", "start"]]
