"""Sim-to-grid transfer with the shipped paper-10 policy: the physical AGV does what the grid policy decided, and a
deliberately perturbed sensor is reported as a sensing mismatch at the step it first shows."""

import json
from pathlib import Path

import pytest

from agv_mujoco.agents import load_policy
from agv_mujoco.cli import main
from agv_mujoco.recording.inspection import tally
from agv_mujoco.runs.transfer import Acting, compare_task, compare_tasks, make_tasks, run_episode, transfer
from agv_mujoco.worlds.mujoco import MujocoWorld

pytestmark = pytest.mark.mujoco

SHIPPED = Path(__file__).parents[1] / "policies" / "bper-paper10.pt"
CAP = 60
"""Episode cap for these tests: a greedy episode that loops would otherwise drive the full 300 moves (~6 s)."""
CAPPED = Acting(max_steps=CAP)


@pytest.fixture(scope="module")
def policy():
    if not SHIPPED.exists():
        pytest.skip(f"{SHIPPED} is not shipped yet")
    return load_policy(SHIPPED)


def without_wall_times(record: dict) -> dict:
    return {**record, "mujoco": {k: v for k, v in record["mujoco"].items() if not k.startswith("wall")}}


def test_tasks_depend_on_seed_and_index_only():
    few, more = make_tasks("random:10x10", 3, seed=5), make_tasks("random:10x10", 6, seed=5)
    assert [(t.layout, t.seed) for t in few] == [(t.layout, t.seed) for t in more[:3]]
    assert len({(t.layout.start, t.layout.goal) for t in make_tasks("paper-10", 20, seed=0)}) > 10
    fixed = make_tasks("paper-10", 2, seed=0, task="fixed")
    assert fixed[0].layout.start == fixed[1].layout.start and fixed[0].seed != fixed[1].seed


def test_twenty_tasks_take_identical_paths_in_both_worlds(policy):
    report = transfer(policy, "paper-10", tasks=20, seed=0, workers=2, max_steps=CAP)
    s = report["summary"]
    assert s["tasks"] == 20
    assert s["identical_paths"] == 1.0, [e["divergence"] for e in report["episodes"] if e["divergence"]]
    assert s["success_grid"] == s["success_mujoco"] and s["success_grid"] > 0
    assert s["contacts"] == 0 and s["timeouts"] == 0 and s["divergent"] == 0
    assert 0 < s["pose_error_max_m"] < 0.05 and s["sim_time_per_move_s"] > 0
    for episode in report["episodes"]:
        assert episode["grid"]["path"] == episode["mujoco"]["path"]
        assert episode["grid"]["steps"] == episode["mujoco"]["steps"]


def test_processes_give_the_records_of_one_by_one(policy):
    tasks = make_tasks("random:10x10", 4, seed=3)
    alone = [without_wall_times(r) for r in compare_tasks(policy, tasks, CAPPED)]
    pooled = [without_wall_times(r) for r in compare_tasks(policy, tasks, CAPPED, workers=2)]
    assert alone == pooled


def _fault_site(policy, tasks):
    """A task, a step k >= 3 at which the grid AGV first stands on some cell, and a free neighbour there to hide."""
    for task in tasks:
        steps = run_episode(policy, task, "grid", CAPPED).steps
        for k in range(3, len(steps) + 1):
            record = steps[k - 1]
            first_visit = all(s.cell_before != record.cell_before for s in steps[:k - 1])
            free = [a for a in range(4) if record.obs[2 + a] == 0]
            if first_visit and free:
                return task, k, record.cell_before, free[0]
    raise AssertionError("no task with a free neighbour on a new cell after step 3")


def test_a_perturbed_sensor_is_named_a_sensing_mismatch_at_its_step(policy, monkeypatch):
    task, k, cell, action = _fault_site(policy, make_tasks("paper-10", 10, seed=1))
    honest = MujocoWorld.sense

    def phantom_shelf(self):
        """The rangefinder towards `action` sees a shelf that is not there, only on `cell`."""
        sensed = list(honest(self))
        if self.cell == cell:
            sensed[action] = -1
        return tuple(sensed)

    monkeypatch.setattr(MujocoWorld, "sense", phantom_shelf)
    d = compare_task(policy, task, CAPPED)["divergence"]
    assert d is not None
    assert (d["step"], d["cause"], d["cause_step"]) == (k, "sensing", k)
    assert d["grid"]["cell"] == d["mujoco"]["cell"] == list(cell)
    assert d["grid"]["sensed"][action] == 0 and d["mujoco"]["sensed"][action] == -1


def test_rangefinder_noise_shows_as_sensing_mismatches(policy):
    report = transfer(policy, "paper-10", tasks=3, seed=0, physics={"rangefinder_noise": 0.5}, max_steps=CAP)
    assert report["summary"]["causes"]["sensing"] >= 1
    assert report["settings"]["physics"] == {"rangefinder_noise": 0.5}


