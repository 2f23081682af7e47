"""The conv encoder over the observation window (`DQNConfig(encoder="conv")`): it reads the "local" and "memory"
layouts, keeps the K members apart like every encoder, and refuses observations without a window."""

from __future__ import annotations

import pytest
import torch

from agv_mujoco.agents.encoders import window_layout
from agv_mujoco.agents.network import NetSpec, QNetwork
from agv_mujoco.agents.plain import plain_module
from agv_mujoco.envs.mdp import MDPConfig, observation_dim


@pytest.mark.parametrize("kind, channels", [("local", 1), ("memory", 2)])
def test_the_conv_encoder_reads_both_window_layouts(kind, channels):
    dim = observation_dim(MDPConfig(observation=kind, local_size=9))
    assert window_layout(dim) == (channels, 9)
    spec = NetSpec(obs_dim=dim, hidden=(32,), dueling=True, encoder="conv")
    batch = QNetwork(spec, members=3, seeds=[0, 1, 2])
    obs = torch.randn(3, 5, dim)
    q = batch(obs)
    assert q.shape == (3, 5, 4)
    alone = QNetwork(spec, members=1, seeds=[1])  # member 1 started from its own seed gives the same Q alone
    torch.testing.assert_close(alone(obs[1:2]), q[1:2])
    changed = obs.clone()
    changed[0, :, 9:] += 1.0  # another member's window does not reach member 1
    torch.testing.assert_close(batch(changed)[1], q[1])
    assert not torch.allclose(batch(changed)[0], q[0])  # and member 0 does read its window
    plain = plain_module(spec)  # member 2 as nn.Conv2d and nn.Linear layers
    plain.load_state_dict(batch.member_state_dict(2), strict=True)
    assert plain.encoder.conv1.weight.shape == (16, channels, 3, 3) and plain.encoder.conv2.bias.shape == (32,)
    torch.testing.assert_close(plain(obs[2]), q[2], rtol=0, atol=1e-6)


def test_the_conv_encoder_needs_a_window():
    with pytest.raises(ValueError, match="conv encoder"):
        QNetwork(NetSpec(obs_dim=6, encoder="conv"))
