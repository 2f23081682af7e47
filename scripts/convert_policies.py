"""Re-save policies in the current checkpoint format (`agv-mujoco/dqn-policy/3`: the plain module's state_dict).

`load_policy` reads every older format (2: the learner's batched layout, ``trunk.0.weight [1, in, out]``; 1: a flat
NumPy parameter vector) by converting it; this writes the converted checkpoint, so that plain ``torch.load`` users
get ``nn.Linear`` weights (`agv_mujoco.agents.plain_module`).  The weights are copied, not recomputed: read back,
a converted policy's network is the original's to the bit (checked before the file is put in place).  Each file
goes to OUT/<name> through a temporary name and a rename; with OUT the files' own folder it replaces them (the
shipped policies in policies/ were converted that way, their old bytes stay in git history).

    python scripts/convert_policies.py policies/*.pt --out policies
"""

from __future__ import annotations

import os
from pathlib import Path

import torch

from agv_mujoco.agents import load_policy
from agv_mujoco.agents.policy import save_checkpoint
from agv_mujoco.cli import run_script
from agv_mujoco.cli.common import CLIError, OneLineParser, check_paths


def convert(src: Path, out_dir: Path) -> Path:
    """Write `src` in the current format to `out_dir`, after checking that its network reads back unchanged."""
    policy = load_policy(src)
    dst = out_dir / src.name
    tmp = dst.with_name(f".{dst.name}.tmp")
    module = policy.module
    save_checkpoint(tmp, module.state_dict(), module.spec, policy.config, policy.mdp, policy.tau, policy.meta,
                    actions=policy.actions)
    again = load_policy(tmp).module.state_dict()
    if any(not torch.equal(tensor, again[name]) for name, tensor in module.state_dict().items()):
        tmp.unlink()
        raise CLIError(f"{src}: the converted network differs from the original; nothing written")
    os.replace(tmp, dst)
    return dst


def main() -> None:
    parser = OneLineParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("policies", nargs="+", type=Path, help="policy files to convert")
    parser.add_argument("--out", type=Path, required=True, help="folder for the converted files")
    args = parser.parse_args()
    if not args.out.is_dir():
        raise CLIError(f"--out {args.out} is not a folder")
    for src in args.policies:
        check_paths(inputs={"POLICY": src})
    for src in args.policies:
        print(f"{src} -> {convert(src, args.out)}")


if __name__ == "__main__":
    raise SystemExit(run_script(main))
