"""Checkpoints: a saved policy is the plain module's state_dict, loads with one call and acts exactly as the learner's
network did; format-2 (batched layout) policies and resume states and first-format (NumPy) policies are converted,
first-format resume states refused; ONNX export matches torch."""

import json

import numpy as np
import pytest
import torch

from agv_mujoco.agents import DQNLearner, load_policy, plain_module, preset
from agv_mujoco.agents.export import export_onnx
from agv_mujoco.agents.network import NetSpec, QNetwork
from agv_mujoco.agents.policy import BATCHED_FORMAT, FORMAT, OLD_FORMAT, read_checkpoint, save_checkpoint
from agv_mujoco.envs.mdp import MDPConfig


def saved_learner(tmp_path, config, seeds=(3, 4), member=1, **kwargs):
    learner = DQNLearner(config, 6, 4, seeds=list(seeds))
    path = tmp_path / "policy.pt"
    save_checkpoint(path, learner.online.member_state_dict(member), learner.spec, config, MDPConfig().to_dict(), 0.37,
                    {"note": "x"}, **kwargs)
    return learner, path


def test_checkpoint_round_trip(tmp_path):
    config = preset("bper", dueling=True, mask_blocked=True)
    learner, path = saved_learner(tmp_path, config, learner_state=None)
    learner.members[1].rng.random()  # the member's RNG moves on; its saved state must not
    payload = torch.load(path, weights_only=True)  # safe to load, and a plain module's state_dict inside
    assert payload["format"] == FORMAT and payload["state_dict"]["head.weight"].shape == (5, 128)  # nn.Linear's
    module = plain_module(payload["spec"])
    module.load_state_dict(payload["state_dict"], strict=True)
    assert json.loads(payload["config"]) == config.to_dict()
    policy = load_policy(path)
    obs = np.random.default_rng(0).uniform(-1, 1, (20, 6)).astype(np.float32)
    expected = learner.q_values(np.stack([obs, obs]))[1]
    # the policy acts with the plain module, as a torch user's copy does; the learner's batched layers round alike
    np.testing.assert_array_equal(policy.q_values(obs), module(torch.from_numpy(obs)).detach().numpy())
    np.testing.assert_allclose(policy.q_values(obs), expected, rtol=0, atol=1e-6)
    np.testing.assert_array_equal(policy.q_values(obs[3]), policy.q_values(obs[3:4])[0])  # one obs = a batch of 1
    assert isinstance(policy.module, torch.nn.Module) and policy.config == config
    assert policy.tau == pytest.approx(0.37) and policy.mdp == MDPConfig().to_dict()
    assert policy.spec == {"obs_dim": 6, "n_actions": 4, "actions": ["up", "down", "left", "right"],
                           "hidden": [128, 128, 128], "dueling": True, "encoder": "flat"}


def test_resume_state_round_trip(tmp_path):
    config = preset("per")
    learner = DQNLearner(config, 6, 4, seeds=[3, 4])
    rng = np.random.default_rng(0)
    for _ in range(300):
        obs, nxt = rng.uniform(-1, 1, (2, 2, 1, 6)).astype(np.float32)
        actions, _ = learner.act(obs)
        learner.observe(obs, actions, rng.standard_normal((2, 1)), nxt, np.zeros((2, 1), bool))
    _, path = saved_learner(tmp_path, config, learner_state={"learner": learner.member_state(1)})
    restored = DQNLearner(config, 6, 4, seeds=[99])
    restored.load_member_state(0, read_checkpoint(path)["learner_state"]["learner"])
    for name, tensor in restored.online.member_state_dict(0).items():
        assert torch.equal(tensor, learner.online.member_state_dict(1)[name])
    assert restored.members[0].rng.random() == learner.members[1].rng.random()
    assert restored.sync_key(0) == learner.sync_key(1) and restored.members[0].updates == 300 - 256
    # one more identical transition and update gives identical weights: Adam's moments came back too
    obs, nxt = rng.uniform(-1, 1, (2, 1, 1, 6)).astype(np.float32)
    restored.observe(obs, np.zeros((1, 1), np.int64), np.ones((1, 1)), nxt, np.zeros((1, 1), bool))
    learner.members[0].active = False
    learner.observe(np.concatenate([obs, obs]), np.zeros((2, 1), np.int64), np.ones((2, 1)),
                    np.concatenate([nxt, nxt]), np.zeros((2, 1), bool))
    for name, tensor in restored.online.member_state_dict(0).items():
        assert torch.equal(tensor, learner.online.member_state_dict(1)[name]), name


