"""`agv train --from RUN`: a run continued on another map source picks up where it stopped (a curriculum stage) and
leaves the source run as it was."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from cli_helpers import agv, one_line

from agv_mujoco.agents.policy import read_checkpoint
from agv_mujoco.runs.training import TrainConfig, read_metrics, train


@pytest.fixture(scope="module")
def source(tmp_path_factory) -> Path:
    """A finished 3-episode generalist run: the first stage."""
    out = tmp_path_factory.mktemp("stages") / "stage1"
    train(TrainConfig(algo="generalist", map="mix:10-12", episodes=3, seed=0, task="random", out=str(out)),
          progress=False, tensorboard=False)
    return out


@pytest.fixture(scope="module")
def tiny_source(tmp_path_factory) -> Path:
    """A finished 3-episode run on a tiny map (for the refusals, which never train)."""
    folder = tmp_path_factory.mktemp("tiny")
    (folder / "tiny.txt").write_text("S.#\n..G\n")
    train(TrainConfig(algo="dqn", map=str(folder / "tiny.txt"), episodes=3, out=str(folder / "run")),
          progress=False, tensorboard=False)
    return folder / "run"


def files(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in folder.iterdir() if p.is_file()}


@pytest.mark.slow
def test_a_new_stage_switches_map_and_keeps_counting(source, tmp_path, capsys):
    out = tmp_path / "stage2"
    before = files(source)
    code, _, err = agv(capsys, "train", "--from", str(source), "--out", str(out), "--map", "mix:10-12:traps",
                       "--task", "fixed", "--episodes", "5", "--no-progress")
    assert code == 0, err
    saved = json.loads((out / "config.json").read_text())
    assert (saved["map"], saved["task"], saved["episodes"], saved["algo"]) == ("mix:10-12:traps", "fixed", 5,
                                                                              "generalist")
    assert [row["episode"] for row in read_metrics(out / "metrics.csv")] == [0, 1, 2, 3, 4]
    state = read_checkpoint(out / "state.pt")["learner_state"]
    assert state["episode"] == 5 and state["learner"]["episodes"] == 5  # the learner's own count went on, too
    assert files(source) == before


@pytest.mark.slow
def test_a_stage_is_the_run_resumed_on_the_new_map(source, tmp_path, capsys):
    """The stage trains exactly what resuming a copy with the new map would: the state carries on untouched."""
    stage = tmp_path / "stage"
    code, _, err = agv(capsys, "train", "--from", str(source), "--out", str(stage), "--episodes", "4",
                       "--no-progress")
    assert code == 0, err
    whole = tmp_path / "whole"
    train(TrainConfig(algo="generalist", map="mix:10-12", episodes=4, seed=0, task="random", out=str(whole)),
          progress=False, tensorboard=False)
    assert (stage / "metrics.csv").read_bytes() == (whole / "metrics.csv").read_bytes()


@pytest.mark.parametrize("extra, message", [
    (["--map", "nowhere:3", "--episodes", "4"], "--map nowhere:3"),
    (["--map", "mix:10-12", "--episodes", "3"], "--episodes 3 is not more than the 3 episodes"),
    (["--episodes", "4", "--out", "SOURCE"], "--out must differ from --from"),
    (["--map", "mix:10-12"], "--from needs --episodes"),
    (["--episodes", "4", "--set", "learner.lr=1e-4"], "--set cannot change them"),
    (["--episodes", "4", "--algo", "bper"], "--algo cannot change them"),
    (["--episodes", "4", "--from", "NONE"], "holds no run to continue"),
])
def test_bad_stage_arguments_are_refused_with_one_line(tiny_source, tmp_path, capsys, extra, message):
    extra = [str(tiny_source) if a == "SOURCE" else str(tmp_path / "none") if a == "NONE" else a for a in extra]
    argv = ["train", "--from", str(tiny_source), "--out", str(tmp_path / "new"), "--task", "fixed", *extra]
    code, _, err = agv(capsys, *argv)
    assert code == 2 and message in one_line(err), err
    assert not (tmp_path / "new").exists()
