"""scripts/continue_training.py: a run continued on another map source picks up where it stopped (issue 11's
curriculum stage) and leaves the source run as it was."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from agv_mujoco.agents.policy import read_checkpoint
from agv_mujoco.runs.training import TrainConfig, read_metrics, train

SCRIPT = Path(__file__).resolve().parents[1] / "scripts" / "continue_training.py"


@pytest.fixture(scope="module")
def source(tmp_path_factory) -> Path:
    """A finished 3-episode generalist run: the first stage."""
    out = tmp_path_factory.mktemp("continue") / "stage1"
    train(TrainConfig(algo="generalist", map="mix:10-12", episodes=3, seed=0, task="random", out=str(out)),
          progress=False, tensorboard=False)
    return out


def run_script(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(SCRIPT), *args], capture_output=True, text=True, timeout=120)


@pytest.mark.slow
def test_a_continued_run_switches_map_and_keeps_counting(source, tmp_path):
    out = tmp_path / "stage2"
    before = {p.name: p.read_bytes() for p in source.iterdir() if p.is_file()}
    done = run_script("--from", str(source), "--out", str(out), "--map", "mix:10-12:traps", "--task", "fixed",
                      "--episodes", "5")
    assert done.returncode == 0, done.stderr
    saved = json.loads((out / "config.json").read_text())["train"]
    assert (saved["map"], saved["task"], saved["episodes"]) == ("mix:10-12:traps", "fixed", 5)
    assert [row["episode"] for row in read_metrics(out / "metrics.csv")] == [0, 1, 2, 3, 4]
    state = read_checkpoint(out / "state.pt")["learner_state"]
    assert state["episode"] == 5 and state["learner"]["episodes"] == 5  # the learner's own count went on, too
    assert {p.name: p.read_bytes() for p in source.iterdir() if p.is_file()} == before


@pytest.mark.slow
def test_bad_arguments_are_refused_with_one_line(source, tmp_path):
    cases = {("--map", "nowhere:3", "--episodes", "4"): "--map",
             ("--map", "mix:10-12", "--episodes", "3"): "--episodes",
             ("--map", "mix:10-12", "--episodes", "4", "--out", str(source)): "--out"}
    for extra, flag in cases.items():
        done = run_script("--from", str(source), "--out", str(tmp_path / "new"), "--task", "fixed", *extra)
        assert done.returncode == 2 and len(done.stderr.strip().splitlines()) == 1 and flag in done.stderr
        assert not (tmp_path / "new").exists()
    done = run_script("--from", str(tmp_path / "none"), "--out", str(tmp_path / "new"), "--map", "mix:10-12",
                      "--task", "fixed", "--episodes", "4")
    assert done.returncode == 2 and "--from" in done.stderr
