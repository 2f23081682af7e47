"""The Q-network (Table 1: obs -> 128 -> 128 -> 128 -> 4, ReLU) as a `torch.nn.Module` holding K independent members.

Why K members in one module: the paper's experiments train many seeds of the same small network, and at batch 32
with 128 units a single update is framework overhead, not arithmetic.  Stacking the seeds' parameters along a
leading axis turns K updates into one batched matmul chain and one fused Adam step (measured: ~0.2 ms per learner
at K = 8 against ~0.8 ms for one eager update).  K = 1 is the single-run case and the shape a saved policy has.

Every parameter of every submodule has the member axis first (``[K, ...]``) and members never mix: member k's output
depends only on member k's parameters.  That is what lets a checkpoint take one member out (`member_state_dict`) and
put it back into any other batch (`load_member_state_dict`), and what keeps a seed's learning independent of the
seeds sharing its process.

Layout: ``encoder -> trunk (ReLU MLP) -> head``.  The encoder turns an observation batch ``[K, B, *obs_shape]`` into
features ``[K, B, F]``; it is chosen by name (`NetSpec.encoder`) from `ENCODERS`, so a conv or recurrent encoder is
one registered class (see "The encoder slot" in docs/explanation/learner.md for its contract).  Dueling (Wang et al.
2016) is a head with 1 + n_actions units (V, A_0..A_3) aggregated as Q = V + A - mean(A).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator
from dataclasses import dataclass

import torch
from torch import nn


@dataclass(frozen=True)
class NetSpec:
    """The shape of a Q-network: input size, encoder, hidden widths, number of actions, dueling head or not."""

    obs_dim: int = 6
    hidden: tuple[int, ...] = (128, 128, 128)
    n_actions: int = 4
    dueling: bool = False
    encoder: str = "flat"

    def to_dict(self) -> dict:
        return {"obs_dim": int(self.obs_dim), "hidden": [int(h) for h in self.hidden],
                "n_actions": int(self.n_actions), "dueling": bool(self.dueling), "encoder": str(self.encoder)}

    @classmethod
    def from_dict(cls, data: dict) -> NetSpec:
        return cls(int(data["obs_dim"]), tuple(int(h) for h in data["hidden"]), int(data["n_actions"]),
                   bool(data["dueling"]), str(data.get("encoder", "flat")))


LANES = 16
"""Float32 SIMD width that fused Adam's CPU kernel steps through a tensor with (AVX-512; AVX2's 8 divides it)."""


class MemberLinear(nn.Module):
    """K independent affine maps: ``x [K, B, fan_in] -> x @ weight[k] + bias[k]`` in one `baddbmm`.

    The bias is stored padded to whole `LANES` per member (`padded_bias`, the spare entries zero, never read, their
    gradient zero) and `bias` is the view of its first `fan_out` entries.  Why: fused Adam takes its SIMD lanes over
    a tensor and a scalar loop over the tail, and the two round differently, so a 4-action head's 4-element bias took
    the scalar path in a K = 1 run and the SIMD path in a K = 16 batch.  Padded, every member's slice fills whole
    lanes in any batch, so the whole default network gets one fused step and stays exact per member
    (`agv_mujoco.agents.dqn.FUSED_ALIGNMENT`).  The state_dict holds the unpadded ``bias`` (what a checkpoint, ONNX
    and other tools see)."""

    def __init__(self, members: int, fan_in: int, fan_out: int) -> None:
        super().__init__()
        self.fan_out = fan_out
        self.weight = nn.Parameter(torch.zeros(members, fan_in, fan_out))
        self.padded_bias = nn.Parameter(torch.zeros(members, 1, -(-fan_out // LANES) * LANES))

    @property
    def bias(self) -> torch.Tensor:
        if self.padded_bias.shape[-1] == self.fan_out:
            return self.padded_bias
        return self.padded_bias.narrow(-1, 0, self.fan_out)

    def init_member(self, k: int, generator: torch.Generator) -> None:
        """nn.Linear's default, U(-1/sqrt(fan_in), 1/sqrt(fan_in)) for weights and biases, drawn from the member's
        own generator so that a member's start does not depend on its batch-mates."""
        bound = 1.0 / math.sqrt(self.weight.shape[1])
        with torch.no_grad():
            self.weight[k].uniform_(-bound, bound, generator=generator)
            self.bias[k].uniform_(-bound, bound, generator=generator)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return torch.baddbmm(self.bias, x, self.weight)

    def _save_to_state_dict(self, destination: dict, prefix: str, keep_vars: bool) -> None:
        """``weight`` and the unpadded ``bias``, as an nn.Linear-like layer has them (nn.Module's extension point)."""
        destination[prefix + "weight"] = self.weight if keep_vars else self.weight.detach()
        destination[prefix + "bias"] = self.bias if keep_vars else self.bias.detach()

    def _load_from_state_dict(self, state_dict: dict, prefix: str, local_metadata: dict, strict: bool,
                              missing_keys: list, unexpected_keys: list, error_msgs: list) -> None:
        """Load ``weight`` and ``bias`` (the padding stays zero)."""
        with torch.no_grad():
            for name, own in (("weight", self.weight), ("bias", self.bias)):
                key = prefix + name
                if key not in state_dict:
                    missing_keys.append(key)
                elif state_dict[key].shape != own.shape:
                    error_msgs.append(f"size mismatch for {key}: copying a param with shape "
                                      f"{tuple(state_dict[key].shape)}, the model has {tuple(own.shape)}")
                else:
                    own.copy_(state_dict[key])


