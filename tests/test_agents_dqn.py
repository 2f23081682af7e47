"""The learner: one update against a hand-computed DQN / double-DQN target and gradient, Huber and clipping options,
masking, presets, target syncs, and members that learn independently."""

import numpy as np
import pytest
import torch

from agv_mujoco.agents import PRESETS, DQNLearner, preset

S1, S2 = [1, 0, 0, 0, 0, 0], [0, 2, 0, 0, 0, 0]


def tiny_batch(k: int = 1, next_obs=None, next_masks=None) -> dict[str, torch.Tensor]:
    """Two transitions: (s1, a=0, r=1, not done) with weight 1 and (s2, a=2, r=-1, done) with weight 0.5."""
    one = {"obs": torch.tensor([S1, S2], dtype=torch.float32), "actions": torch.tensor([0, 2]),
           "rewards": torch.tensor([1.0, -1.0]), "dones": torch.tensor([0.0, 1.0]),
           "weights": torch.tensor([1.0, 0.5]),
           "next_obs": torch.zeros(2, 6) if next_obs is None else torch.tensor(next_obs, dtype=torch.float32)}
    if next_masks is not None:
        one["next_masks"] = torch.tensor(next_masks)
    return {key: value.expand(k, *value.shape).clone() for key, value in one.items()}


def linear_learner(k: int = 1, **options) -> DQNLearner:
    """No hidden layer and zero weights: Q(s, a) = b_a, so every target and gradient can be written by hand."""
    learner = DQNLearner(preset("dqn", hidden=(), **options), 6, 4, seeds=list(range(k)))
    with torch.no_grad():
        learner.online.head.weight.zero_()
        learner.online.head.bias.copy_(torch.tensor([0.5, 0.0, 0.25, 0.0]))
        learner.target.head.weight.zero_()
        learner.target.head.bias.copy_(torch.tensor([1.0, 5.0, 2.0, 0.0]))
    return learner


@pytest.mark.parametrize("double", [False, True])
def test_one_update_matches_the_hand_computed_target_loss_and_gradient(double):
    learner = linear_learner(double=double)
    # vanilla: y1 = r + gamma max_a Q_target(s', a) = 1 + 0.99 * 5; double: the online net picks a* = 0
    # (bias 0.5 is its largest) and the target net values it at 1; a done transition keeps only r
    y1 = 1 + 0.99 * (1.0 if double else 5.0)
    torch.testing.assert_close(learner.targets(tiny_batch())[0], torch.tensor([y1, -1.0]))
    td1, td2 = 0.5 - y1, 0.25 - (-1.0)
    loss = learner.update(tiny_batch())
    assert loss[0] == pytest.approx((1.0 * td1 ** 2 + 0.5 * td2 ** 2) / 2, rel=1e-6)
    grad_b = learner.online.head.padded_bias.grad[0, 0, :4]
    torch.testing.assert_close(grad_b, torch.tensor([td1, 0.0, 0.5 * td2, 0.0]))  # d/db_a of the mean: (2/B) w td
    grad_w = learner.online.head.weight.grad[0]
    assert grad_w[0, 0].item() == pytest.approx(td1) and grad_w[1, 2].item() == pytest.approx(0.5 * td2 * 2)
    assert torch.count_nonzero(grad_w) == 2


def test_huber_loss_is_linear_beyond_delta():
    learner = linear_learner(loss="huber", huber_delta=1.0)
    td1, td2 = 0.5 - (1 + 0.99 * 5), 1.25  # |td1| > 1: linear part; |td2| > 1 too
    loss = learner.update(tiny_batch())
    assert loss[0] == pytest.approx(((abs(td1) - 0.5) + 0.5 * (td2 - 0.5)) / 2, rel=1e-6)
    torch.testing.assert_close(learner.online.head.padded_bias.grad[0, 0, :4], torch.tensor([-0.5, 0.0, 0.25, 0.0]))


