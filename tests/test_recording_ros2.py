"""The ROS 2 profile read back by rosbags, as a ROS 2 user's tools read it: every message deserialises, every
channel offers QoS, the tf tree map -> odom -> base_link resolves at every message time, /map is the imported grid,
and `agv inspect` reads it."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import yaml
from cli_helpers import agv, one_line
from recording_helpers import START_NS, record_run
from rosbags.rosbag2 import Reader

from agv_mujoco.maps.formats import read_map, write_map
from agv_mujoco.maps.generators import warehouse_layout
from agv_mujoco.recording.inspection import check
from agv_mujoco.recording.ros2_log import typestore


def read_bag(path):
    """(connections, [(topic, msgtype, log time, message)]) with every message deserialised by rosbags."""
    store = typestore()
    with Reader(path) as reader:
        connections = list(reader.connections)
        messages = [(c.topic, c.msgtype, t, store.deserialize_cdr(raw, c.msgtype))
                    for c, t, raw in reader.messages()]
    return connections, messages


@pytest.fixture(scope="module", params=["grid", "physical"])
def ros2_log(request, tmp_path_factory):
    path = tmp_path_factory.mktemp(request.param) / "run.mcap"
    sent = record_run(path, physical=request.param == "physical", episodes=2, profile="ros2")
    return path, sent, read_bag(path)


def test_every_message_deserialises_and_every_channel_offers_qos(ros2_log) -> None:
    path, sent, (connections, messages) = ros2_log
    assert sum(c.msgcount for c in connections) == len(messages) > 0
    for connection in connections:
        assert connection.ext.serialization_format == "cdr" and connection.ext.offered_qos_profiles
    durability = {c.topic: c.ext.offered_qos_profiles[0].durability.name for c in connections}
    assert durability["/map"] == durability["/tf_static"] == "TRANSIENT_LOCAL"
    assert durability["/tf"] == "VOLATILE"
    topics = {c.topic: c.msgtype for c in connections}
    assert topics["/map"] == "nav_msgs/msg/OccupancyGrid" and topics["/odom"] == "nav_msgs/msg/Odometry"
    assert topics["/clock"] == "rosgraph_msgs/msg/Clock" and topics["/markers"] == "visualization_msgs/msg/MarkerArray"
    assert topics["/plan"] == "nav_msgs/msg/Path" and topics["/rl/step"] == "std_msgs/msg/String"
    steps = [json.loads(m.data) for topic, _, _, m in messages if topic == "/rl/step"]
    assert [(s["episode"], s["step"], s["action"]) for s in steps] == [
        (s["episode"], s["step"], s["action"]) for s in sent]


def test_qos_metadata_parses_back_as_yaml_with_what_a_player_needs(ros2_log) -> None:
    from mcap.reader import make_reader

    path = ros2_log[0]
    with path.open("rb") as f:
        reader = make_reader(f)
        header, summary = reader.get_header(), reader.get_summary()
        metadata = {m.name: m.metadata for m in reader.iter_metadata()}
    assert header.profile == "ros2"
    for channel in summary.channels.values():
        profiles = yaml.safe_load(channel.metadata["offered_qos_profiles"])
        assert isinstance(profiles, list) and profiles[0]["history"] == 1 and profiles[0]["depth"] >= 1
        assert summary.schemas[channel.schema_id].encoding == "ros2msg" and channel.message_encoding == "cdr"
    bag = yaml.safe_load(metadata["rosbag2"]["serialized_metadata"])["rosbag2_bagfile_information"]
    assert bag["version"] == 8 and bag["storage_identifier"] == "mcap"


def test_times_are_monotonic_per_channel_and_start_at_the_first_record(ros2_log) -> None:
    _, _, (_, messages) = ros2_log
    by_topic: dict[str, list[int]] = {}
    for topic, _, t, _ in messages:
        by_topic.setdefault(topic, []).append(t)
    for topic, times in by_topic.items():
        assert times == sorted(times), topic
    assert min(t for _, _, t, _ in messages) == START_NS


def _resolve(edges: dict[str, tuple[str, tuple[float, float, float]]], frame: str) -> list[str]:
    chain = [frame]
    while chain[-1] in edges and len(chain) < 10:
        chain.append(edges[chain[-1]][0])
    return chain


def test_the_tf_chain_map_odom_base_link_resolves_at_every_message_time(ros2_log) -> None:
    _, _, (_, messages) = ros2_log
    edges: dict[str, tuple[str, tuple[float, float, float]]] = {}
    for topic, _, t, message in messages:
        if topic in ("/tf", "/tf_static"):
            for stamped in message.transforms:
                tr = stamped.transform.translation
                edges[stamped.child_frame_id] = (stamped.header.frame_id, (tr.x, tr.y, tr.z))
        if "base_link" not in edges:
            continue
        assert _resolve(edges, "base_link") == ["base_link", "odom", "map"], t
        frame = getattr(getattr(message, "header", None), "frame_id", "")
        if frame:
            assert _resolve(edges, frame)[-1] == "map", (topic, frame)
        if topic == "/ground_truth":  # no odometry here: odom -> base_link is the true pose
            truth = message.pose.pose.position
            assert edges["base_link"][1][:2] == pytest.approx((truth.x, truth.y))


def test_map_in_the_log_equals_the_imported_nav2_grid(tmp_path) -> None:
    write_map(warehouse_layout(14, 18, seed=2).with_cell_size(0.5), tmp_path / "site.yaml")
    imported = read_map(tmp_path / "site.yaml")
    record_run(tmp_path / "run.mcap", episodes=1, map=str(tmp_path / "site.yaml"), max_steps=5, profile="ros2")
    _, messages = read_bag(tmp_path / "run.mcap")
    grid = next(m for topic, _, _, m in messages if topic == "/map")
    assert (grid.info.width, grid.info.height, grid.info.resolution) == (18, 14, 0.5)
    cells = np.flipud(np.asarray(grid.data).reshape(14, 18))  # OccupancyGrid rows run bottom up
    assert int(((cells == 100) != imported.obstacles).sum()) == 0 and set(np.unique(cells)) <= {0, 100}


def test_agv_inspect_summarises_and_checks_a_ros2_log(ros2_log, capsys, tmp_path) -> None:
    path = ros2_log[0]
    assert check(path).problems == []
    code, text, _ = agv(capsys, "inspect", str(path))
    assert code == 0 and "profile ros2" in text and "episodes: 2" in text and "nav_msgs/msg/OccupancyGrid" in text
    code, text, _ = agv(capsys, "inspect", str(path), "--check")
    assert code == 0
    code, text, _ = agv(capsys, "inspect", str(path), "--layout", str(tmp_path / "layout.json"))
    layout = json.loads((tmp_path / "layout.json").read_text())
    three_d = layout["content"]["items"][0]["content"]["config"]
    assert code == 0 and three_d["fixedFrame"] == "map" and "/map" in three_d["topics"]
    code, text, _ = agv(capsys, "inspect", str(path), "--echo", "--topics", "/odom")
    first = json.loads(text.splitlines()[0])
    assert first["message"]["child_frame_id"] == "base_link"
    code, text, _ = agv(capsys, "inspect", str(path), "--csv", str(tmp_path / "steps.csv"))
    assert code == 0 and len((tmp_path / "steps.csv").read_text().splitlines()) == len(ros2_log[1]) + 1


def test_check_finds_a_channel_without_qos(tmp_path) -> None:
    from mcap.writer import Writer

    from agv_mujoco.recording.ros2_log import typestore

    store = typestore()
    msgdef, _ = store.generate_msgdef("std_msgs/msg/String", ros_version=2)
    with (tmp_path / "bad.mcap").open("wb") as f:
        writer = Writer(f)
        writer.start(profile="ros2")
        schema = writer.register_schema("std_msgs/msg/String", "ros2msg", msgdef.encode())
        channel = writer.register_channel("/chatter", "cdr", schema, {})
        data = store.serialize_cdr(store.types["std_msgs/msg/String"](data="hi"), "std_msgs/msg/String")
        writer.add_message(channel, log_time=1, data=bytes(data), publish_time=1)
        writer.add_message(channel, log_time=2, data=b"\x00\x01\x00\x00\xff", publish_time=2)
        writer.finish()
    problems = check(tmp_path / "bad.mcap").problems
    assert any("no offered_qos_profiles" in p for p in problems)
    assert any("does not deserialise" in p for p in problems)


def test_messages_reused_at_every_sample_serialise_to_rosbags_own_bytes() -> None:
    """The pose and range messages are rosbags' bytes re-packed with each sample's numbers: every sample's bytes are
    what rosbags' `serialize_cdr` makes of the same message built afresh, for measured and unmeasured twists; so are
    a step's rangefinder scans, packed together (a miss as +inf), a plan of any length and an RL record's String."""
    from agv_mujoco.recording import ros2_messages as r2
    from agv_mujoco.recording.ros2_log import encoder

    store, m, names = typestore(), r2.Messages(), r2.Ros2Names("agv2")
    frames = ("agv2/range_front", "agv2/range_left")
    poses, scans = r2.PoseMessages(m, names), r2.RangeMessages(m, frames, 3.0)
    rng = np.random.default_rng(0)
    times = [int(t) for t in np.sort(rng.integers(0, 10**12, 6))]
    believed = np.column_stack([rng.normal(size=(6, 2)), rng.uniform(-3, 3, 6)])
    truth = believed + rng.normal(scale=0.05, size=(6, 3))
    commands = rng.normal(size=(6, 2))
    for twist, command in [(rng.normal(size=(6, 2)), commands), (None, None)]:
        kinds = poses.rows(times, believed, truth, None if twist is None else tuple(twist.T),
                           None if command is None else tuple(command.T))
        assert len(kinds) == (4 if command is None else 5) and all(len(kind) == len(times) for kind in kinds)
        for i, ns in enumerate(times):
            x, y, yaw = believed[i]
            measured = None if twist is None else tuple(twist[i])
            built = [(m.tf([m.transform(ns, names.odom_frame, names.base_frame, x, y, 0.0, m.yaw(yaw))]),
                      r2.TF_MESSAGE),
                     (m.odometry(ns, names.odom_frame, names.base_frame, (x, y, yaw), measured), r2.ODOMETRY),
                     (m.odometry(ns, r2.MAP_FRAME, names.base_frame, tuple(truth[i]), None), r2.ODOMETRY),
                     (m.clock(ns), r2.CLOCK_MSG)]
            if command is not None:
                built.append((m.twist(*command[i]), r2.TWIST))
            for k, (message, msgtype) in enumerate(built):
                assert kinds[k][i] == bytes(store.serialize_cdr(message, msgtype)), msgtype
    cuts = scans.cuts
    for ns, readings in [(7, [0.5, -1.0]), (times[0], [float(rng.uniform(0, 3)), 2.5]), (times[1], [-1.0, 0.25])]:
        data = scans.set(ns, readings)
        assert len(data) == cuts[-1] and len(cuts) == len(frames) + 1
        for k, (frame, reading) in enumerate(zip(frames, readings, strict=True)):  # a miss is REP-117's +inf
            fresh = m.laser_scan(ns, frame, 0.0, 0.0, [math.inf if reading < 0 else reading], 3.0)
            assert data[cuts[k]:cuts[k + 1]] == bytes(store.serialize_cdr(fresh, r2.LASER_SCAN))
    with pytest.raises(ValueError, match="3 rangefinder readings for 2"):
        scans.set(7, [1.0, 2.0, 3.0])
    plans = r2.PlanMessages(m)
    for n in (0, 1, 2, 3, 4, 7, 31):  # a goal out of reach has an empty plan
        points = [(float(x), float(y)) for x, y in rng.normal(scale=20.0, size=(n, 2))]
        fresh = m.path(times[n % len(times)], points)
        assert plans.cdr(times[n % len(times)], points) == bytes(store.serialize_cdr(fresh, r2.PATH))
    markers = m.marker_array([m.marker(times[0], "map", "goal", 0, 1, m.pose(1.0, 2.0, 0.0), (1.0, 1.0, 0.1),
                                       (0.1, 0.8, 0.2, 0.6), [(1.0, 2.0, 0.0)] * 3, text="goal")])
    assert encoder(r2.MARKER_ARRAY)(markers) == bytes(store.serialize_cdr(markers, r2.MARKER_ARRAY))


def test_each_tasks_markers_are_rosbags_bytes_of_them_built_afresh(tmp_path) -> None:
    """The world's markers are packed from one template per map: each task's pads and stamps give exactly the bytes
    rosbags makes of the markers built for that task, and a new map makes a new template."""
    from agv_mujoco.maps.specs import resolve
    from agv_mujoco.recording import ros2_messages as r2
    from agv_mujoco.recording import topics
    from agv_mujoco.recording.ros2_sink import AGV_RGBA, Ros2Sink, world_markers
    from agv_mujoco.recording.sink import EpisodeStart

    store, m = typestore(), r2.Messages()
    sink = Ros2Sink(tmp_path / "markers.mcap")
    paper, other = resolve("paper-10").layouts[0], resolve("warehouse-20x30").layouts[0]
    free = [tuple(cell) for cell in np.argwhere(~paper.obstacles)]
    tasks = [paper.with_task(free[0], free[-1]), paper.with_task(free[5], free[9]), other]
    agv = topics.AgvNamespace()
    for episode, (layout, ns) in enumerate(zip(tasks, [START_NS, START_NS + 7_123_456_789, START_NS + 9 * 10**9],
                                               strict=True)):
        sink.begin_episode(ns, EpisodeStart(episode=episode, layout=layout, new_layout=True, agv=agv, agvs=[agv],
                                            pose=(0.0, 0.0, 0.0), telemetry=None, estimate=None, rangefinders=[],
                                            wheels=None))
        fresh = m.marker_array(world_markers(m, layout, ns, [(r2.Ros2Names(""), AGV_RGBA[""])]))
        assert sink._markers_cdr == bytes(store.serialize_cdr(fresh, r2.MARKER_ARRAY)), episode
    sink.close()


@pytest.mark.parametrize(("fields", "refusal"), [
    (("header.frame_id",), "not a fixed-width number"),
    (("header.stamp.nanosec", "header.stamp.sec"), "not in the order rosbags writes them"),
    (("pose.covariance.0",), "not one fixed place"),  # the pose and twist covariances made one array below
    (("header.stamp.seconds",), "no field 'seconds'"),
    (("header.0",), "not an array"),
])
def test_a_packed_message_refuses_a_layout_it_cannot_take_from_rosbags(fields, refusal) -> None:
    from agv_mujoco.recording import ros2_messages as r2
    from agv_mujoco.recording.ros2_log import PackedMessage

    m = r2.Messages()
    odometry = m.odometry(0, "odom", "base_link", (1.0, 2.0, 0.5), (0.1, 0.2))
    odometry.twist.covariance = odometry.pose.covariance
    with pytest.raises(ValueError, match=refusal):
        PackedMessage(odometry, r2.ODOMETRY, fields)


def test_a_disk_that_fails_mid_run_is_one_line_naming_the_ros2_log(tmp_path, capsys, monkeypatch) -> None:
    """The ROS 2 profile writes through the same guarded file as the Foxglove one: the disk fails after 20 kB."""
    import errno

    from test_faults import FailingFile

    from agv_mujoco.core.atomic import GuardedFile
    from agv_mujoco.recording import mcap_file

    monkeypatch.setattr(mcap_file, "open_guarded", lambda path: GuardedFile(FailingFile(errno.ENOSPC, budget=20_000)))
    log, report = tmp_path / "e.mcap", tmp_path / "e.json"
    code, _, err = agv(capsys, "eval", "--policy", "policies/bper-paper10.pt", "--tasks", "50", "--task", "random",
                       "--record", str(log), "--profile", "ros2", "--json", str(report), "--no-progress")
    assert code == 2 and one_line(err) == f"agv eval: cannot write {log}: No space left on device"
    assert not report.exists()


def test_ros2_profile_refuses_the_live_view_in_one_line(capsys, tmp_path) -> None:
    code, _, err = agv(capsys, "eval", "--policy", "baseline:random", "--tasks", "1", "--record",
                       str(tmp_path / "e.mcap"), "--profile", "ros2", "--live", ":0")
    assert code == 2 and "--live streams the Foxglove profile" in one_line(err)
    assert not list(tmp_path.iterdir())


@pytest.mark.mujoco
@pytest.mark.slow
def test_rangefinders_and_wheels_of_a_physical_world_are_ros_messages(tmp_path) -> None:
    """The real MuJoCo world: four one-beam scans from their own frames, cmd_vel from the wheel commands."""
    pytest.importorskip("mujoco")
    from agv_mujoco.envs.agv_env import AGVEnv
    from agv_mujoco.envs.mdp import MDPConfig
    from agv_mujoco.recording import RecordingWrapper, open_recorder

    env = AGVEnv("paper-10", world="mujoco", mdp_config=MDPConfig(max_steps=3))
    recorder = open_recorder(tmp_path / "m.mcap", profile="ros2")
    wrapped = RecordingWrapper(env, recorder)
    wrapped.reset(seed=1)
    for action in (1, 3, 1):
        if wrapped.step(action)[2]:
            break
    wrapped.close()
    recorder.close()
    connections, messages = read_bag(tmp_path / "m.mcap")
    topics = {c.topic for c in connections}
    assert {"/range/front", "/range/left", "/range/back", "/range/right", "/cmd_vel"} <= topics
    static = [m for topic, _, _, m in messages if topic == "/tf_static"][-1]
    children = {s.child_frame_id for s in static.transforms}
    assert {"odom", "range_front", "range_back"} <= children
    scans = [m for topic, _, _, m in messages if topic == "/range/front"]
    assert scans and all(len(s.ranges) == 1 and s.header.frame_id == "range_front" for s in scans)
    assert all(r > 0 or math.isinf(r) for s in scans for r in s.ranges)
    speeds = [m.linear.x for topic, _, _, m in messages if topic == "/cmd_vel"]
    assert max(abs(v) for v in speeds) > 0.1


def test_a_killed_ros2_log_keeps_its_finished_episodes_and_salvages_to_a_bag(tmp_path) -> None:
    """What a SIGKILL leaves (the file as flushed at the last episode end) rewrites into a whole bag."""
    import shutil

    from agv_mujoco.envs.agv_env import AGVEnv
    from agv_mujoco.envs.mdp import MDPConfig
    from agv_mujoco.recording import RecordingWrapper, open_recorder
    from agv_mujoco.recording.salvage import salvage

    recorder = open_recorder(tmp_path / "run.mcap", profile="ros2")
    wrapped = RecordingWrapper(AGVEnv("paper-10", mdp_config=MDPConfig(max_steps=6)), recorder)
    rng = np.random.default_rng(0)
    for episode in range(2):
        wrapped.reset(seed=episode)
        while not any(wrapped.step(int(rng.integers(4)))[2:4]):
            pass
    shutil.copy(tmp_path / "run.mcap", tmp_path / "killed.mcap")  # flushed at each episode end, not yet closed
    recorder.close()
    report = salvage(tmp_path / "killed.mcap", tmp_path / "fixed.mcap")
    assert not report.was_complete and report.episodes == 2
    connections, messages = read_bag(tmp_path / "fixed.mcap")
    assert all(c.ext.offered_qos_profiles for c in connections)
    assert len([1 for topic, *_ in messages if topic == "/rl/episode"]) == 2


@pytest.mark.parametrize("profile", ["foxglove", "ros2"])
def test_people_and_forklifts_are_drawn_in_both_profiles(tmp_path, profile) -> None:
    pytest.importorskip("pyrvo")
    path = tmp_path / "crowd.mcap"
    record_run(path, episodes=1, map="warehouse:12x16+dynamic:people=3,forklifts=1", max_steps=8, profile=profile)
    assert check(path).problems == []
    if profile == "foxglove":
        from agv_mujoco.recording import read_messages

        updates = [m for _, _, m in read_messages(path, ["/obstacles"])]
        entities = {e.id: e for e in updates[-1].entities}
        assert len(updates) >= 8 and sorted(entities) == ["forklift_0", "person_0", "person_1", "person_2"]
        assert len(entities["person_1"].cylinders) == 1 and len(entities["forklift_0"].cubes) == 1
        return
    _, messages = read_bag(path)
    arrays = [m for topic, _, _, m in messages if topic == "/obstacles"]
    spaces = sorted(marker.ns for marker in arrays[-1].markers)
    assert len(arrays) >= 8 and spaces == ["forklift", "person", "person", "person"]
