"""`agv train --init-weights POLICY`: DQN fine-tuning starts from a policy's weights (one taught by imitation), with
a fresh replay buffer, exploration and optimiser; a policy of another network is refused before any file is
written."""

from __future__ import annotations

import json
from pathlib import Path

import torch
from cli_helpers import agv, one_line

from agv_mujoco.agents.policy import read_checkpoint

POLICIES = Path(__file__).resolve().parents[1] / "policies"
GENERALIST = str(POLICIES / "agv-generalist.pt")


def test_the_networks_start_from_the_policy_and_the_rest_starts_afresh(tmp_path, capsys):
    """Two episodes that never update (learning starts later): the run's networks are still the policy's weights,
    online and target, while its buffer and exploration are a new run's."""
    out = tmp_path / "fine-tune"
    code, _, err = agv(capsys, "train", "--algo", "generalist", "--map", "mix:10-12", "--task", "random",
                       "--episodes", "2", "--init-weights", GENERALIST, "--set", "learner.learning_starts=40000",
                       "--out", str(out), "--no-progress")
    assert code == 0, err
    start = read_checkpoint(GENERALIST)["state_dict"]
    state = read_checkpoint(out / "state.pt")
    learner = state["learner_state"]["learner"]
    for weights in (learner["online"], learner["target"], read_checkpoint(out / "policy.pt")["state_dict"]):
        assert all(torch.equal(torch.as_tensor(weights[name]), start[name]) for name in start)
    assert learner["updates"] == 0 and learner["epsilon"] < 1.0 and int(learner["buffer"]["size"]) > 0
    assert json.loads((out / "config.json").read_text())["init_weights"] == GENERALIST


def test_a_policy_of_another_network_is_refused_in_one_line_before_any_file(tmp_path, capsys):
    out = tmp_path / "refused"
    code, _, err = agv(capsys, "train", "--algo", "generalist", "--map", "mix:10-12", "--task", "random",
                       "--episodes", "2", "--init-weights", str(POLICIES / "bper-paper10.pt"), "--out", str(out))
    assert code == 2
    assert one_line(err) == (f"agv train: --init-weights {POLICIES / 'bper-paper10.pt'}: its network ({{'obs_dim': "
                             "8, 'hidden': [128, 128, 128], 'n_actions': 4, 'dueling': False, 'encoder': 'flat'}) is "
                             "not this run's ({'obs_dim': 171, 'hidden': [128, 128], 'n_actions': 4, 'dueling': "
                             "True, 'encoder': 'flat'})")
    assert not out.exists()


def test_a_policy_without_the_wait_is_refused_for_a_run_among_moving_obstacles(tmp_path, capsys):
    """Moving obstacles add a fifth action (wait): a four-action policy does not fit, and nothing is written."""
    out = tmp_path / "refused"
    code, _, err = agv(capsys, "train", "--algo", "generalist", "--map", "mix:10-12+dynamic", "--task", "random",
                       "--episodes", "2", "--init-weights", GENERALIST, "--out", str(out))
    assert code == 2 and "'n_actions': 4" in one_line(err) and "'n_actions': 5" in one_line(err)
    assert not out.exists()


def test_a_file_that_is_no_policy_is_refused_in_one_line(tmp_path, capsys):
    junk = tmp_path / "junk.pt"
    junk.write_text("not a checkpoint")
    code, _, err = agv(capsys, "train", "--algo", "generalist", "--init-weights", str(junk), "--out",
                       str(tmp_path / "run"))
    assert code == 2 and one_line(err).startswith(f"agv train: --init-weights {junk}: not a policy.pt")


def test_a_new_stage_cannot_change_the_weights_it_continues(tmp_path, capsys):
    code, _, err = agv(capsys, "train", "--from", str(tmp_path), "--init-weights", GENERALIST, "--episodes", "4",
                       "--out", str(tmp_path / "next"))
    assert code == 2 and "--init-weights" in one_line(err)
