"""The paper-reproduction sweep (`agv sweep`): --quick end to end through local worker processes,
finished runs skipped on a re-run, interrupted runs resumed, the Ray path's packing, and Ray's absence reported.
The Ray cluster itself: tests/test_ray.py."""

import json
import sys

import pytest
from cli_helpers import agv, one_line

from agv_mujoco.agents.dqn import DQNLearner
from agv_mujoco.cli.sweep_cmd import QUICK
from agv_mujoco.experiments.sweeps import (
    MODES,
    RunSpec,
    _execute_packed,
    execute,
    execute_batch,
    is_done,
    plan,
    run_ray,
)
from agv_mujoco.runs.training import TrainingDiverged


@pytest.mark.slow
def test_quick_sweep_end_to_end_then_skips_finished_runs(tmp_path, capsys):
    argv = ["--quick", "--algos", "bper", "dqn", "--maps", "paper-10", "--workers", "2",
            "--out", str(tmp_path / "runs"), "--docs", str(tmp_path / "docs"), "--no-progress"]
    code, printed, err = agv(capsys, "sweep", *argv)
    assert code == 0 and "4 runs, 0 finished already, 4 to run" in printed, err
    docs = tmp_path / "docs"
    for name in ("fig6_return_paper-10.png", "fig8_path_length_paper-10.png", "fig10_completion_rate.png",
                 "generalisation.png"):
        assert (docs / name).stat().st_size > 10_000, name
    tables = (docs / "tables.md").read_text()
    assert "Table 2" in tables and "24.35" in tables and "Table 4" in tables and "warehouse:20x30" in tables
    assert "agv sweep --algos bper dqn --maps paper-10 --seeds 1 --episodes 5 --tasks 3" in tables  # what made them
    run = tmp_path / "runs" / "paper-10" / "bper" / "seed0"
    report = json.loads((run / "eval-paper-10-softmax.json").read_text())
    assert report["tasks"] == QUICK["tasks"] and "path" not in report["episodes"][0]
    assert (tmp_path / "runs" / "random_10x10" / "dqn" / "seed0" / "eval-warehouse_20x30-greedy.json").exists()

    trained_at = (run / "metrics.csv").stat().st_mtime_ns
    code, printed, _ = agv(capsys, "sweep", *argv, "--no-report")
    assert code == 0 and "4 runs, 4 finished already, 0 to run" in printed
    assert (run / "metrics.csv").stat().st_mtime_ns == trained_at


def test_plan_counts_and_seed_overrides():
    specs = plan(seeds=5, seeds_for={"paper-30": 2, "random:10x10": 3})
    count = {m: sum(s.map == m for s in specs) for m in ("paper-10", "paper-30", "random:10x10")}
    assert count == {"paper-10": 25, "paper-30": 10, "random:10x10": 15}
    with pytest.raises(ValueError, match="unknown algorithms"):
        plan(algos=["a2c"])


def test_a_shorter_run_is_extended_not_retrained(tmp_path):
    short = RunSpec("per", "paper-10", 0, 3, ("paper-10",), 2)
    execute(short, tmp_path)
    before = (tmp_path / short.out / "metrics.csv").read_text().splitlines()
    longer = RunSpec("per", "paper-10", 0, 5, ("paper-10",), 2)
    assert not is_done(longer, tmp_path)
    execute(longer, tmp_path)
    after = (tmp_path / longer.out / "metrics.csv").read_text().splitlines()
    assert len(after) == 1 + 5 and after[:4] == before and is_done(longer, tmp_path)


