"""The Q-network (Table 1: obs -> 128 -> 128 -> 128 -> 4, ReLU) as a `torch.nn.Module` holding K independent members.

Why K members in one module: the paper's experiments train many seeds of the same small network, and at batch 32
with 128 units a single update is framework overhead, not arithmetic.  Stacking the seeds' parameters along a
leading axis turns K updates into one batched matmul chain and one fused Adam step (measured: ~0.2 ms per learner
at K = 8 against ~0.8 ms for one eager update).  K = 1 is the single-run case.

Every parameter of every submodule has the member axis first (``[K, ...]``) and members never mix: member k's output
depends only on member k's parameters.  That is what lets a checkpoint take one member out (`member_state_dict`:
the state_dict of the plain module, `agv_mujoco.agents.plain`) and put it back into any other batch
(`load_member_state_dict`), and what keeps a seed's learning independent of the seeds sharing its process.

Layout: ``encoder -> trunk (ReLU MLP) -> head``.  The encoder turns an observation batch ``[K, B, *obs_shape]`` into
features ``[K, B, F]``; it is chosen by name (`NetSpec.encoder`) from `agv_mujoco.agents.encoders.ENCODERS`, so a
conv or recurrent encoder is one registered pair of classes (see "The encoder slot" in docs/explanation/learner.md
for its contract).  Dueling (Wang et al. 2016) is a head with 1 + n_actions units (V, A_0..A_3) aggregated as
Q = V + A - mean(A).
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass

import torch
from torch import nn

from agv_mujoco.agents.encoders import encoder
from agv_mujoco.agents.layers import MemberLinear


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
    def from_dict(cls, data: Mapping) -> NetSpec:
        """From `to_dict`'s keys (a checkpoint's ``spec``; other keys, such as its ``actions``, are ignored)."""
        return cls(int(data["obs_dim"]), tuple(int(h) for h in data["hidden"]), int(data["n_actions"]),
                   bool(data["dueling"]), str(data.get("encoder", "flat")))

    @property
    def head_units(self) -> int:
        """Outputs of the last layer: n_actions, or V and n_actions advantages for a dueling head."""
        return self.n_actions + 1 if self.dueling else self.n_actions


def aggregate(out: torch.Tensor, dueling: bool) -> torch.Tensor:
    """Head output -> Q-values; for a dueling head Q = V + A - mean(A) (the mean makes V and A identifiable)."""
    if not dueling:
        return out
    adv = out[..., 1:]
    return out[..., :1] + adv - adv.mean(dim=-1, keepdim=True)


PlainView = Callable[[torch.Tensor, int], torch.Tensor]
"""``(tensor shaped like a parameter, member k) -> member k's entries in the plain layer's layout`` (a view)."""


class QNetwork(nn.Module):
    """K members of ``encoder -> ReLU MLP -> (dueling) head``; ``forward([K, B, obs_dim]) -> [K, B, n_actions]``."""

    def __init__(self, spec: NetSpec, members: int = 1, seeds: list[int] | None = None) -> None:
        super().__init__()
        self.spec, self.members = spec, members
        self.encoder = encoder(spec.encoder).batched(members, spec.obs_dim)
        widths = [self.encoder.out_features, *spec.hidden]
        self.trunk = nn.ModuleList(MemberLinear(members, a, b) for a, b in zip(widths[:-1], widths[1:], strict=True))
        self.head = MemberLinear(members, widths[-1], spec.head_units)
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

    def plain_parameters(self) -> Iterator[tuple[str, nn.Parameter, PlainView]]:
        """Each parameter with its name in the plain module's state_dict and the view that reads member k's entries
        of it (or of a tensor shaped like it: the learner saves Adam's moments this way, so a resume file, like a
        policy, holds plain layouts and no lane padding)."""
        for module_name, module in self.named_modules():
            prefix = f"{module_name}." if module_name else ""
            for attribute, p in module.named_parameters(recurse=False):
                if not hasattr(module, "plain_view"):
                    raise TypeError(f"{prefix}{attribute}: a layer with parameters needs plain_names and plain_view "
                                    "(agv_mujoco.agents.layers) to be saved as a plain module")
                yield (prefix + module.plain_names[attribute], p,
                       lambda tensor, k, view=module.plain_view, attribute=attribute: view(attribute, tensor, k))

    def member_state_dict(self, k: int) -> dict[str, torch.Tensor]:
        """Member k alone, as the state_dict of the plain module (`agv_mujoco.agents.plain.plain_module`): what a
        policy.pt holds."""
        return {name: view(p.detach(), k).contiguous().clone() for name, p, view in self.plain_parameters()}

    def load_member_state_dict(self, k: int, state: Mapping[str, torch.Tensor]) -> None:
        """Put a plain module's state_dict (from `member_state_dict` or a policy.pt) into slot k."""
        parameters = list(self.plain_parameters())
        own = {name for name, _, _ in parameters}
        missing, unexpected = sorted(own - set(state)), sorted(set(state) - own)
        if missing or unexpected:
            raise ValueError(f"state_dict does not fit this network: missing {missing}, unexpected {unexpected}")
        with torch.no_grad():
            for name, p, view in parameters:
                target = view(p, k)
                if tuple(state[name].shape) != tuple(target.shape):
                    raise ValueError(f"state_dict does not fit this network: {name} has shape "
                                     f"{tuple(state[name].shape)}, the network {tuple(target.shape)}")
                target.copy_(state[name])