def test_gradient_clipping_is_per_member():
    learner = linear_learner(k=2, max_grad_norm=1.0)
    batch = tiny_batch(2)
    batch["weights"][1] *= 1e-3  # member 1's gradient is tiny and must not be scaled
    learner.update(batch)
    norms = [torch.cat([p.grad[k].flatten() for p in learner.online.parameters()]).norm().item() for k in (0, 1)]
    assert norms[0] == pytest.approx(1.0, rel=1e-4)
    # the nonzero gradients: b0 and W00 (td1 each), b2 (w td2) and W12 (w td2 s2[1])
    unclipped = np.sqrt(2 * (1 + 0.99 * 5 - 0.5) ** 2 + (0.5 * 1.25) ** 2 + (0.5 * 1.25 * 2) ** 2) * 1e-3
    assert norms[1] == pytest.approx(unclipped, rel=1e-4)


def test_masking_removes_blocked_actions_from_the_bootstrap():
    """The next state's mask comes from the env (stored with the transition), not from the observation: here the
    observation shows nothing blocked and the mask blocks action 1 (down, Q_target 5)."""
    learner = linear_learner(mask_blocked=True)
    down_blocked = [[True, False, True, True]] * 2
    torch.testing.assert_close(learner.targets(tiny_batch(next_masks=down_blocked))[0],
                               torch.tensor([1 + 0.99 * 2.0, -1.0]))
    unmasked = linear_learner()
    torch.testing.assert_close(unmasked.targets(tiny_batch(next_masks=down_blocked))[0],
                               torch.tensor([1 + 0.99 * 5.0, -1.0]))


def test_masked_members_act_and_store_by_the_envs_masks():
    learner = DQNLearner([preset("dqn", mask_blocked=True, eps_start=1.0), preset("dqn")], 6, 4, seeds=[0, 1])
    obs = np.zeros((2, 1, 6), np.float32)  # an observation that shows no blocked move
    only_right = np.array([[[False, False, False, True]]] * 2)
    taken = {tuple(learner.act(obs, only_right)[0][:, 0]) for _ in range(50)}  # epsilon 1: uniform over allowed
    assert {a for a, _ in taken} == {3} and len({b for _, b in taken}) > 1  # member 1 does not mask
    with pytest.raises(ValueError, match="info\\['action_mask'\\]"):
        learner.act(obs)
    with pytest.raises(ValueError, match="info\\['action_mask'\\]"):
        learner.observe(obs, np.zeros((2, 1), np.int64), np.ones((2, 1)), obs, np.zeros((2, 1), bool))
    learner.observe(obs, np.zeros((2, 1), np.int64), np.ones((2, 1)), obs, np.zeros((2, 1), bool), only_right)
    assert learner.replay.next_masks[0, 0].tolist() == [False, False, False, True]
    assert "next_masks" in learner.member_state(0)["buffer"] and "next_masks" not in learner.member_state(1)["buffer"]


def test_updates_move_q_towards_the_target():
    learner = DQNLearner(preset("per"), 6, 4, seeds=0)
    member = learner.members[0]
    for _ in range(40):
        member.buffer.add(np.full(6, 0.5, np.float32), 2, 1.0, np.zeros(6, np.float32), True)
    probe = np.full((1, 1, 6), 0.5, np.float32)
    before = learner.q_values(probe)[0, 0, 2]
    for _ in range(30):
        learner.update()
    after = learner.q_values(probe)[0, 0, 2]
    assert abs(after - 1.0) < abs(before - 1.0) * 0.5
    assert member.buffer.max_priority > 0


def test_train_freq_and_gradient_steps_set_the_update_schedule():
    learner = DQNLearner(preset("dqn", learning_starts=4, train_freq=3, gradient_steps=2), 6, 4, seeds=0)
    rng = np.random.default_rng(0)
    done = []
    for _ in range(12):
        obs, nxt = rng.standard_normal((2, 1, 1, 6)).astype(np.float32)
        learner.observe(obs, np.zeros((1, 1), np.int64), np.ones((1, 1)), nxt, np.zeros((1, 1), bool))
        done.append(learner.members[0].updates)
    # warm from the 5th transition; updates on every 3rd env step after that, two gradient steps each
    assert done == [0, 0, 0, 0, 0, 2, 2, 2, 4, 4, 4, 6]