def batched_layout(spec: NetSpec, plain: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
    """A plain state_dict in format 2's layout: a one-member network's own (batched) state_dict."""
    network = QNetwork(spec, members=1)
    network.load_member_state_dict(0, plain)
    return network.state_dict()


def as_second_format(path, out, spec: NetSpec) -> None:
    """Rewrite a checkpoint as the previous version wrote it: every network and Adam moment in the batched layout,
    and (a masking run) no next action masks in the replay."""
    payload = torch.load(path, weights_only=True)
    payload["format"], payload["state_dict"] = BATCHED_FORMAT, batched_layout(spec, payload["state_dict"])
    if "learner_state" in payload:
        learner = payload["learner_state"]["learner"]
        learner["online"], learner["target"] = (batched_layout(spec, learner[key]) for key in ("online", "target"))
        learner["optimizer"] = {key: batched_layout(spec, m) for key, m in learner["optimizer"].items()}
        learner["buffer"].pop("next_masks", None)
    torch.save(payload, out)


@pytest.mark.parametrize("encoder", ["flat", "conv"])
def test_second_format_policies_and_resume_states_are_converted(tmp_path, encoder):
    """A policy.pt and a state.pt of the batched layout (format 2) load as they did: the same Q-values, and a
    resumed masking learner takes the same next update as the learner that wrote the state."""
    config = preset("bper", hidden=(16,), learning_starts=40, batch_size=8, mask_blocked=True, encoder=encoder,
                    dueling=True)
    obs_dim = 9 + 2 * 9 if encoder == "conv" else 6
    learner = DQNLearner(config, obs_dim, 4, seeds=[3])
    rng = np.random.default_rng(0)
    for _ in range(60):  # next observations whose E_0..E_3 say what the masks say, as format-2 learners read them
        obs, nxt = rng.choice([-1.0, 0.0], (2, 1, 1, obs_dim)).astype(np.float32)
        obs[..., 2] = nxt[..., 2] = 0.0  # up is always open
        actions = learner.act(obs, obs[..., 2:6] != -1)[0]
        learner.observe(obs, actions, rng.standard_normal((1, 1)), nxt, np.zeros((1, 1), bool), nxt[..., 2:6] != -1)
    save_checkpoint(tmp_path / "new.pt", learner.online.member_state_dict(0), learner.spec, config,
                    MDPConfig().to_dict(), 0.3, {}, learner_state={"learner": learner.member_state(0)})
    as_second_format(tmp_path / "new.pt", tmp_path / "old.pt", learner.spec)
    assert read_checkpoint(tmp_path / "old.pt")["format"] == FORMAT
    probe = rng.standard_normal((5, obs_dim)).astype(np.float32)
    np.testing.assert_array_equal(load_policy(tmp_path / "old.pt").q_values(probe),
                                  load_policy(tmp_path / "new.pt").q_values(probe))
    resumed = DQNLearner(config, obs_dim, 4, seeds=[99])
    resumed.load_member_state(0, read_checkpoint(tmp_path / "old.pt")["learner_state"]["learner"])
    np.testing.assert_array_equal(resumed.replay.next_masks, learner.replay.next_masks)
    for each in (learner, resumed):
        each.update()
    for name, tensor in resumed.online.member_state_dict(0).items():
        assert torch.equal(tensor, learner.online.member_state_dict(0)[name]), name


def first_format(tmp_path, spec: NetSpec, flat: torch.Tensor, **extra) -> str:
    path = tmp_path / "old.pt"
    torch.save({"format": OLD_FORMAT, "params": flat,
                "spec": {"obs_dim": spec.obs_dim, "hidden": list(spec.hidden), "n_actions": spec.n_actions,
                         "dueling": spec.dueling},
                "config": json.dumps(preset("dqn", hidden=spec.hidden).to_dict() | {"hidden": list(spec.hidden)}),
                "mdp": "{}", "tau": 0.5, "meta": "{}", **extra}, path)
    return path


def test_first_format_policies_are_converted_and_their_resume_states_refused(tmp_path):
    spec = NetSpec(obs_dim=3, hidden=(5,), n_actions=4)
    rng = np.random.default_rng(0)
    w1, b1, w2, b2 = (rng.standard_normal(s).astype(np.float32) for s in ((3, 5), (5,), (5, 4), (4,)))
    flat = torch.from_numpy(np.concatenate([w1.ravel(), b1, w2.ravel(), b2]))
    policy = load_policy(first_format(tmp_path, spec, flat))
    x = rng.standard_normal((7, 3)).astype(np.float32)
    np.testing.assert_allclose(policy.q_values(x), np.maximum(x @ w1 + b1, 0) @ w2 + b2, rtol=1e-6, atol=1e-6)
    with pytest.raises(ValueError, match="NumPy learner .format 1., which the torch learner cannot continue"):
        read_checkpoint(first_format(tmp_path, spec, flat, learner_state={"online": flat}))
    with pytest.raises(ValueError, match="do not fit"):
        load_policy(first_format(tmp_path, spec, flat[:-1]))


def test_policy_acts_greedy_and_softmax_and_respects_masking(tmp_path):
    config = preset("dqn", mask_blocked=True)
    _, path = saved_learner(tmp_path, config)
    policy = load_policy(path)
    obs = np.array([1, -1, 0, 0, 0, 0], np.float32)
    mask = np.array([False, True, False, True])  # the env senses only down and right free
    rng = np.random.default_rng(0)
    assert policy.act(obs, "greedy", rng, action_mask=mask) in (1, 3)
    assert {policy.act(obs, "softmax", rng, tau=100.0, action_mask=mask) for _ in range(200)} == {1, 3}
    with pytest.raises(ValueError, match="6-D observations"):
        policy.act(np.zeros(10, np.float32), "greedy", rng, action_mask=mask)
    with pytest.raises(ValueError, match="trained with mask_blocked: pass the env's action mask"):
        policy.act(obs, "greedy", rng)
    unmasked = load_policy(saved_learner(tmp_path, preset("dqn"))[1])
    assert {unmasked.act(obs, "softmax", rng, tau=100.0, action_mask=mask) for _ in range(200)} == {0, 1, 2, 3}


def test_not_a_policy_is_one_clear_error(tmp_path):
    bogus = tmp_path / "x.pt"
    torch.save({"a": 1}, bogus)
    with pytest.raises(ValueError, match="not an agv-mujoco policy"):
        load_policy(bogus)
    (tmp_path / "y.pt").write_text("hello")
    with pytest.raises(ValueError, match="not a policy checkpoint"):
        load_policy(tmp_path / "y.pt")


@pytest.mark.parametrize("dueling", [False, True])
def test_onnx_export_matches_the_torch_module(tmp_path, dueling):
    ort = pytest.importorskip("onnxruntime")
    _, path = saved_learner(tmp_path, preset("dqn", dueling=dueling))
    policy = load_policy(path)
    out = export_onnx(policy, tmp_path / "q.onnx")
    session = ort.InferenceSession(str(out))
    obs = np.random.default_rng(1).uniform(-1, 1, (64, 6)).astype(np.float32)
    (q,) = session.run(["q_values"], {"obs": obs})
    assert q.shape == (64, 4)
    assert np.abs(q - policy.q_values(obs)).max() <= 1e-5
    meta = {p.key: p.value for p in __import__("onnx").load(str(out)).metadata_props}
    assert json.loads(meta["actions"]) == ["up", "down", "left", "right"]


def test_export_command_writes_onnx_and_refuses_bad_paths(tmp_path, capsys):
    from agv_mujoco.cli import main

    pytest.importorskip("onnxruntime")
    _, path = saved_learner(tmp_path, preset("bper"))
    assert main(["export", "--policy", str(path), "--onnx", str(tmp_path / "q.onnx")]) == 0
    assert "q_values [batch, 4]" in capsys.readouterr().out and (tmp_path / "q.onnx").stat().st_size > 0
    for policy, onnx, message in ((path, path, "would destroy that file"),
                                  (tmp_path / "none.pt", tmp_path / "r.onnx", "no such file")):
        assert main(["export", "--policy", str(policy), "--onnx", str(onnx)]) == 2
        assert message in capsys.readouterr().err
    assert not (tmp_path / "r.onnx").exists()
    assert torch.load(path, weights_only=True)["format"] == FORMAT  # the input is untouched