def test_a_diverged_run_does_not_cost_its_batch_mates_their_evaluations(tmp_path, monkeypatch):
    """Seed 1's loss turns NaN at its first update: the batch's other run still trains, is evaluated and is done;
    the sweep then hears of the divergence."""
    real_update = DQNLearner.update

    def update_that_diverges(learner, batch=None):
        losses = real_update(learner, batch)
        losses[[k for k, m in enumerate(learner.members) if m.seed == 1]] = float("nan")
        return losses

    monkeypatch.setattr(DQNLearner, "update", update_that_diverges)
    specs = [RunSpec("bper", "paper-10", seed, 4, ("paper-10",), 2) for seed in (0, 1)]
    with pytest.raises(TrainingDiverged, match="1 of 2 runs"):
        execute_batch(specs, tmp_path)
    assert is_done(specs[0], tmp_path) and not is_done(specs[1], tmp_path)
    with pytest.raises(TrainingDiverged, match="training diverged: the loss is"):  # a batch of that run alone
        execute_batch(specs[1:], tmp_path / "alone")
    assert not is_done(specs[1], tmp_path / "alone")


def test_packed_execution_returns_every_file(tmp_path):
    """What a Ray task does, without Ray: run in a scratch directory, hand the run's files back."""
    spec = RunSpec("bper", "paper-10", 1, 2, ("paper-10",), 2)
    summary, files = _execute_packed(spec, {})
    assert summary["spec"]["algo"] == "bper"
    assert {"config.json", "metrics.csv", "policy.pt", *(f"eval-paper-10-{m}.json" for m in MODES)} <= set(files)


def test_ray_missing_is_one_line(tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "ray", None)  # what `import ray` meets where the extra is not installed
    from agv_mujoco.experiments.sweeps import RayUnavailable

    with pytest.raises(RayUnavailable, match=r"pip install 'agv-mujoco\[ray\]'") as exc:
        run_ray([], tmp_path, "auto")
    assert "\n" not in str(exc.value)


def test_runs_sharing_a_network_shape_batch_together():
    from agv_mujoco.experiments.sweeps import batches

    specs = plan(maps=("paper-10",), seeds=3, episodes=5, tasks=2, general=True)
    groups = batches(specs, max_members=5)
    flat = [s for g in groups for s in g]
    assert len(flat) == len(specs) and set(flat) == set(specs)  # every run exactly once
    for group in groups:
        assert len(group) <= 5 and len({s.map for s in group}) == 1
        assert len({s.algo == "dueling" for s in group}) == 1  # a dueling head is another network shape
    assert {len(g) for g in batches(specs, max_members=25)} == {12, 3}  # 4 presets x 3 seeds, dueling x 3


def test_a_ray_address_nobody_answers_is_refused_before_any_work(tmp_path, capsys):
    """ray.init would retry a dead address for minutes; the script says so in one line, exit 2, nothing written."""
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]  # free once closed: nothing listens there
    for address, problem in ((f"127.0.0.1:{port}", "no Ray cluster answers there"),
                             ("head-node", "expected HOST:PORT, ray://HOST:PORT or auto")):
        code, _, err = agv(capsys, "sweep", "--quick", "--ray", address, "--out", str(tmp_path / "runs"))
        assert code == 2 and one_line(err).startswith(f"agv sweep: --ray {address}: {problem}")
    assert not (tmp_path / "runs").exists()


@pytest.mark.parametrize("argv, message", [
    (["--maps", "random:10x10"], "--maps random:10x10: not a shipped map"),
    (["--episodes", "0"], "--episodes: must be at least 1"),
    (["--seeds-for", "paper-30=0"], "--seeds-for: must be at least 1, got 0"),
    (["--seeds-for", "paper-30"], "--seeds-for: expected MAP=N"),
    (["--maps", "paper-10", "--seeds-for", "paper-30=2"], "--seeds-for paper-30: not a training map of this sweep"),
    (["--workers", "0"], "--workers: must be at least 1"),
    (["--algos", "sarsa"], "invalid choice: 'sarsa'"),
])
def test_sweep_refuses_bad_arguments_in_one_line_before_any_run(tmp_path, capsys, argv, message):
    """More of the sweep's refusals than tests/test_bad_input.py's (unknown maps, map files, --seeds 0)."""
    code, printed, err = agv(capsys, "sweep", "--quick", "--out", str(tmp_path / "runs"),
                             "--docs", str(tmp_path / "docs"), *argv)
    assert code == 2 and message in one_line(err), err
    assert printed == "" and not (tmp_path / "runs").exists() and not (tmp_path / "docs").exists()
