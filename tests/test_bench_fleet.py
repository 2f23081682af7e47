"""`agv bench fleet`: a suite's seeds reproduce its runs and task files byte for byte, the windowed planner keeps
the conflict rules, and bad input is one line and exit 2."""

from __future__ import annotations

import pytest
from cli_helpers import agv as run

from agv_mujoco.fleet import make_planner, run_grid
from agv_mujoco.fleet.benchmarks.lorr import lorr_tasks
from agv_mujoco.fleet.benchmarks.suites import SUITES, jobs, run_jobs, write_results
from agv_mujoco.maps.benchmark_maps import movingai_warehouse


@pytest.mark.slow
def test_a_suites_seeds_reproduce_its_runs_and_task_files_byte_for_byte(tmp_path) -> None:
    suite = SUITES["pogema-warehouse"]
    for name in ("a", "b"):
        rows = run_jobs(jobs(suite, ["windowed-lns", "pibt"], [32], range(2), steps=40))
        write_results(tmp_path / name, suite, rows, "test")
        assert all(r["collisions"] == 0 for r in rows)
    assert (tmp_path / "a" / "runs.csv").read_bytes() == (tmp_path / "b" / "runs.csv").read_bytes()
    report = (tmp_path / "a" / "report.md").read_text()
    assert "published: RHCR | 1.225" in report and "raw_data_LMAPF/03-warehouse/RHCR.json" in report
    assert (tmp_path / "a" / "throughput.png").read_bytes()[:4] == b"\x89PNG"


def test_task_files_of_a_suite_are_the_same_bytes_every_time(tmp_path, capsys) -> None:
    for name in ("a", "b"):
        code, _, _ = run(capsys, "bench", "fleet", "--suite", "pogema-warehouse", "--agents", "8,16", "--seeds",
                         "2", "--write-tasks", str(tmp_path / name))
        assert code == 0
    files = sorted(p.name for p in (tmp_path / "a").iterdir())
    assert len(files) == 4
    assert all((tmp_path / "a" / f).read_bytes() == (tmp_path / "b" / f).read_bytes() for f in files)


@pytest.mark.parametrize("rotations", [False, True])
def test_windowed_lns_is_conflict_free_under_both_rules_on_lorr_tasks(rotations) -> None:
    layout = movingai_warehouse(2, 3, 4, 2, 1)
    tasks = lorr_tasks(layout, 20, 3, 60)
    report = run_grid(layout, 20, make_planner("windowed-lns"), 60, seed=3, tasks=tasks,
                      allow_rotations=rotations).report
    pibt = run_grid(layout, 20, make_planner("pibt"), 60, seed=3, tasks=lorr_tasks(layout, 20, 3, 60),
                    allow_rotations=rotations).report
    assert report["collisions"]["total"] == 0 and report["tasks_completed"] >= pibt["tasks_completed"] > 0
    assert report["lns"]["repairs_kept"] > 0


@pytest.mark.parametrize(("argv", "needle"), [
    (["--suite", "pogema-warehouse", "--agents", "500", "--no-replay"], "at most 192"),
    (["--suite", "pogema-warehouse", "--planner", "nope"], "unknown planner"),
    (["--suite", "pogema-warehouse", "--agents", "x"], "comma-separated"),
    (["--suite", "movingai-warehouse", "--map", "wfi_warehouse"], "--map takes a MovingAI warehouse"),
    (["--suite", "pogema-warehouse", "--pogema-python", "/nowhere/python"], "no such interpreter"),
    (["--suite", "pogema-warehouse", "--no-replay", "--ray", "127.0.0.1:1"], "no Ray cluster answers"),
])
def test_bad_input_is_one_line_and_exit_2(capsys, argv, needle) -> None:
    code, _, err = run(capsys, "bench", "fleet", *argv)
    assert code == 2 and needle in err and len(err.strip().splitlines()) == 1


def test_agv_fleet_runs_a_benchmarks_task_file_as_the_suite_does(tmp_path, capsys) -> None:
    code, _, _ = run(capsys, "bench", "fleet", "--suite", "pogema-warehouse", "--agents", "12", "--seeds", "1",
                     "--steps", "30", "--write-tasks", str(tmp_path))
    assert code == 0
    [task_file] = tmp_path.iterdir()
    code, _, _ = run(capsys, "fleet", "--map", "wfi_warehouse", "--task-file", str(task_file), "--planner", "pibt",
                     "--steps", "30", "--rotations", "--json", str(tmp_path / "r.json"))
    suite_row = run_jobs(jobs(SUITES["pogema-warehouse"], ["pibt"], [12], [0], steps=30))[0]
    import json

    assert code == 0 and json.loads((tmp_path / "r.json").read_text())["tasks_completed"] == suite_row["goals"]
    code, _, err = run(capsys, "fleet", "--map", "paper-10", "--task-file", str(task_file))
    assert code == 2 and "made for a [33, 46] map" in err


def test_pogema_runs_are_replayed_chunk_by_chunk_each_row_with_its_own_count(monkeypatch) -> None:
    """The logs waiting for POGEMA's replay stay bounded: a worker gets at most `REPLAY_CHUNK` runs, and each row
    gets the count of its own log back (a stand-in worker answers with the seed and agent count it was sent)."""
    from agv_mujoco.fleet.benchmarks import suites
    from agv_mujoco.fleet.benchmarks.pogema import Replay

    calls: list[int] = []

    def worker(specs, python):
        calls.append(len(specs))
        return [Replay(0.0, 1000 * spec["agents"] + spec["seed"], True, None) for spec in specs]

    monkeypatch.setattr(suites, "replay", worker)
    monkeypatch.setattr(suites, "REPLAY_CHUNK", 2)
    todo = jobs(SUITES["pogema-warehouse"], ["pibt"], [4, 8], range(3), steps=5)
    rows = run_jobs(todo, pogema_python="unused")
    assert calls == [2, 2, 2]
    assert [r["pogema_goals"] for r in rows] == [1000 * r["agents"] + r["seed"] for r in rows]
    assert all("replay" not in r for r in rows)
