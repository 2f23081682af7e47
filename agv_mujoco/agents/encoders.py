"""Observation encoders, the module in front of the Q-network's MLP, by name (`DQNConfig(encoder=...)`), each in two
forms: the batched one the learner trains (K members, `agv_mujoco.agents.network.QNetwork`) and the plain one a
checkpoint loads into (one network of ordinary torch layers, `agv_mujoco.agents.plain`).

- ``flat``: the identity on a flat observation vector (the paper's 6-D state, its extensions, the LiDAR and the
  window kinds read as one vector);
- ``conv``: a small conv net over the k x k window of the "local" and "memory" observations.

`register_encoder(name, batched, plain)` adds one ("The encoder slot" in docs/explanation/learner.md has the
contract).  The plain form's state_dict names must be the batched form's parameters as its layers' `plain_names`
give them (`agv_mujoco.agents.layers`), so that member k of a batch is a plain encoder's state_dict.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import torch
from torch import nn

from agv_mujoco.agents.layers import MemberConv2d


class FlatEncoder(nn.Module):
    """The identity on a flat observation vector (the paper's 6-D state): features are the observation."""

    def __init__(self, members: int, obs_dim: int) -> None:
        super().__init__()
        self.out_features = obs_dim

    def init_member(self, k: int, generator: torch.Generator) -> None:
        """No parameters."""

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return obs


class PlainFlatEncoder(nn.Identity):
    """`FlatEncoder` of one network: no parameters, features ``[B, obs_dim]`` are the observation."""

    def __init__(self, obs_dim: int) -> None:
        super().__init__()
        self.out_features = obs_dim


WINDOW_PREFIX = 9
"""Values before the window in the "local" and "memory" observations: Eq. 2 (6) and the goal features (3)."""


def window_layout(obs_dim: int) -> tuple[int, int]:
    """(channels, side) of the k x k window in an observation of `obs_dim` values: one channel ("local", 9 + k^2)
    or two ("memory", 9 + 2 k^2).  The two never collide (k^2 = 2 k'^2 has no integer solution)."""
    for channels in (1, 2):
        side = math.isqrt(max(obs_dim - WINDOW_PREFIX, 0) // channels)
        if side >= 3 and side % 2 == 1 and WINDOW_PREFIX + channels * side * side == obs_dim:
            return channels, side
    raise ValueError(f"the conv encoder reads a 'local' or 'memory' observation (9 + c k^2 values, k odd), "
                     f"got {obs_dim} values")


CONV_CHANNELS = (16, 32)
"""Output channels of the window encoder's two convolutions (the second with stride 2)."""


def window_features(obs_dim: int) -> int:
    """Width of the window encoder's output: the 9 values before the window and the flattened second conv."""
    reduced = (window_layout(obs_dim)[1] + 1) // 2
    return WINDOW_PREFIX + CONV_CHANNELS[1] * reduced * reduced


class WindowConvEncoder(nn.Module):
    """A small conv net over the window of the "local" / "memory" observations, its features beside the 9 values
    before the window: conv 3x3 (16) -> ReLU -> conv 3x3 stride 2 (32) -> ReLU -> flatten.

    Why: the window is an image whose meaning (a wall beside me, a gap two cells up) does not depend on where in
    the window it lies; weights shared over positions learn it once instead of once per cell, as an MLP must."""

    def __init__(self, members: int, obs_dim: int) -> None:
        super().__init__()
        self.channels, self.side = window_layout(obs_dim)
        self.members = members
        self.conv1 = MemberConv2d(members, self.channels, CONV_CHANNELS[0])
        self.conv2 = MemberConv2d(members, CONV_CHANNELS[0], CONV_CHANNELS[1], stride=2)
        self.out_features = window_features(obs_dim)

    def init_member(self, k: int, generator: torch.Generator) -> None:
        self.conv1.init_member(k, generator)
        self.conv2.init_member(k, generator)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        members, batch = obs.shape[0], obs.shape[1]
        window = obs[..., WINDOW_PREFIX:].reshape(members, batch, self.channels, self.side, self.side)
        x = window.transpose(0, 1).reshape(batch, members * self.channels, self.side, self.side)
        x = torch.relu(self.conv2(torch.relu(self.conv1(x))))
        features = x.reshape(batch, members, -1).transpose(0, 1)
        return torch.cat([obs[..., :WINDOW_PREFIX], features], dim=-1)


class PlainWindowConvEncoder(nn.Module):
    """`WindowConvEncoder` of one network, in ``nn.Conv2d`` layers: ``obs [B, obs_dim] -> [B, out_features]``,
    the window read row-major per channel (``obs[:, 9:].reshape(B, channels, k, k)``), the features flattened
    channel-major after the 9 values before the window."""

    def __init__(self, obs_dim: int) -> None:
        super().__init__()
        self.channels, self.side = window_layout(obs_dim)
        self.conv1 = nn.Conv2d(self.channels, CONV_CHANNELS[0], 3, padding=1)
        self.conv2 = nn.Conv2d(CONV_CHANNELS[0], CONV_CHANNELS[1], 3, stride=2, padding=1)
        self.out_features = window_features(obs_dim)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        window = obs[:, WINDOW_PREFIX:].reshape(-1, self.channels, self.side, self.side)
        x = torch.relu(self.conv2(torch.relu(self.conv1(window))))
        return torch.cat([obs[:, :WINDOW_PREFIX], x.flatten(1)], dim=-1)


BatchedFactory = Callable[[int, int], nn.Module]
"""``(members, obs_dim) -> module``: exposes `out_features` and `init_member(k, generator)`, keeps every
parameter's member axis first, maps ``[K, B, obs_dim]`` to ``[K, B, out_features]`` without mixing members."""
PlainFactory = Callable[[int], nn.Module]
"""``obs_dim -> module``: exposes `out_features`, maps ``[B, obs_dim]`` to ``[B, out_features]``."""


@dataclass(frozen=True)
class Encoder:
    """One registered encoder: how the learner builds K members of it and how one member reads as plain torch."""

    batched: BatchedFactory
    plain: PlainFactory


ENCODERS: dict[str, Encoder] = {"flat": Encoder(FlatEncoder, PlainFlatEncoder),
                                "conv": Encoder(WindowConvEncoder, PlainWindowConvEncoder)}


def register_encoder(name: str, batched: BatchedFactory, plain: PlainFactory) -> None:
    """Make an encoder selectable as ``DQNConfig(encoder=name)``: `batched` for the learner, `plain` for the
    checkpoints' plain module (see the module doc for what each must do)."""
    ENCODERS[name] = Encoder(batched, plain)


def encoder(name: str) -> Encoder:
    """The encoder registered as `name`, or ValueError listing the registered ones."""
    if name not in ENCODERS:
        raise ValueError(f"unknown encoder {name!r}; registered: {', '.join(sorted(ENCODERS))}")
    return ENCODERS[name]