def test_presets_differ_only_in_what_they_are_named_after():
    assert PRESETS["ddqn"].double and not PRESETS["dqn"].double
    assert PRESETS["dueling"].dueling
    assert PRESETS["per"].replay == "prioritized" and PRESETS["per"].exploration == "epsilon"
    assert PRESETS["bper"].replay == "prioritized" and PRESETS["bper"].exploration == "hybrid"
    c = PRESETS["dqn"]
    assert (c.gamma, c.lr, c.hidden, c.batch_size, c.target_sync, c.buffer_size, c.learning_starts) == (
        0.99, 1e-3, (128, 128, 128), 32, 100, 2000, 256)
    assert (c.loss, c.max_grad_norm, c.train_freq, c.gradient_steps) == ("mse", None, 1, 1)  # options off
    assert (PRESETS["per"].per_alpha, PRESETS["per"].per_beta, PRESETS["per"].per_beta_final) == (0.6, 0.4, None)
    with pytest.raises(ValueError, match="unknown learner options"):
        preset("bper", nonsense=1)
    with pytest.raises(ValueError, match="unknown algorithm"):
        preset("a3c")
    with pytest.raises(ValueError, match="must share 'dueling'"):
        DQNLearner([preset("dqn"), preset("dueling")], 6, 4, seeds=[0, 1])


def test_target_network_syncs_every_100_updates():
    learner = DQNLearner(preset("dqn", learning_starts=32), 6, 4, seeds=0)
    rng = np.random.default_rng(0)
    for _ in range(33):
        learner.members[0].buffer.add(rng.standard_normal(6), int(rng.integers(4)), 1.0, rng.standard_normal(6),
                                      False)
    for i in range(100):
        learner.update()
        synced = all(torch.equal(a, b) for a, b in zip(learner.target.parameters(), learner.online.parameters(),
                                                       strict=True))
        assert synced == (i == 99)


def test_batched_members_learn_exactly_as_alone():
    """Four seeds of three algorithms, one masking blocked moves, in one batch against each seed alone, on the same
    transitions."""
    configs = [preset("per"), preset("bper"), preset("ddqn", replay="prioritized"), preset("bper", mask_blocked=True)]
    batch = DQNLearner(configs, 6, 4, seeds=[3, 4, 5, 6])
    alone = [DQNLearner(c, 6, 4, seeds=s) for c, s in zip(configs, [3, 4, 5, 6], strict=True)]
    rng = np.random.default_rng(1)
    for _ in range(300):
        obs, nxt = rng.uniform(-1, 1, (2, 4, 1, 6)).astype(np.float32)
        masks, next_masks = rng.random((2, 4, 1, 4)) < 0.7
        masks[..., 0] = next_masks[..., 0] = True  # at least one move open
        actions, _ = batch.act(obs, masks)
        rewards, terminated = rng.standard_normal((4, 1)), rng.random((4, 1)) < 0.1
        batch.observe(obs, actions, rewards, nxt, terminated, next_masks)
        for k, learner in enumerate(alone):
            own = (masks[k:k + 1], next_masks[k:k + 1]) if learner.needs_masks else (None, None)
            a, _ = learner.act(obs[k:k + 1], own[0])
            assert a[0, 0] == actions[k, 0]
            learner.observe(obs[k:k + 1], a, rewards[k:k + 1], nxt[k:k + 1], terminated[k:k + 1], own[1])
    for k, learner in enumerate(alone):
        assert learner.members[0].updates == batch.members[k].updates > 0
        for name, tensor in learner.online.member_state_dict(0).items():
            assert torch.equal(tensor, batch.online.member_state_dict(k)[name]), name


def test_the_paper_network_takes_one_fused_adam_step_and_its_bias_padding_stays_zero():
    """Every parameter of the default network is lane-aligned per member (`MemberLinear`'s padded bias), so one fused
    kernel updates all of it; the padding is never read, so its gradient and its value stay zero."""
    learner = DQNLearner(preset("bper"), 6, 4, seeds=[0])
    fused = [p for g in learner.optimizer.param_groups if g["fused"] for p in g["params"]]
    assert len(fused) == len(list(learner.online.parameters()))
    rng = np.random.default_rng(0)
    for _ in range(300):
        obs, nxt = rng.uniform(-1, 1, (2, 1, 1, 6)).astype(np.float32)
        actions, _ = learner.act(obs)
        learner.observe(obs, actions, rng.standard_normal((1, 1)), nxt, rng.random((1, 1)) < 0.1)
    assert learner.members[0].updates > 0
    padding = learner.online.head.padded_bias[..., 4:]
    assert torch.count_nonzero(padding) == 0 and torch.count_nonzero(learner.online.head.padded_bias.grad[..., 4:]) == 0
