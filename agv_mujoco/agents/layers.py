"""The batched layers every Q-network member is built from: K independent affine maps and K independent 3x3
convolutions, each in one torch call, and how one member's slice reads as the ordinary torch layer it is.

Every parameter has the member axis first (``[K, ...]``) and members never mix.  Each layer also says where member
k's entries of a parameter sit in the layout of the plain layer (`plain_view`: ``nn.Linear``'s ``weight [out, in]``
and ``bias [out]``, ``nn.Conv2d``'s ``weight [out, in, 3, 3]`` and ``bias [out]``), so a checkpoint holds plain
layers (`agv_mujoco.agents.plain`) while the learner keeps its batched ones.  A layer of a registered encoder that
holds parameters of its own provides `plain_names` and `plain_view` the same way.
"""

from __future__ import annotations

import math

import torch
from torch import nn

LANES = 16
"""Float32 SIMD width that fused Adam's CPU kernel steps through a tensor with (AVX-512; AVX2's 8 divides it)."""


class MemberLinear(nn.Module):
    """K independent affine maps: ``x [K, B, fan_in] -> x @ weight[k] + bias[k]`` in one `baddbmm`.

    The weight is stored ``[K, fan_in, fan_out]`` (the operand order of `baddbmm`, the transpose of ``nn.Linear``'s);
    member k is ``nn.Linear(fan_in, fan_out)`` with weight ``weight[k].T`` (`plain_view`).

    The bias is stored padded to whole `LANES` per member (`padded_bias`, the spare entries zero, never read, their
    gradient zero) and `bias` is the view of its first `fan_out` entries.  Why: fused Adam takes its SIMD lanes over
    a tensor and a scalar loop over the tail, and the two round differently, so a 4-action head's 4-element bias took
    the scalar path in a K = 1 run and the SIMD path in a K = 16 batch.  Padded, every member's slice fills whole
    lanes in any batch, so the whole default network gets one fused step and stays exact per member
    (`agv_mujoco.agents.dqn.FUSED_ALIGNMENT`).  The module's own state_dict holds the unpadded ``bias``."""

    plain_names = {"weight": "weight", "padded_bias": "bias"}
    """Parameter attribute -> its name in the plain ``nn.Linear``."""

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

    def plain_view(self, attribute: str, tensor: torch.Tensor, k: int) -> torch.Tensor:
        """Member k's entries of `tensor` (the parameter `attribute`, or a tensor shaped like it: Adam's moments) in
        ``nn.Linear``'s layout, as a view: the weight transposed to ``[fan_out, fan_in]``, the bias unpadded."""
        if attribute == "weight":
            return tensor[k].T
        return tensor[k, 0, :self.fan_out]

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
        """``weight`` and the unpadded ``bias`` (nn.Module's extension point): the batched state_dict the target
        network copies, and the layout of the version-2 checkpoints (`agv_mujoco.agents.policy`)."""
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


class MemberConv2d(nn.Module):
    """K independent 3x3 convolutions (padding 1) in one grouped `conv2d`: ``x [B, K * c_in, H, W] ->
    [B, K * c_out, H', W']``, member k's channels only ever meeting member k's kernels (groups = K).  Member k is
    ``nn.Conv2d(c_in, c_out, 3, stride, padding=1)`` with weight ``weight[k]`` and bias ``bias[k]``."""

    plain_names = {"weight": "weight", "bias": "bias"}

    def __init__(self, members: int, c_in: int, c_out: int, stride: int = 1) -> None:
        super().__init__()
        self.members, self.stride = members, stride
        self.weight = nn.Parameter(torch.zeros(members, c_out, c_in, 3, 3))
        self.bias = nn.Parameter(torch.zeros(members, c_out))

    def plain_view(self, attribute: str, tensor: torch.Tensor, k: int) -> torch.Tensor:
        """Member k's entries of `tensor` in ``nn.Conv2d``'s layout (the same, less the member axis)."""
        return tensor[k]

    def init_member(self, k: int, generator: torch.Generator) -> None:
        """nn.Conv2d's default bound, 1/sqrt(fan_in), from the member's own generator."""
        bound = 1.0 / math.sqrt(self.weight[0].numel() / self.weight.shape[1])
        with torch.no_grad():
            self.weight[k].uniform_(-bound, bound, generator=generator)
            self.bias[k].uniform_(-bound, bound, generator=generator)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        weight = self.weight.reshape(-1, *self.weight.shape[2:])
        return nn.functional.conv2d(x, weight, self.bias.reshape(-1), self.stride, 1, groups=self.members)
