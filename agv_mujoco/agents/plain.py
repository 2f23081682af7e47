"""The plain module: one Q-network of ordinary torch layers, the module a policy.pt's ``state_dict`` loads into.

A checkpoint (`agv_mujoco.agents.policy`) holds one network as the state_dict of this module, so any torch user can
load it with ``load_state_dict(state_dict, strict=True)`` and compute the Q-values the project computes::

    checkpoint = torch.load("policies/bper-paper10.pt", weights_only=True)
    net = agv_mujoco.agents.plain_module(checkpoint["spec"])
    net.load_state_dict(checkpoint["state_dict"])
    q = net(obs)                                   # obs [B, obs_dim] float32 -> Q [B, n_actions]

Layout (``spec`` = the checkpoint's ``spec``): ``encoder -> trunk -> head``, as `agv_mujoco.agents.network.QNetwork`
trains it, one member of it:

- ``encoder``: ``flat``, the identity (no parameters); ``conv``, ``encoder.conv1`` = ``nn.Conv2d(c, 16, 3,
  padding=1)`` and ``encoder.conv2`` = ``nn.Conv2d(16, 32, 3, stride=2, padding=1)`` over the window
  (`agv_mujoco.agents.encoders.PlainWindowConvEncoder`);
- ``trunk.i`` = ``nn.Linear(width_i, hidden[i])``, each followed by ReLU (``weight [out, in]``, ``bias [out]``);
- ``head`` = ``nn.Linear(hidden[-1], n_actions)``, or ``n_actions + 1`` units V, A_0.. for a dueling head, whose
  Q-values are V + A - mean(A).

The learner trains K such networks at once in its batched layers and writes each as this module's state_dict
(`QNetwork.member_state_dict`); the project acts with the batched form, which gives the same Q-values.
"""

from __future__ import annotations

from collections.abc import Mapping

import torch
from torch import nn

from agv_mujoco.agents.encoders import encoder
from agv_mujoco.agents.network import NetSpec, aggregate


class PlainQNetwork(nn.Module):
    """One Q-network ``obs [B, obs_dim] -> Q [B, n_actions]`` in ``nn.Linear`` (and the encoder's) layers; see the
    module doc for its layout."""

    def __init__(self, spec: NetSpec) -> None:
        super().__init__()
        self.spec = spec
        self.encoder = encoder(spec.encoder).plain(spec.obs_dim)
        widths = [self.encoder.out_features, *spec.hidden]
        self.trunk = nn.ModuleList(nn.Linear(a, b) for a, b in zip(widths[:-1], widths[1:], strict=True))
        self.head = nn.Linear(widths[-1], spec.head_units)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        h = self.encoder(obs)
        for layer in self.trunk:
            h = torch.relu(layer(h))
        return aggregate(self.head(h), self.spec.dueling)


def plain_module(spec: NetSpec | Mapping) -> PlainQNetwork:
    """The plain module of `spec` (a `NetSpec` or a checkpoint's ``spec`` dict), freshly initialised: load a
    policy.pt's ``state_dict`` into it with ``load_state_dict(..., strict=True)``."""
    return PlainQNetwork(spec if isinstance(spec, NetSpec) else NetSpec.from_dict(spec))
