"""The torch Q-network: the paper's shape, dueling aggregation, members that never mix, member state round trips."""

import pytest
import torch

from agv_mujoco.agents.network import NetSpec, QNetwork, aggregate
from agv_mujoco.agents.plain import plain_module


def test_paper_network_shape():
    net = QNetwork(NetSpec(), members=1)
    # a member's state_dict (what a checkpoint, ONNX and other tools see) is the paper's network as nn.Linear layers;
    # the biases' lane padding (MemberLinear) is not in it
    member = net.member_state_dict(0)
    assert sum(t.numel() for t in member.values()) == 6 * 128 + 128 + 2 * (128 * 128 + 128) + 128 * 4 + 4
    assert member["trunk.0.weight"].shape == (128, 6) and member["head.bias"].shape == (4,)
    assert net(torch.zeros(1, 7, 6)).shape == (1, 7, 4)
    assert QNetwork(NetSpec(dueling=True), members=3)(torch.zeros(3, 2, 6)).shape == (3, 2, 4)


def test_dueling_aggregation_is_value_plus_centred_advantage():
    out = torch.tensor([[2.0, 1.0, 3.0, -1.0, 1.0]])  # V = 2, A = (1, 3, -1, 1), mean(A) = 1
    torch.testing.assert_close(aggregate(out, dueling=True), torch.tensor([[2.0, 4.0, 0.0, 2.0]]))
    torch.testing.assert_close(aggregate(out, dueling=False), out)
    # the head of a dueling network has 1 + n_actions units and its Q-values follow the same rule
    net = QNetwork(NetSpec(obs_dim=2, hidden=(), dueling=True), members=1)
    with torch.no_grad():
        net.head.weight.zero_()
        net.head.bias.copy_(out.view(1, 1, 5))
        plain = plain_module(net.spec)
        plain.load_state_dict(net.member_state_dict(0), strict=True)
    torch.testing.assert_close(net(torch.zeros(1, 1, 2))[0], torch.tensor([[2.0, 4.0, 0.0, 2.0]]))
    torch.testing.assert_close(plain(torch.zeros(1, 2)), torch.tensor([[2.0, 4.0, 0.0, 2.0]]))


def test_a_member_depends_only_on_its_own_seed_and_parameters():
    spec = NetSpec(dueling=True)
    batch, alone = QNetwork(spec, 3, seeds=[5, 6, 7]), QNetwork(spec, 1, seeds=[6])
    for name, tensor in batch.member_state_dict(1).items():
        assert torch.equal(tensor, alone.member_state_dict(0)[name]), name
    x = torch.randn(3, 16, 6)
    assert torch.equal(batch(x)[1], alone(x[1:2])[0])
    # changing another member changes nothing for member 1
    other = QNetwork(spec, 1, seeds=[42])
    batch.load_member_state_dict(0, other.member_state_dict(0))
    assert torch.equal(batch(x)[1], alone(x[1:2])[0])
    assert torch.equal(batch(x)[0], other(x[0:1])[0])


def test_member_state_dict_fits_the_plain_module_and_any_slot_and_rejects_other_shapes():
    net = QNetwork(NetSpec(), 2, seeds=[0, 1])
    single = QNetwork(NetSpec(), 1)
    single.load_member_state_dict(0, net.member_state_dict(1))
    x = torch.randn(4, 6)
    torch.testing.assert_close(single(x[None])[0], net(x.expand(2, 4, 6))[1], rtol=0, atol=0)
    plain = plain_module(NetSpec())
    plain.load_state_dict(net.member_state_dict(1), strict=True)
    assert all(type(layer) is torch.nn.Linear for layer in (*plain.trunk, plain.head))
    torch.testing.assert_close(plain(x), net(x.expand(2, 4, 6))[1], rtol=0, atol=1e-6)
    with pytest.raises(ValueError, match="does not fit"):
        QNetwork(NetSpec(dueling=True, hidden=(8,)), 1).load_member_state_dict(0, net.member_state_dict(0))
    with pytest.raises(ValueError, match="trunk.0.weight has shape .128, 6., the network .128, 7."):
        QNetwork(NetSpec(obs_dim=7), 1).load_member_state_dict(0, net.member_state_dict(0))
    with pytest.raises(ValueError, match="unknown encoder"):
        QNetwork(NetSpec(encoder="nonsense"))
