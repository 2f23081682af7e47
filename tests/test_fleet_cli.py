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
    (["--agvs", "0"], "--agvs must be at least 1"),
    (["--steps", "0"], "--steps must be at least 1"),
    (["--agvs", "5000"], "do not fit"),
    (["--policy", "missing.pt"], "no such policy file"),
    (["--map", "no-such-map"], "not a shipped map"),
    (["--planner", "astar"], "invalid choice"),
    (["--planner", "pibt", "--policy", str(POLICY)], "not allowed with"),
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
    assert "overwrite an input" in capsys.readouterr().err
    assert map_file.read_text() == "S....\n.....\n....G\n"
