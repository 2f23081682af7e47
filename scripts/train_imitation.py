"""Teach the generalist the mapping planner's moves by DAgger (`agv_mujoco.runs.imitation`) and write the policy.

    python scripts/train_imitation.py --from policies/agv-generalist.pt --out runs/dagger \\
        [--map mix:10-30:traps:maze=0.4] [--task fixed] [--expert mapping|oracle|oracle_seen] [--iterations 4]
        [--episodes 200] [--epochs 4] [--memory-motion] [--seed 0]

Writes OUT/policy.pt (the project's policy format: `agv eval`, `agv transfer` and the held-out suite run it) and
OUT/dagger.json (one row per iteration: labels, the rollouts' success and path over shortest, the fit's loss, env
steps and seconds).  Then evaluate it beside every baseline with the held-out suite, e.g.
``agv eval --suite heldout --policy runs/dagger/policy.pt --split validation --learned-only``.
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import fields
from pathlib import Path

from agv_mujoco.agents import load_policy
from agv_mujoco.agents.policy import save_checkpoint
from agv_mujoco.cli import run_script
from agv_mujoco.cli.common import OneLineParser
from agv_mujoco.core.atomic import atomic_write_text
from agv_mujoco.runs.imitation import EXPERTS, DaggerConfig, dagger


def main() -> int:
    parser = OneLineParser(description=__doc__.splitlines()[0])
    parser.add_argument("--from", dest="start", type=Path, required=True, help="the policy to start from")
    parser.add_argument("--out", type=Path, required=True, help="folder for policy.pt and dagger.json")
    defaults = DaggerConfig()
    for f in fields(DaggerConfig):
        default = getattr(defaults, f.name)
        kind = {"action": argparse.BooleanOptionalAction} if isinstance(default, bool) else {"type": type(default)}
        if f.name == "expert":
            kind["choices"] = EXPERTS
        parser.add_argument(f"--{f.name.replace('_', '-')}", default=default, help=f"(default {default})", **kind)
    args = parser.parse_args()
    if not args.start.is_file():
        print(f"train_imitation: --from: no such file {args.start}", file=sys.stderr)
        return 2
    config = DaggerConfig(**{f.name: getattr(args, f.name) for f in fields(DaggerConfig)})
    start = load_policy(args.start)
    policy, rows = dagger(start, config, progress=lambda row: print(json.dumps(row), flush=True))
    args.out.mkdir(parents=True, exist_ok=True)
    save_checkpoint(args.out / "policy.pt", policy.module.state_dict(), policy.module.spec, policy.config,
                    policy.mdp, policy.tau, policy.meta, actions=policy.actions)
    atomic_write_text(args.out / "dagger.json", json.dumps({"from": str(args.start), "rows": rows}, indent=1) + "\n")
    print(f"wrote {args.out / 'policy.pt'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(run_script(main))
