"""Checkpoints (`policy.pt`, `state.pt`) and the `Policy` a trained learner becomes: its network plus its specs.

A checkpoint is a plain ``torch.save`` of a dict of tensors, numbers and strings, so
``torch.load(path, weights_only=True)`` reads it safely anywhere torch runs::

    {"format": "agv-mujoco/dqn-policy/3",
     "state_dict": {...},          # plain_module(spec).load_state_dict(state_dict, strict=True)
     "spec": {"obs_dim", "hidden", "n_actions", "dueling", "encoder", "actions"},
     "config": "<DQNConfig as JSON>", "mdp": "<MDPConfig as JSON>", "tau": float, "meta": "<JSON>",
     "learner_state": {...}}       # state.pt only: what `--resume` needs

The ``state_dict`` is that of the plain module (`agv_mujoco.agents.plain`): ``nn.Linear`` weights ``[out, in]``, no
member axis, so it loads into ordinary torch layers; a resume state's networks and Adam moments have the same
layout.  ``agv_mujoco.agents.load_policy(path)`` turns a checkpoint into a `Policy` that acts.  Older files are
converted on read: format 2 (the learner's batched layout, one member: ``trunk.0.weight [1, in, out]``) and format
1 (a flat NumPy parameter vector, written before the learner moved to torch).
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np
import torch

from agv_mujoco.agents.dqn import DQNConfig
from agv_mujoco.agents.exploration import masked, select_actions
from agv_mujoco.agents.network import NetSpec, QNetwork
from agv_mujoco.agents.plain import PlainQNetwork, plain_module
from agv_mujoco.agents.replay import MASK_FIELD
from agv_mujoco.core.atomic import atomic_write
from agv_mujoco.maps.layout import ACTION_NAMES, OBSTACLE

FORMAT = "agv-mujoco/dqn-policy/3"
BATCHED_FORMAT = "agv-mujoco/dqn-policy/2"
"""One member in the learner's batched layout; converted on read (`_convert_batched_format`)."""
OLD_FORMAT = "agv-mujoco/dqn-policy/1"
ACTIONS = ACTION_NAMES
ActMode = Literal["greedy", "softmax"]


@dataclass
class Policy:
    """A trained Q-network that acts. `module` is the plain module (`agv_mujoco.agents.plain`), the one a torch user
    loads the checkpoint into, so the project's Q-values are exactly theirs; `config` the learner's, `mdp` the MDP
    settings it was trained under (build the evaluation env with them), `tau` the final training temperature (the
    default for softmax acting)."""

    module: PlainQNetwork
    config: DQNConfig
    mdp: dict[str, Any]
    tau: float
    meta: dict[str, Any]
    actions: tuple[str, ...] = ACTIONS
    """The name of each output (a fleet policy's fifth is "wait")."""

    @property
    def spec(self) -> dict[str, Any]:
        """What the network expects and returns."""
        return self.module.spec.to_dict() | {"actions": list(self.actions)}

    @classmethod
    def of(cls, state_dict: dict[str, torch.Tensor], spec: NetSpec, config: DQNConfig, mdp: dict[str, Any],
           tau: float, meta: dict[str, Any], actions: Sequence[str] = ACTIONS) -> Policy:
        """A policy acting with the plain module of `spec` holding `state_dict` (a checkpoint's, or a learner
        member's `QNetwork.member_state_dict`)."""
        module = plain_module(spec)
        module.load_state_dict(state_dict, strict=True)
        return cls(module.eval().requires_grad_(False), config, mdp, tau, meta, tuple(actions))

    def q_values(self, obs: np.ndarray) -> np.ndarray:
        """Q for one observation ``(obs_dim,)`` or a batch ``(n, obs_dim)``; a `ValueError` for observations of
        another size (an env built without the policy's MDP settings, or a fleet policy on a single AGV)."""
        obs_dim = self.module.spec.obs_dim
        if np.shape(obs)[-1] != obs_dim:
            hint = ("it is a fleet policy: agv fleet --policy runs it" if "fleet_observation" in self.meta else
                    "build the env with the policy's MDP settings (`policy.mdp`)")
            raise ValueError(f"this policy takes {obs_dim}-D observations, got {np.shape(obs)[-1]}-D; {hint}")
        x = torch.from_numpy(np.asarray(obs, dtype=np.float32))
        with torch.no_grad():
            return self.module(x.reshape(-1, x.shape[-1])).numpy().reshape(*x.shape[:-1], -1)

    def allowed(self, action_mask: np.ndarray | None) -> np.ndarray | None:
        """The actions this policy may take, given the env's action mask (``info["action_mask"]``, ``(A,)`` or
        ``(n, A)`` bool): that mask for a policy trained with `mask_blocked`, None (all) for any other, which
        ignores it."""
        if not self.config.mask_blocked:
            return None
        if action_mask is None:
            raise ValueError("this policy was trained with mask_blocked: pass the env's action mask "
                             "(info['action_mask'], or env.action_masks()) so it acts as it learned")
        mask = np.asarray(action_mask, dtype=bool)
        n = self.module.spec.n_actions
        if mask.shape[-1] != n:  # an env with a wait the policy lacks (moving obstacles), or the other way round
            pad = np.zeros((*mask.shape[:-1], max(0, n - mask.shape[-1])), dtype=bool)
            mask = np.concatenate([mask[..., :n], pad], axis=-1)
        return mask

    def act(self, obs: np.ndarray, mode: ActMode = "greedy", rng: np.random.Generator | None = None,
            tau: float | None = None, action_mask: np.ndarray | None = None) -> int:
        """'greedy': argmax Q; 'softmax': a draw from softmax(Q / tau), tau defaulting to `self.tau`.  A policy
        trained with `mask_blocked` excludes the moves `action_mask` (the env's ``info["action_mask"]``) blocks, so
        it acts as it learned."""
        allowed = self.allowed(action_mask)
        return int(self.choose(self.q_values(obs)[None], None if allowed is None else allowed[None], mode,
                               None if rng is None else [rng], tau)[0])

    def choose(self, q: np.ndarray, allowed: np.ndarray | None, mode: ActMode = "greedy",
               rngs: Sequence[np.random.Generator] | None = None, tau: float | None = None) -> np.ndarray:
        """`act`'s rule on rows of Q-values ``[n, n_actions]`` (and allowed masks) already computed, row i drawing
        from ``rngs[i]``: batched evaluation computes Q for many episodes in one call and picks all their actions
        here (`agv_mujoco.agents.exploration.select_actions`)."""
        if mode == "greedy":
            return np.argmax(masked(q, allowed), axis=-1)
        if mode == "softmax":
            if rngs is None:
                raise ValueError("softmax acting needs a numpy Generator")
            return select_actions(q, rngs, [0.0] * len(q), [self.tau if tau is None else tau] * len(q), allowed)
        raise ValueError(f"mode must be 'greedy' or 'softmax', got {mode!r}")


