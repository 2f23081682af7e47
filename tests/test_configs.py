"""Configs that compose: typed nested sections, config files (JSON, YAML, TOML), dotted ``--set`` overrides over a
preset, the deprecated override flags, and a run's own config.json training the same run again."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import pytest
from cli_helpers import agv, one_line

from agv_mujoco.agents import PRESETS
from agv_mujoco.agents.dqn import DQNConfig
from agv_mujoco.agents.presets import preset_mdp
from agv_mujoco.core.typed_config import (
    ConfigError,
    build_config,
    check_fields,
    merge,
    nest,
    parse_assignments,
    read_config_file,
)
from agv_mujoco.envs.mdp import MDPConfig
from agv_mujoco.runs.training import TrainConfig, read_metrics, read_run_config, train
from agv_mujoco.worlds.mujoco.config import PhysicsConfig

DATA = Path(__file__).parent / "data"
SMALL_MAP = "S..#.\n.#...\n...#.\n.#..G\n"


@pytest.fixture
def small_map(tmp_path):
    path = tmp_path / "small.txt"
    path.write_text(SMALL_MAP)
    return str(path)


# ---- the machinery (agv_mujoco.core.typed_config) ----------------------------------------------------------------

def test_dotted_keys_nest_and_layers_merge_section_by_section():
    flat = parse_assignments(["learner.lr=3e-4", "mdp.goal_reward=50", "physics.odometry=true", "learner.hidden=[64]"],
                             "--set")
    assert nest(flat, "--set") == {"learner": {"lr": 3e-4, "hidden": [64]}, "mdp": {"goal_reward": 50},
                                   "physics": {"odometry": True}}
    file = {"algo": "generalist", "learner": {"lr": 1e-4, "gamma": 0.5}, "mdp": {"max_steps": 60}}
    assert merge(file, {"learner": {"lr": 2e-4}}) == {"algo": "generalist", "learner": {"lr": 2e-4, "gamma": 0.5},
                                                      "mdp": {"max_steps": 60}}
    with pytest.raises(ConfigError, match="both as an option and as a section"):
        nest({"learner": 1, "learner.lr": 2}, "--set")


def test_a_training_config_starts_from_its_preset_and_holds_typed_sections():
    config = TrainConfig(algo="generalist")
    assert config.learner == PRESETS["generalist"] and config.mdp == preset_mdp("generalist")
    assert config.mdp.observation == "memory" and config.physics is None
    assert TrainConfig(world="mujoco").physics == PhysicsConfig()
    built = build_config(TrainConfig, {"algo": "generalist", "learner": {"lr": "3e-4"}, "mdp": {"max_steps": 60}},
                         "--set")
    assert built.learner == replace(PRESETS["generalist"], lr=3e-4) and isinstance(built.learner.lr, float)
    assert built.mdp == replace(preset_mdp("generalist"), max_steps=60)


@pytest.mark.parametrize("values, message", [
    ({"learner": {"lrr": 1}}, "--set: unknown option learner.lrr; did you mean learner.lr?"),
    ({"lerner": {"lr": 1}}, "--set: unknown option lerner; did you mean learner?"),
    ({"mdp": {"max_steps": 0}}, "--set mdp.max_steps=0: input should be greater than or equal to 1"),
    ({"learner": 3}, "--set learner=3: learner is a section of options"),
    ({"learner": {"batch_size": 5000}}, "--set: batch_size 5000 exceeds buffer_size 2000"),
    ({"physics": {"odometry": True}}, "physics settings need world 'mujoco'"),
    ({"world": "mujoco", "physics": {"timestep": -1}}, "--set physics.timestep=-1: input should be greater than 0"),
    ({"algo": "sarsa"}, "unknown algorithm 'sarsa'"),
    ({"episodes": 0}, "--set episodes=0: input should be greater than or equal to 1"),
])
def test_a_bad_value_is_one_line_naming_its_dotted_option(values, message):
    with pytest.raises(ConfigError) as caught:
        build_config(TrainConfig, values, "--set")
    assert message in str(caught.value) and "\n" not in str(caught.value)


def test_a_config_built_in_python_is_checked_section_by_section():
    with pytest.raises(ConfigError, match="TrainConfig learner.lr=-1"):
        TrainConfig(learner=replace(DQNConfig(), lr=-1))
    with pytest.raises(ConfigError, match="MDPConfig max_steps=0"):
        MDPConfig(max_steps=0)
    check_fields(TrainConfig(world="mujoco"))


@pytest.mark.parametrize("name, text", [
    ("c.json", '{"algo": "generalist", "learner": {"lr": 0.0003}, "mdp": {"max_steps": 60}}'),
    ("c.yaml", "algo: generalist\nlearner:\n  lr: 3.0e-4\nmdp: {max_steps: 60}\n"),
    ("c.yml", "algo: generalist\nlearner: {lr: 3e-4}\nmdp:\n  max_steps: 60\n"),
    ("c.toml", 'algo = "generalist"\n[learner]\nlr = 3e-4\n[mdp]\nmax_steps = 60\n'),
])
def test_config_files_in_json_yaml_and_toml_read_the_same(tmp_path, name, text):
    path = tmp_path / name
    path.write_text(text)
    config = build_config(TrainConfig, read_config_file(path), f"--config {path}")
    assert config.learner.lr == 3e-4 and config.mdp.max_steps == 60 and config.mdp.observation == "memory"


@pytest.mark.parametrize("name, text, message", [
    ("bad.json", '{"algo": "bper",\n  "map": }', "not valid JSON (Expecting value: line 2 column 10"),
    ("bad.yaml", "algo: bper\nlearner: [\n", "not valid YAML"),
    ("bad.toml", 'algo = "bper"\nlearner = \n', "not valid TOML"),
    ("list.yaml", "- algo\n", "expected a mapping of options at the top, got list"),
    ("c.ini", "algo=bper\n", "a config file ends in .json, .yaml, .yml, .toml"),
])
def test_a_malformed_config_file_is_one_line_naming_it(tmp_path, name, text, message):
    path = tmp_path / name
    path.write_text(text)
    with pytest.raises(ConfigError) as caught:
        read_config_file(path)
    assert str(caught.value).startswith(f"--config {path}") and message in str(caught.value)
    assert "\n" not in str(caught.value)


def test_a_run_config_round_trips_through_its_json():
    for config in (TrainConfig(), TrainConfig(algo="generalist", envs=3), TrainConfig(
            world="mujoco", physics=PhysicsConfig(odometry=True), mdp=MDPConfig(max_steps=30))):
        data = json.loads(json.dumps(config.to_dict()))
        assert build_config(TrainConfig, data, "config.json") == config


def test_a_config_json_written_before_the_sections_were_typed_still_reads(tmp_path):
    """The layout main wrote before: {"train": {..., "learner": overrides, ...}, "learner": full, "mdp": full}."""
    (tmp_path / "config.json").write_text((DATA / "run-config-before-sections.json").read_text())
    config = read_run_config(tmp_path)
    assert config == TrainConfig(episodes=20, checkpoint_every=10, out="runs/p10")


# ---- agv train ---------------------------------------------------------------------------------------------------

def _saved(out: Path) -> dict:
    return json.loads((out / "config.json").read_text())


@pytest.mark.slow
def test_a_runs_own_config_json_trains_the_same_run_again(small_map, tmp_path, capsys):
    a, b = tmp_path / "a", tmp_path / "b"
    code, _, err = agv(capsys, "train", "--map", small_map, "--episodes", "6", "--seed", "3", "--set",
                       "learner.lr=5e-4", "learner.learning_starts=32", "mdp.max_steps=40", "--out", str(a),
                       "--no-progress")
    assert code == 0, err
    code, _, err = agv(capsys, "train", "--config", str(a / "config.json"), "--out", str(b), "--no-progress")
    assert code == 0 and err == "", err
    for name in ("metrics.csv", "policy.pt"):
        assert (a / name).read_bytes() == (b / name).read_bytes(), name
    assert {**_saved(a), "out": None} == {**_saved(b), "out": None}


def test_precedence_is_preset_then_file_then_flags_and_set(small_map, tmp_path, capsys):
    config = tmp_path / "stage.yaml"
    config.write_text(f"algo: generalist\nmap: {small_map}\nepisodes: 9\nseed: 4\n"
                      "learner: {lr: 1.0e-4, gamma: 0.5}\nmdp: {max_steps: 60}\n")
    out = tmp_path / "run"
    code, _, err = agv(capsys, "train", "--config", str(config), "--episodes", "2", "--set", "learner.lr=2e-4",
                       "--set", "mdp.goal_reward=50", "--out", str(out), "--no-progress")
    assert code == 0 and err == "", err
    saved = _saved(out)
    assert saved["episodes"] == 2 and saved["seed"] == 4 and saved["algo"] == "generalist"  # flag over file
    assert saved["learner"] == {**PRESETS["generalist"].to_dict(), "lr": 2e-4, "gamma": 0.5}  # --set over file
    assert saved["mdp"] == {**preset_mdp("generalist").to_dict(), "max_steps": 60, "goal_reward": 50}
    assert len(read_metrics(out / "metrics.csv")) == 2


def test_old_override_flags_give_the_same_run_with_one_deprecation_line(small_map, tmp_path, capsys):
    common = ["train", "--map", small_map, "--episodes", "1", "--no-progress"]
    code, _, err = agv(capsys, *common, "--set", "lr=5e-4", "--mdp", "max_steps=20", "--out", str(tmp_path / "old"))
    assert code == 0
    assert one_line(err) == ("agv train: deprecated: --mdp KEY=VALUE is now --set mdp.KEY=VALUE; --set KEY=VALUE "
                             "without a section is now --set learner.KEY=VALUE")
    code, _, err = agv(capsys, *common, "--set", "learner.lr=5e-4", "mdp.max_steps=20", "--out", str(tmp_path / "new"))
    assert code == 0 and err == ""
    assert {**_saved(tmp_path / "old"), "out": None} == {**_saved(tmp_path / "new"), "out": None}
    assert _saved(tmp_path / "new")["learner"]["lr"] == 5e-4


@pytest.mark.parametrize("argv, message", [
    (["--set", "learner.lrr=1"], "--set: unknown option learner.lrr; did you mean learner.lr?"),
    (["--set", "lerner.lr=1"], "--set lerner: options are named SECTION.KEY with SECTION one of learner, mdp, "
                               "physics; did you mean learner?"),
    (["--set", "lrr=1"], "--set: unknown option lrr; did you mean lr?"),
    (["--mdp", "max_steps=0"], "--mdp max_steps=0: input should be greater than or equal to 1"),
    (["--set", "physics.odometry=true"], "physics settings need world 'mujoco' (--world mujoco)"),
    (["--config", "CFG", "--set", "mdp.max_steps=abc"], "--set mdp.max_steps=abc"),
    (["--config", "BAD"], "--config BAD: unknown option learner.lrr; did you mean learner.lr?"),
    (["--config", "MISSING"], "--config MISSING: no such file"),
])
def test_train_refuses_a_bad_override_in_one_line_before_any_file(tmp_path, capsys, argv, message):
    (tmp_path / "c.json").write_text('{"episodes": 3}')
    (tmp_path / "bad.json").write_text('{"learner": {"lrr": 0.1}}')
    paths = {"CFG": str(tmp_path / "c.json"), "BAD": str(tmp_path / "bad.json"),
             "MISSING": str(tmp_path / "none.yaml")}
    argv = [paths.get(arg, arg) for arg in argv]
    message = message.replace("BAD", paths["BAD"]).replace("MISSING", paths["MISSING"])
    code, _, err = agv(capsys, "train", *argv, "--out", str(tmp_path / "run"), "--no-progress")
    assert code == 2 and message in one_line(err), err
    assert not (tmp_path / "run").exists()


@pytest.mark.slow
def test_a_run_written_before_the_sections_were_typed_resumes_exactly(tmp_path, capsys):
    """A run folder whose config.json main wrote before this layout (the fixture, verbatim) resumes to the same
    files as the run trained in one go."""
    part, whole = tmp_path / "part", tmp_path / "whole"
    train(TrainConfig(episodes=3, checkpoint_every=10, out=str(part)), progress=False, tensorboard=False)
    (part / "config.json").write_text((DATA / "run-config-before-sections.json").read_text())
    code, _, err = agv(capsys, "train", "--resume", "--episodes", "5", "--out", str(part), "--no-progress")
    assert code == 0, err
    train(TrainConfig(episodes=5, checkpoint_every=10, out=str(whole)), progress=False, tensorboard=False)
    for name in ("metrics.csv", "policy.pt"):
        assert (part / name).read_bytes() == (whole / name).read_bytes(), name
    assert "train" not in _saved(part) and _saved(part)["learner"] == PRESETS["bper"].to_dict()


def test_resume_takes_the_same_settings_again_and_refuses_other_ones(small_map, tmp_path, capsys):
    """Rerunning the command with --resume appended is fine; a setting that differs from the run's own is refused
    in one line (the resumed run would train under the saved one), before any file changes."""
    out = tmp_path / "run"
    argv = ["train", "--map", small_map, "--episodes", "2", "--set", "mdp.max_steps=30", "--out", str(out),
            "--no-progress"]
    assert agv(capsys, *argv)[0] == 0
    before = {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()}
    for extra, message in ((["--set", "mdp.max_steps=40"], "--set mdp.max_steps=40 differs from its --set "
                                                           "mdp.max_steps=30"),
                           (["--algo", "dqn"], "--algo dqn differs from its --algo bper"),
                           (["--map", "paper-10"], "--map paper-10 differs")):
        code, _, err = agv(capsys, *argv, "--resume", *extra)
        assert code == 2 and message in one_line(err), err
    assert {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()} == before
    code, _, err = agv(capsys, *argv[:3], "--episodes", "3", *argv[5:], "--resume")
    assert code == 0, err
    assert len(read_metrics(out / "metrics.csv")) == 3
