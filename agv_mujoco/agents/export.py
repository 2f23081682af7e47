"""ONNX export of a trained policy: the Q-function ``obs [batch, obs_dim] -> q [batch, n_actions]``, the plain module
(`agv_mujoco.agents.plain`) traced to ONNX, its layers the checkpoint's.

The graph holds the network only; acting rules (greedy, softmax with the policy's tau, masking of blocked moves
for a `mask_blocked` policy) stay with the caller, and the model's metadata carries what they need: the action
names, tau, whether to mask, the MDP settings the observations must be built with.
"""

from __future__ import annotations

import json
import logging
import tempfile
import warnings
from pathlib import Path

import torch

from agv_mujoco.agents.policy import Policy
from agv_mujoco.core.atomic import atomic_write

OPSET = 18


def export_onnx(policy: Policy, path: str | Path) -> Path:
    """Write `policy`'s Q-network as one self-contained ONNX model with a dynamic batch axis (input ``obs``,
    output ``q_values``), atomically: an interrupted export never leaves a half file at `path`."""
    import onnx  # the `onnx` extra; imported here so the rest of the package does not need it

    path = Path(path)
    model = policy.module
    example = torch.zeros(2, policy.module.spec.obs_dim)  # not 1: torch.export would specialise a size-1 axis
    registry_log = logging.getLogger("torch.onnx._internal.exporter._registration")
    level = registry_log.level
    registry_log.setLevel(logging.ERROR)  # "torchvision is not installed" x4: nothing a user of this model needs
    try:
        with tempfile.TemporaryDirectory() as scratch, warnings.catch_warnings():
            warnings.simplefilter("ignore", FutureWarning)  # torch.export's own pytree deprecations, not ours
            raw = Path(scratch) / "model.onnx"  # the exporter may put the weights in a side file: keep it here
            torch.onnx.export(model, (example,), str(raw), input_names=["obs"], output_names=["q_values"],
                              dynamic_shapes=({0: torch.export.Dim("batch")},), opset_version=OPSET, verbose=False)
            proto = onnx.load(str(raw))  # weights included, from the side file if any
    finally:
        registry_log.setLevel(level)
    for key, value in {"actions": json.dumps(policy.spec["actions"]), "tau": repr(policy.tau),
                       "mask_blocked": json.dumps(policy.config.mask_blocked), "mdp": json.dumps(policy.mdp),
                       "algo": policy.config.algo}.items():
        entry = proto.metadata_props.add()
        entry.key, entry.value = key, value
    onnx.checker.check_model(proto)
    with atomic_write(path, "wb") as fh:  # one self-contained file, whole or not at all
        fh.write(proto.SerializeToString())
    return path