class FlatEncoder(nn.Module):
    """The identity on a flat observation vector (the paper's 6-D state): features are the observation."""

    def __init__(self, members: int, obs_dim: int) -> None:
        super().__init__()
        self.out_features = obs_dim

    def init_member(self, k: int, generator: torch.Generator) -> None:
        """No parameters."""

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return obs


class MemberConv2d(nn.Module):
    """K independent 3x3 convolutions (padding 1) in one grouped `conv2d`: ``x [B, K * c_in, H, W] ->
    [B, K * c_out, H', W']``, member k's channels only ever meeting member k's kernels (groups = K)."""

    def __init__(self, members: int, c_in: int, c_out: int, stride: int = 1) -> None:
        super().__init__()
        self.members, self.stride = members, stride
        self.weight = nn.Parameter(torch.zeros(members, c_out, c_in, 3, 3))
        self.bias = nn.Parameter(torch.zeros(members, c_out))

    def init_member(self, k: int, generator: torch.Generator) -> None:
        """nn.Conv2d's default bound, 1/sqrt(fan_in), from the member's own generator."""
        bound = 1.0 / math.sqrt(self.weight[0].numel() / self.weight.shape[1])
        with torch.no_grad():
            self.weight[k].uniform_(-bound, bound, generator=generator)
            self.bias[k].uniform_(-bound, bound, generator=generator)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        weight = self.weight.reshape(-1, *self.weight.shape[2:])
        return nn.functional.conv2d(x, weight, self.bias.reshape(-1), self.stride, 1, groups=self.members)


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


class WindowConvEncoder(nn.Module):
    """A small conv net over the window of the "local" / "memory" observations, its features beside the 9 values
    before the window: conv 3x3 (16) -> ReLU -> conv 3x3 stride 2 (32) -> ReLU -> flatten.

    Why: the window is an image whose meaning (a wall beside me, a gap two cells up) does not depend on where in
    the window it lies; weights shared over positions learn it once instead of once per cell, as an MLP must."""

    def __init__(self, members: int, obs_dim: int) -> None:
        super().__init__()
        self.channels, self.side = window_layout(obs_dim)
        self.members = members
        self.conv1 = MemberConv2d(members, self.channels, 16)
        self.conv2 = MemberConv2d(members, 16, 32, stride=2)
        reduced = (self.side + 1) // 2
        self.out_features = WINDOW_PREFIX + 32 * reduced * reduced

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


EncoderFactory = Callable[[int, int], nn.Module]
ENCODERS: dict[str, EncoderFactory] = {"flat": FlatEncoder, "conv": WindowConvEncoder}
"""Encoder name -> class called as ``cls(members, obs_dim)``.  The instance must expose `out_features` and
`init_member(k, generator)`, keep every parameter's member axis first, and map ``[K, B, obs_dim]`` to
``[K, B, out_features]`` without mixing members."""


