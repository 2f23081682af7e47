"""Task files carry a benchmark's starts and goal lists to `agv fleet`: the same tasks give the same bytes, a fleet
runs them exactly, and a file that does not fit the map is refused naming the problem."""

from __future__ import annotations

import json

import numpy as np
import pytest

from agv_mujoco.fleet import make_planner, run_grid
from agv_mujoco.fleet.benchmarks.pogema import pogema_tasks
from agv_mujoco.fleet.task_files import TaskFileError, read_task_file, write_task_file
from agv_mujoco.fleet.tasks import GoalSequences
from agv_mujoco.maps.benchmark_maps import wfi_warehouse


def test_a_task_file_round_trips_byte_for_byte_and_runs_the_same_fleet(tmp_path) -> None:
    pmap = wfi_warehouse()
    layout = pmap.layout("wfi_warehouse")
    tasks = pogema_tasks(pmap, 16, 4, 64)
    write_task_file(tmp_path / "a.json", tasks, layout.shape, "wfi_warehouse")
    write_task_file(tmp_path / "b.json", pogema_tasks(pmap, 16, 4, 64), layout.shape, "wfi_warehouse")
    assert (tmp_path / "a.json").read_bytes() == (tmp_path / "b.json").read_bytes()
    again = read_task_file(tmp_path / "a.json", layout.shape)
    assert np.array_equal(again.starts, tasks.starts) and again.sequences == tasks.sequences
    runs = [run_grid(layout, 16, make_planner("pibt"), 64, tasks=t, seed=0).report for t in (tasks, again)]
    assert runs[0]["tasks_completed"] == runs[1]["tasks_completed"] > 0


def test_given_goal_lists_cycle_and_may_repeat_the_agvs_cell() -> None:
    tasks = GoalSequences(np.array([0, 5]), [[3, 3], [7]])
    assert tasks.goals.tolist() == [3, 7]
    assert [tasks.advance(0) for _ in range(3)] == [3, 3, 3] and tasks.advance(1) == 7
    with pytest.raises(ValueError, match="share a start"):
        GoalSequences(np.array([1, 1]), [[2], [3]])


@pytest.mark.parametrize(("edit", "needle"), [
    (lambda d: d.update(shape=[3, 3]), "made for a [3, 3] map"),
    (lambda d: d["starts"].__setitem__(0, [99, 0]), "AGV 0's start [99, 0]"),
    (lambda d: d["goals"].__setitem__(1, []), "at least one goal"),
    (lambda d: d.update(format="other"), "not an agv-fleet-tasks"),
])
def test_a_task_file_that_does_not_fit_is_refused_naming_the_problem(tmp_path, edit, needle) -> None:
    layout = wfi_warehouse().layout()
    write_task_file(tmp_path / "t.json", pogema_tasks(wfi_warehouse(), 4, 0, 16), layout.shape, "wfi_warehouse")
    doc = json.loads((tmp_path / "t.json").read_text())
    edit(doc)
    (tmp_path / "t.json").write_text(json.dumps(doc))
    with pytest.raises(TaskFileError, match=needle.replace("[", r"\[").replace("]", r"\]")):
        read_task_file(tmp_path / "t.json", layout.shape)
