"""`agv export`: a trained policy as an ONNX model (`agv_mujoco.agents.export`)."""

from __future__ import annotations

import argparse
from pathlib import Path

from agv_mujoco.cli.common import CLIError, check_paths, examples, load_policy_file, user_errors


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser(
        "export", help="write a trained policy's Q-network as ONNX (obs -> q_values)",
        description="Write a policy's Q-network as an ONNX model: input obs [batch, obs_dim], output "
                    "q_values [batch, 4] (up, down, left, right); tau, mask_blocked and the MDP settings go in "
                    "the model's metadata.",
        epilog=examples("agv export --policy policies/bper-paper10.pt --onnx bper-paper10.onnx",
                        "agv export --policy runs/p10/seed-3/policy.pt --onnx p10-seed3.onnx"))
    parser.add_argument("--policy", type=Path, required=True, help="policy.pt from agv train or policies/")
    parser.add_argument("--onnx", type=Path, required=True, metavar="OUT.onnx", help="the ONNX file to write")
    parser.set_defaults(func=run)


@user_errors
def run(args: argparse.Namespace) -> int:
    check_paths(inputs={"--policy": args.policy}, outputs={"--onnx": args.onnx})
    try:
        import onnx  # noqa: F401
        import onnxscript  # noqa: F401
    except ImportError:
        raise CLIError("agv export needs onnx and onnxscript: pip install 'agv-mujoco[onnx]'") from None
    from agv_mujoco.agents.export import export_onnx

    policy = load_policy_file(args.policy)
    path = export_onnx(policy, args.onnx)
    spec = policy.spec
    print(f"{path}: input obs [batch, {spec['obs_dim']}] -> q_values [batch, {spec['n_actions']}] "
          f"({', '.join(spec['actions'])}); acting rules (tau {policy.tau:.3g}, mask_blocked "
          f"{policy.config.mask_blocked}) are in the model's metadata")
    return 0