def register_encoder(name: str, factory: EncoderFactory) -> None:
    """Make `factory` selectable as ``DQNConfig(encoder=name)``."""
    ENCODERS[name] = factory


def aggregate(out: torch.Tensor, dueling: bool) -> torch.Tensor:
    """Head output -> Q-values; for a dueling head Q = V + A - mean(A) (the mean makes V and A identifiable)."""
    if not dueling:
        return out
    adv = out[..., 1:]
    return out[..., :1] + adv - adv.mean(dim=-1, keepdim=True)


class QNetwork(nn.Module):
    """K members of ``encoder -> ReLU MLP -> (dueling) head``; ``forward([K, B, obs_dim]) -> [K, B, n_actions]``."""

    def __init__(self, spec: NetSpec, members: int = 1, seeds: list[int] | None = None) -> None:
        super().__init__()
        if spec.encoder not in ENCODERS:
            raise ValueError(f"unknown encoder {spec.encoder!r}; registered: {', '.join(sorted(ENCODERS))}")
        self.spec, self.members = spec, members
        self.encoder = ENCODERS[spec.encoder](members, spec.obs_dim)
        widths = [self.encoder.out_features, *spec.hidden]
        self.trunk = nn.ModuleList(MemberLinear(members, a, b) for a, b in zip(widths[:-1], widths[1:], strict=True))
        self.head = MemberLinear(members, widths[-1], spec.n_actions + 1 if spec.dueling else spec.n_actions)
        for k, seed in enumerate(seeds if seeds is not None else range(members)):
            self.init_member(k, torch.Generator().manual_seed(int(seed)))

    def init_member(self, k: int, generator: torch.Generator) -> None:
        for module in (self.encoder, *self.trunk, self.head):
            module.init_member(k, generator)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        # The layers' `forward` is called directly: at batch 32 nn.Module.__call__'s hook machinery costs as much as
        # a layer's arithmetic, and these modules never carry hooks.
        h = self.encoder(obs)
        for layer in self.trunk:
            h = torch.relu(layer.forward(h))
        return aggregate(self.head.forward(h), self.spec.dueling)

    def state_parameters(self) -> Iterator[tuple[str, nn.Parameter, int]]:
        """Each parameter with the state_dict entry it holds and how many entries of its last axis that entry has
        (a padded bias holds `fan_out` of them).  The learner saves Adam's moments under these names and shapes, so a
        resume file, like a policy, does not depend on the lane padding."""
        for module_name, module in self.named_modules():
            prefix = f"{module_name}." if module_name else ""
            for name, p in module.named_parameters(recurse=False):
                if isinstance(module, MemberLinear) and name == "padded_bias":
                    yield prefix + "bias", p, module.fan_out
                else:
                    yield prefix + name, p, p.shape[-1]

    def member_state_dict(self, k: int) -> dict[str, torch.Tensor]:
        """Member k alone, as the state_dict of a one-member network (every tensor ``[1, ...]``)."""
        return {name: t[k:k + 1].detach().clone() for name, t in self.state_dict().items()}

    def load_member_state_dict(self, k: int, state: dict[str, torch.Tensor]) -> None:
        """Put a one-member state_dict (from `member_state_dict` or a policy.pt) into slot k."""
        own = self.state_dict()
        missing, unexpected = sorted(set(own) - set(state)), sorted(set(state) - set(own))
        if missing or unexpected:
            raise ValueError(f"state_dict does not fit this network: missing {missing}, unexpected {unexpected}")
        with torch.no_grad():
            for name, tensor in own.items():
                tensor[k].copy_(state[name][0])


class SingleMember(nn.Module):
    """A one-member `QNetwork` seen as an ordinary Q-function ``[B, obs_dim] -> [B, n_actions]`` (ONNX export)."""

    def __init__(self, network: QNetwork) -> None:
        super().__init__()
        if network.members != 1:
            raise ValueError(f"expected a one-member network, got {network.members} members")
        self.network = network

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return self.network(obs.unsqueeze(0)).squeeze(0)
