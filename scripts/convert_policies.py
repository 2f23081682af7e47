"""Re-save policies in the current checkpoint format (torch state_dict, `agv-mujoco/dqn-policy/2`).

First-format files (a flat NumPy parameter vector) already load through `load_policy`, which converts them; this
writes the converted checkpoint so that plain ``torch.load`` users see a standard state_dict.  Each file goes to
OUT/<name> through a temporary name and a rename; with OUT the files' own folder it replaces them (the shipped
policies in policies/ were converted that way, their old bytes stay in git history).

    python scripts/convert_policies.py policies/*.pt --out policies
"""

from __future__ import annotations

from pathlib import Path

from agv_mujoco.agents import load_policy
from agv_mujoco.agents.policy import save_checkpoint
from agv_mujoco.cli import run_script
from agv_mujoco.cli.common import CLIError, OneLineParser, check_paths


def convert(src: Path, out_dir: Path) -> Path:
    policy = load_policy(src)
    dst = out_dir / src.name
    save_checkpoint(dst, policy.module.state_dict(), policy.module.spec, policy.config, policy.mdp, policy.tau,
                    policy.meta)  # atomic: replacing the source in place is safe, it is already in memory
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
