"""`agv fleet`: a report on stdout and in --json, and one-line errors with exit 2 for bad input."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from agv_mujoco.cli import main

POLICY = Path(__file__).resolve().parents[1] / "policies" / "bper-paper10-6d.pt"


def test_fleet_writes_its_report(tmp_path, capsys):
    out = tmp_path / "sub" / "fleet.json"
    assert main(["fleet", "--map", "warehouse:12x14", "--agvs", "6", "--planner", "pibt", "--steps", "150",
                 "--seed", "3", "--json", str(out)]) == 0
    report = json.loads(out.read_text())
    assert report["planner"] == "pibt" and report["agvs"] == 6 and report["steps"] == 150
    assert report["collisions"]["total"] == 0 and report["tasks_completed"] > 0
    assert "tasks completed" in capsys.readouterr().out
    assert [p.name for p in out.parent.iterdir()] == ["fleet.json"]  # no temporary file left behind


def test_fleet_runs_a_policy_on_every_agv(tmp_path):
    out = tmp_path / "learned.json"
    assert main(["fleet", "--map", "warehouse:12x14", "--agvs", "4", "--policy", str(POLICY), "--steps", "50",
                 "--json", str(out)]) == 0
    assert json.loads(out.read_text())["planner"] == "learned"


@pytest.mark.parametrize(("argv", "message"), [
    (["--agvs", "0"], "--agvs: must be at least 1"),
    (["--steps", "0"], "--steps: must be at least 1"),
    (["--agvs", "5000"], "do not fit"),
    (["--policy", "missing.pt"], "--policy missing.pt: no such file"),
    (["--map", "no-such-map"], "not a shipped map"),
    (["--planner", "astar"], "invalid choice"),
    (["--planner", "pibt", "--policy", str(POLICY)], "not allowed with"),
    (["--physics", "odometry=true"], "--physics needs --world mujoco"),
    (["--set", "physics.odometry=true"], "--set physics.KEY needs --world mujoco"),
    (["--world", "mujoco", "--set", "physics.odometri=true"], "did you mean physics.odometry?"),
    (["--world", "mujoco", "--physics", "actuator_latency=-1"], "actuator_latency"),
])
def test_bad_input_is_one_line_and_exit_2(argv, message, capsys):
    with pytest.raises(SystemExit) as exc:
        raise SystemExit(main(["fleet", "--steps", "5", *argv]))
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip()
    assert message in err and "\n" not in err and "Traceback" not in err


def test_json_never_overwrites_an_input(tmp_path, capsys):
    map_file = tmp_path / "m.txt"
    map_file.write_text("S....\n.....\n....G\n")
    assert main(["fleet", "--map", str(map_file), "--agvs", "2", "--steps", "5", "--json", str(map_file)]) == 2
    assert "is also the --map input" in capsys.readouterr().err
    assert map_file.read_text() == "S....\n.....\n....G\n"


def test_fleet_in_mujoco_records_every_agv(tmp_path):
    from agv_mujoco.recording.reader import read_messages

    log, out = tmp_path / "fleet.mcap", tmp_path / "fleet.json"
    assert main(["fleet", "--map", "warehouse:8x10:2x3", "--agvs", "3", "--planner", "prioritised", "--steps", "8",
                 "--world", "mujoco", "--seed", "1", "--record", str(log), "--json", str(out),
                 "--set", "physics.actuator_latency=0.06", "physics.odometry=true",
                 "--set", "physics.floor_codes=true"]) == 0
    physical = json.loads(out.read_text())["mujoco"]
    assert physical["finished"] and physical["agv_agv_contacts"] == 0 and physical["visit_order_kept"]
    assert physical["disturbances"]["actuator_latency"] == 0.06 and physical["disturbances"]["floor_codes"]
    assert physical["floor_code_fixes"] > 0
    frames, entities = set(), set()
    for topic, _, message in read_messages(log):
        if topic == "/tf":
            frames.add(message.child_frame_id)
        elif topic == "/scene":
            entities |= {entity.id for entity in message.entities}
    assert frames == {"agv0", "agv1", "agv2"}
    assert {"shelves", "agv0", "agv1", "agv2"} <= entities
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []


def test_record_and_video_need_the_physical_world(tmp_path, capsys):
    assert main(["fleet", "--steps", "5", "--video", str(tmp_path / "v.mp4")]) == 2
    assert "--video needs --world mujoco" in capsys.readouterr().err


def test_planner_choices_come_from_the_registry_in_either_spelling(tmp_path, capsys, monkeypatch):
    from agv_mujoco.fleet import planners

    monkeypatch.setitem(planners.PLANNERS, "pibt-copy", None)  # removed again after the test
    planners.register_planner("pibt-copy", planners.PIBTPlanner)
    for name, reported in (("prioritized", "prioritised"), ("pibt-copy", "pibt")):
        out = tmp_path / f"{name}.json"
        assert main(["fleet", "--map", "warehouse:12x14", "--agvs", "4", "--planner", name, "--steps", "20",
                     "--json", str(out)]) == 0
        assert json.loads(out.read_text())["planner"] == reported
    with pytest.raises(SystemExit):
        main(["fleet", "--help"])
    shown = " ".join(capsys.readouterr().out.split())
    assert "{prioritised,pibt,inheritance,random,windowed-lns,windowed-lns-deep,one-way-pibt,pibt-copy}" in shown
    assert "prioritized for prioritised" in shown