def save_checkpoint(path: str | Path, state_dict: dict[str, torch.Tensor], spec: NetSpec, config: DQNConfig,
                    mdp: dict[str, Any], tau: float, meta: dict[str, Any], learner_state: dict | None = None,
                    actions: Sequence[str] = ACTIONS) -> None:
    """Write a policy file (the plain module's state_dict, `QNetwork.member_state_dict(k)`); `learner_state`
    (optimizer, buffer, rng...) is added for `--resume` and kept out of shipped policies to keep them small.
    `actions` names the network's outputs (a fleet policy adds "wait")."""
    if len(actions) != spec.n_actions:
        raise ValueError(f"{len(actions)} action names for a network with {spec.n_actions} outputs")
    payload: dict[str, Any] = {
        "format": FORMAT,
        "state_dict": {name: t.detach().clone().contiguous() for name, t in state_dict.items()},
        "spec": spec.to_dict() | {"actions": list(actions)},
        "config": json.dumps(config.to_dict()),
        "mdp": json.dumps(mdp),
        "tau": float(tau),
        "meta": json.dumps(meta),
    }
    if learner_state is not None:
        payload["learner_state"] = _to_torch(learner_state)
    with atomic_write(path, "wb") as fh:  # a kill mid-write leaves the previous file, never half of one
        torch.save(payload, fh)


def read_checkpoint(path: str | Path) -> dict[str, Any]:
    """The checkpoint's payload in the current format (older formats are converted); `learner_state` comes back as
    NumPy arrays and Python numbers."""
    try:
        payload = torch.load(path, weights_only=True)
    except FileNotFoundError:
        raise FileNotFoundError(2, "no such policy file", str(path)) from None
    except Exception as exc:  # torch raises assorted errors for files that are not checkpoints
        raise ValueError(f"{path} is not a policy checkpoint ({type(exc).__name__})") from None
    if isinstance(payload, dict) and payload.get("format") == OLD_FORMAT:
        payload = _convert_first_format(path, payload)
    if isinstance(payload, dict) and payload.get("format") == BATCHED_FORMAT:
        payload = _convert_batched_format(payload)
    if not isinstance(payload, dict) or payload.get("format") != FORMAT:
        raise ValueError(f"{path} is not an agv-mujoco policy (expected format {FORMAT})")
    if "learner_state" in payload:
        payload["learner_state"] = _to_numpy(payload["learner_state"])
    return payload


