"""The generalisation table: a learned policy beside every baseline on the held-out set (docs/results/generalist.md).

For each family (warehouse 10x10-50x50, random 20 % 10x10-30x30, U-traps, mazes) it prints the success rate and the
mean path length over the shortest one of: the learned policy greedy, the same with loop memory (which uses the
true cell), a uniform random policy, an untrained network of the same shape with loop memory, Bug2, the mapping
planner (A* on what the LiDAR has shown, replanned every step) and A* on the full map (the optimum).  Every column
faces the same layouts and tasks.

    python scripts/eval_generalist.py [--policy policies/agv-generalist.pt] [--tasks 200] [--per-size 10]
        [--families warehouse,random,utrap,maze] [--split held-out|validation] [--learned-only] [--json out.json]

Without --policy only the baselines run (under the generalist preset's MDP).  Every column runs to one cap, the larger
of the policy's own and the map's default, and says its localisation (the grid's exact cell).  `--split validation`
evaluates on the validation layouts (same families and sizes, other seeds), where training choices are made;
`--learned-only` runs only the learned policy's two columns, greedy and with loop memory (the baselines' columns do not
depend on the policy: they are the same for every policy of one observation kind and episode cap).
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

from agv_mujoco.agents import load_policy
from agv_mujoco.agents.presets import PRESET_MDP
from agv_mujoco.cli import run_script
from agv_mujoco.cli.common import OneLineParser, positive_int, seed_value
from agv_mujoco.envs.mdp import MDPConfig
from agv_mujoco.experiments.heldout import FAMILIES, SPLITS, contenders, evaluate_family, table


def main() -> int:
    parser = OneLineParser(description=__doc__.splitlines()[0])
    parser.add_argument("--policy", type=Path, help="the learned policy (policies/agv-generalist.pt)")
    parser.add_argument("--tasks", type=positive_int, default=200,
                        help="episodes per family and contender (default 200)")
    parser.add_argument("--per-size", type=positive_int, default=10, help="held-out layouts per map size (default 10)")
    parser.add_argument("--families", default=",".join(FAMILIES), help="comma-separated subset of the families")
    parser.add_argument("--seed", type=seed_value, default=0, help="the evaluation env's seed (draws the tasks)")
    parser.add_argument("--split", choices=tuple(SPLITS), default="held-out", help="which layouts (default held-out)")
    parser.add_argument("--learned-only", action="store_true", help="only the learned policy's columns (with --policy)")
    parser.add_argument("--json", type=Path, help="write every family's summary here")
    args = parser.parse_args()
    families = [f for f in args.families.split(",") if f]
    unknown = sorted(set(families) - set(FAMILIES))
    if unknown or args.tasks < 1 or args.per_size < 1:
        problem = f"unknown families {unknown}" if unknown else "--tasks and --per-size must be at least 1"
        print(f"eval_generalist: {problem}", file=sys.stderr)
        return 2
    if args.learned_only and args.policy is None:
        print("eval_generalist: --learned-only needs --policy", file=sys.stderr)
        return 2
    if args.policy is not None and not args.policy.is_file():
        print(f"eval_generalist: --policy: no such file {args.policy}", file=sys.stderr)
        return 2
    policy = load_policy(args.policy) if args.policy is not None else None
    # Every column under the policy's own MDP (or the generalist preset's), to one cap: the larger of the policy's
    # and the map's default (runs.evaluation.evaluation_cap).
    mdp = MDPConfig(**(policy.mdp if policy is not None else PRESET_MDP["generalist"]))
    results: dict[str, dict] = {}
    start = time.perf_counter()
    for family in families:
        results[family] = {}
        for label, actor, memory in contenders(policy, mdp)[:2 if args.learned_only else None]:
            report = evaluate_family(actor, family, args.tasks, args.seed, memory, args.per_size, split=args.split)
            report.pop("episodes")
            results[family][label] = report
        print(f"{family}: done ({time.perf_counter() - start:.0f} s)", file=sys.stderr, flush=True)
    print("\n".join(table(results, families)))
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        tmp = args.json.with_suffix(args.json.suffix + ".tmp")
        tmp.write_text(json.dumps(results, indent=1) + "\n")
        tmp.replace(args.json)
    return 0


if __name__ == "__main__":
    raise SystemExit(run_script(main))