def test_cli_writes_the_report_and_records_both_worlds(policy, tmp_path, capsys):
    out, log = tmp_path / "t.json", tmp_path / "t.mcap"
    code = main(["transfer", "--policy", str(SHIPPED), "--tasks", "2", "--max-steps", str(CAP), "--json", str(out),
                 "--record", str(log), "--no-progress"])
    assert code == 0
    printed = capsys.readouterr().out
    assert "success       grid" in printed and "localisation grid: exact cell, mujoco: truth" in printed
    report = json.loads(out.read_text())
    assert report["summary"]["tasks"] == 2 and len(report["episodes"]) == 2
    assert report["settings"]["policy"] == str(SHIPPED) and report["settings"]["max_steps"] == CAP
    episodes = sorted(tally(log).episodes, key=lambda e: e["episode"])
    assert [(e["episode"], e["extra"]["world"], e["extra"]["task"]) for e in episodes] == [
        (0, "grid", 0), (1, "mujoco", 0), (2, "grid", 1), (3, "mujoco", 1)]


def test_a_baseline_runs_in_both_worlds_beside_the_policies(tmp_path, capsys):
    """`--policy baseline:NAME` sets a planner that is no network on the same tasks: the oracle, which knows every
    body's future, drives the same cells in both worlds and never meets a person on the grid."""
    out = tmp_path / "oracle.json"
    assert main(["transfer", "--policy", "baseline:oracle", "--map", "warehouse:20x30", "--dynamic",
                 "people=4,forklifts=1", "--tasks", "2", "--seed", "29", "--json", str(out), "--no-progress"]) == 0
    report = json.loads(out.read_text())
    assert report["settings"]["policy"] == "baseline:oracle" and report["settings"]["trained_world"] is None
    assert report["summary"]["tasks"] == 2
    assert all(e["identical_path"] and e["grid"]["success"] for e in report["episodes"])
    assert all(e["grid"]["dynamic"]["agv_contacts"] == 0 for e in report["episodes"])


@pytest.mark.parametrize("argv, message", [
    (["--physics", "no_such=1"], "--physics: unknown option no_such"),
    (["--physics", "floor_friction=-1"], "--physics floor_friction=-1: input should be greater than 0"),
    (["--record", "x.mcap", "--workers", "2"], "needs --workers 1"),
])
def test_cli_user_errors_are_one_line(argv, message, capsys):
    assert main(["transfer", "--policy", str(SHIPPED), *argv]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1


def test_a_policy_trained_in_the_physical_world_is_evaluated_on_both(tmp_path, capsys):
    """The reverse direction, on a tiny budget: `agv train --world mujoco`, then the same transfer evaluates the
    policy it wrote on the grid as well."""
    run = tmp_path / "run"
    assert main(["train", "--world", "mujoco", "--map", "paper-10", "--episodes", "2", "--set", "mdp.max_steps=15",
                 "--out", str(run), "--no-progress"]) == 0
    report = transfer(load_policy(run / "policy.pt"), "paper-10", tasks=2, max_steps=15)
    assert report["settings"]["trained_world"] == "mujoco"
    assert report["summary"]["tasks"] == 2 and report["summary"]["contacts"] == 0


def test_a_task_that_fails_records_its_error_and_the_others_finish(policy, monkeypatch):
    """Never a lost report: one task's episode raises, its record holds the error, the others run, the summary
    counts it as a failure in both worlds."""
    import agv_mujoco.runs.transfer as transfer_module

    tasks = make_tasks("paper-10", 3, seed=0)
    honest = transfer_module.run_episode

    def broken_second_task(policy, task, world, *args, **kwargs):
        if task.index == 1 and world == "mujoco":
            raise ValueError("operands could not be broadcast together with shapes (0,17) (17,17) (0,17)")
        return honest(policy, task, world, *args, **kwargs)

    monkeypatch.setattr(transfer_module, "run_episode", broken_second_task)
    report = transfer(policy, "paper-10", tasks=3, seed=0, max_steps=CAP)
    failed = [e for e in report["episodes"] if "error" in e]
    assert [e["task"] for e in failed] == [1] and "broadcast" in failed[0]["error"]
    assert failed[0]["layout"] == tasks[1].layout.to_text()
    s = report["summary"]
    assert s["failed_tasks"] == 1 and s["tasks"] == 3
    assert s["identical_paths"] <= 2 / 3 and s["success_grid"] <= 2 / 3
    assert any("FAILED" in line and "broadcast" in line for line in transfer_module.summary_lines(report))


def test_every_planner_gets_one_cap_in_eval_and_transfer(policy):
    """One protocol: a policy trained with a short cap, its baselines and the transfer's grid episodes all run to
    the larger of the policy's cap and the map's default, and the transfer's grid column is `evaluate`'s."""
    from dataclasses import replace

    from agv_mujoco.agents.baseline_registry import make_baseline
    from agv_mujoco.envs.mdp import MDPConfig, default_max_steps
    from agv_mujoco.runs.evaluation import evaluate

    short = replace(policy, mdp={**policy.mdp, "max_steps": 40})
    learned = evaluate(short, "paper-10", tasks=6, seed=3, task="random")
    bug2 = evaluate(make_baseline("bug2", MDPConfig(**short.mdp)), "paper-10", tasks=6, seed=3, task="random")
    assert learned["cap"] == bug2["cap"] == default_max_steps(10, 10)
    assert "the policy's 40 or the map's default" in learned["cap_rule"]
    capped = evaluate(short, "paper-10", tasks=6, seed=3, task="random", max_steps=CAP)
    assert capped["cap_range"] == [CAP, CAP]
    task = make_tasks("paper-10", 1, seed=2)[0]
    trace = run_episode(short, task, "grid")
    alone = evaluate(short, task.layout, tasks=1, seed=task.seed)["episodes"][0]
    assert len(trace.steps) == alone["steps"] and [list(c) for c in trace.path] == alone["path"]
