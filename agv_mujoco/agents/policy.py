"""Checkpoints (`policy.pt`) and the `Policy` a trained learner becomes: weights, config and the obs/action spec.

A checkpoint is a plain ``torch.save`` of tensors, numbers and strings, so ``torch.load(path, weights_only=True)``
reads it safely, and one call turns it into something that acts: ``policy = agv_mujoco.agents.load_policy(path)``.
Acting is a NumPy forward pass (~10 us), independent of torch.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np
import torch

from agv_mujoco.agents.dqn import DQNConfig, allowed_actions
from agv_mujoco.agents.exploration import masked, select_action
from agv_mujoco.agents.network import NetSpec, QNetwork
from agv_mujoco.atomic import atomic_write

FORMAT = "agv-mujoco/dqn-policy/1"
ActMode = Literal["greedy", "softmax"]


@dataclass
class Policy:
    """A trained Q-network that acts. `config` is the learner's, `mdp` the MDP settings it was trained under (build
    the evaluation env with them), `tau` the final training temperature (the default for softmax acting)."""

    network: QNetwork
    config: DQNConfig
    mdp: dict[str, Any]
    tau: float
    meta: dict[str, Any]

    @property
    def spec(self) -> dict[str, Any]:
        """What the network expects and returns."""
        s = self.network.spec
        return {"obs_dim": s.obs_dim, "n_actions": s.n_actions, "actions": ["up", "down", "left", "right"],
                "hidden": list(s.hidden), "dueling": s.dueling}

    def q_values(self, obs: np.ndarray) -> np.ndarray:
        return self.network.q_values(obs)

    def allowed(self, obs: np.ndarray) -> np.ndarray | None:
        """The actions this policy may take in `obs`: None (all) unless it was trained with `mask_blocked`."""
        return allowed_actions(obs) if self.config.mask_blocked else None

    def act(self, obs: np.ndarray, mode: ActMode = "greedy", rng: np.random.Generator | None = None,
            tau: float | None = None) -> int:
        """'greedy': argmax Q; 'softmax': a draw from softmax(Q / tau), tau defaulting to `self.tau`.  Blocked moves
        are excluded when the policy was trained with `mask_blocked`, so it acts as it learned."""
        if obs.shape[-1] != self.network.spec.obs_dim:
            raise ValueError(f"this policy takes {self.network.spec.obs_dim}-D observations, got {obs.shape[-1]}-D; "
                             "build the env with the policy's MDP settings (`policy.mdp`)")
        q = self.q_values(obs)
        allowed = self.allowed(obs)
        if mode == "greedy":
            return int(np.argmax(masked(q, allowed)))
        if mode == "softmax":
            if rng is None:
                raise ValueError("softmax acting needs a numpy Generator")
            return select_action(q, rng, 0.0, self.tau if tau is None else tau, allowed)
        raise ValueError(f"mode must be 'greedy' or 'softmax', got {mode!r}")


def save_checkpoint(path: str | Path, params: np.ndarray, spec: NetSpec, config: DQNConfig, mdp: dict[str, Any],
                    tau: float, meta: dict[str, Any], learner_state: dict | None = None) -> None:
    """Write a policy file; `learner_state` (optimizer, buffer, rng...) is added for `--resume` and kept out of
    shipped policies to keep them small."""
    payload: dict[str, Any] = {
        "format": FORMAT,
        "params": torch.from_numpy(params.copy()),
        "spec": {"obs_dim": int(spec.obs_dim), "hidden": [int(h) for h in spec.hidden],
                 "n_actions": int(spec.n_actions), "dueling": bool(spec.dueling)},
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
    try:
        payload = torch.load(path, weights_only=True)
    except FileNotFoundError:
        raise FileNotFoundError(2, "no such policy file", str(path)) from None
    except Exception as exc:  # torch raises assorted errors for files that are not checkpoints
        raise ValueError(f"{path} is not a policy checkpoint ({type(exc).__name__})") from None
    if not isinstance(payload, dict) or payload.get("format") != FORMAT:
        raise ValueError(f"{path} is not an agv-mujoco policy (expected format {FORMAT})")
    if "learner_state" in payload:
        payload["learner_state"] = _to_numpy(payload["learner_state"])
    return payload


def load_policy(path: str | Path) -> Policy:
    """The one documented call: a `Policy` from a `policy.pt` written by `agv train` (or shipped in policies/)."""
    payload = read_checkpoint(path)
    s = payload["spec"]
    spec = NetSpec(int(s["obs_dim"]), tuple(s["hidden"]), int(s["n_actions"]), bool(s["dueling"]))
    network = QNetwork(spec, payload["params"].numpy().copy())
    return Policy(network, DQNConfig.from_dict(json.loads(payload["config"])), json.loads(payload["mdp"]),
                  float(payload["tau"]), json.loads(payload["meta"]))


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