def _convert_batched_format(payload: dict[str, Any]) -> dict[str, Any]:
    """Format 2 held one member in the learner's batched layout (``[1, ...]``, weights ``[1, in, out]``, which is a
    one-member `QNetwork`'s own state_dict): each such dict (the policy, and a resume state's online and target
    networks and Adam moments) goes into a one-member network and comes out as the plain module's state_dict.
    A masking run's resume state also gets the next states' action masks its replay did not keep yet
    (`_next_masks_of_batched_format`)."""
    spec = NetSpec.from_dict(payload["spec"])

    def plain(state: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
        network = QNetwork(spec, members=1)
        network.load_state_dict(state)
        return network.member_state_dict(0)

    converted = payload | {"format": FORMAT, "state_dict": plain(payload["state_dict"])}
    if "learner_state" in payload:
        learner = dict(payload["learner_state"]["learner"])
        learner["online"], learner["target"] = plain(learner["online"]), plain(learner["target"])
        learner["optimizer"] = {key: plain(moments) for key, moments in learner["optimizer"].items()}
        if json.loads(payload["config"]).get("mask_blocked", False):
            learner["buffer"] = learner["buffer"] | {MASK_FIELD: _next_masks_of_batched_format(learner["buffer"],
                                                                                                spec.n_actions)}
        converted["learner_state"] = payload["learner_state"] | {"learner": learner}
    return converted


def _next_masks_of_batched_format(buffer: dict[str, torch.Tensor], n_actions: int) -> torch.Tensor:
    """A format-2 replay's next action masks, derived as that learner derived them: from the neighbour values
    E_0..E_3 at ``next_obs[:, 2:6]`` (every observation kind of those versions began with Eq. 2), the actions past
    the four moves (a fleet's wait) always allowed."""
    moves = buffer["next_obs"][:, 2:6] != OBSTACLE
    return torch.cat([moves, torch.ones(len(moves), n_actions - moves.shape[1], dtype=torch.bool)], dim=1)


def _convert_first_format(path: str | Path, payload: dict[str, Any]) -> dict[str, Any]:
    """Format 1 stored one flat float32 vector: per layer W (fan_in x fan_out, row-major) then b, which is exactly
    `MemberLinear`'s layout for one member, so it becomes a format-2 payload (converted on from there).  Its resume
    state (a NumPy Adam) has no torch counterpart: refused."""
    if "learner_state" in payload:
        raise ValueError(f"{path} is a resume state of the NumPy learner (format 1), which the torch learner cannot "
                         "continue; start the run again")
    spec = NetSpec.from_dict(payload["spec"])
    flat, offset, state = payload["params"], 0, {}
    sizes = [spec.obs_dim, *spec.hidden, spec.n_actions + 1 if spec.dueling else spec.n_actions]
    names = [f"trunk.{i}" for i in range(len(spec.hidden))] + ["head"]
    expected = sum(a * b + b for a, b in zip(sizes[:-1], sizes[1:], strict=True))
    if flat.numel() != expected:
        raise ValueError(f"{path}: {flat.numel()} parameters do not fit the network {spec} ({expected})")
    for name, fan_in, fan_out in zip(names, sizes[:-1], sizes[1:], strict=True):
        state[f"{name}.weight"] = flat[offset:offset + fan_in * fan_out].reshape(1, fan_in, fan_out).clone()
        offset += fan_in * fan_out
        state[f"{name}.bias"] = flat[offset:offset + fan_out].reshape(1, 1, fan_out).clone()
        offset += fan_out
    return {key: value for key, value in payload.items() if key != "params"} | {
        "format": BATCHED_FORMAT, "state_dict": state, "spec": spec.to_dict() | {"actions": list(ACTIONS)}}


def load_policy(path: str | Path) -> Policy:
    """The one documented call: a `Policy` from a `policy.pt` written by `agv train` (or shipped in policies/)."""
    payload = read_checkpoint(path)
    return Policy.of(payload["state_dict"], NetSpec.from_dict(payload["spec"]),
                     DQNConfig.from_dict(json.loads(payload["config"])), json.loads(payload["mdp"]),
                     float(payload["tau"]), json.loads(payload["meta"]), payload["spec"].get("actions", ACTIONS))


def _to_torch(value: Any) -> Any:
    """numpy arrays -> tensors, numpy scalars -> Python numbers, and the rng state's 128-bit ints -> strings, so that
    weights_only loading accepts the file."""
    if isinstance(value, np.ndarray):
        return torch.from_numpy(value.copy())
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, dict):
        return {k: _to_torch(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_to_torch(v) for v in value]
    if isinstance(value, int) and not isinstance(value, bool) and abs(value) >= 2 ** 63:
        return {"bigint": str(value)}
    return value


def _to_numpy(value: Any) -> Any:
    if isinstance(value, torch.Tensor):
        return value.numpy().copy()
    if isinstance(value, dict):
        if set(value) == {"bigint"}:
            return int(value["bigint"])
        return {k: _to_numpy(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_to_numpy(v) for v in value]
    return value
