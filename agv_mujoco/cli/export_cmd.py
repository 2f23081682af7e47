"""`agv export`: a trained policy as an ONNX model (`agv_mujoco.agents.export`)."""

from __future__ import annotations

import argparse
from pathlib import Path

from agv_mujoco.cli.common import CLIError, user_errors


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser("export", help="write a trained policy's Q-network as ONNX (obs -> q_values)")
    parser.add_argument("--policy", type=Path, required=True, help="policy.pt from agv train or policies/")
    parser.add_argument("--onnx", type=Path, required=True, metavar="OUT.onnx", help="the ONNX file to write")
    parser.set_defaults(func=run)


@user_errors
def run(args: argparse.Namespace) -> int:
    if args.onnx.resolve() == args.policy.resolve():
        raise CLIError(f"--onnx {args.onnx} is the input policy; give another file name")
    if args.onnx.is_dir():
        raise CLIError(f"--onnx {args.onnx} is a directory; give a file name such as {args.onnx / 'policy.onnx'}")
    if not args.onnx.parent.is_dir():
        raise CLIError(f"--onnx {args.onnx}: the folder {args.onnx.parent} does not exist")
    try:
        import onnx  # noqa: F401
        import onnxscript  # noqa: F401
    except ImportError:
        raise CLIError("agv export needs onnx and onnxscript: pip install 'agv-mujoco[onnx]'") from None
    from agv_mujoco.agents import load_policy
    from agv_mujoco.agents.export import export_onnx

    policy = load_policy(args.policy)
    path = export_onnx(policy, args.onnx)
    spec = policy.spec
    print(f"{path}: input obs [batch, {spec['obs_dim']}] -> q_values [batch, {spec['n_actions']}] "
          f"({', '.join(spec['actions'])}); acting rules (tau {policy.tau:.3g}, mask_blocked "
          f"{policy.config.mask_blocked}) are in the model's metadata")
    return 0
