"""The generalist on the physical AGV, on the held-out layouts: `agv transfer` per family, one table.

    python scripts/figures/transfer_generalist.py [--policy policies/agv-generalist.pt] [--tasks 200] [--per-size 10]
        [--set physics.localisation=odometry+scan ...] [--seed 0] [--workers 2] [--json out.json]

The tasks are spread evenly over the held-out families (warehouse 10-50, random 20 % 10-30, U-trap, maze; the
layouts of `agv_mujoco.experiments.heldout`, which no training run draws), each family with its own task rule
(random start and goal; a U-trap's own task); task i of a family depends on (seed, i) only.  Every episode runs to
the evaluation's cap in both worlds (the larger of the policy's and the map's default).  The table says the
localisation each world used: the grid's exact cell, the physical AGV's `--set physics.localisation=...`.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from agv_mujoco.agents import load_policy
from agv_mujoco.cli import run_script
from agv_mujoco.cli.common import OneLineParser, add_physics_arguments, physics_overrides
from agv_mujoco.core.atomic import atomic_write_text
from agv_mujoco.core.typed_config import ConfigError
from agv_mujoco.experiments.heldout import FAMILIES, SET, held_out_layouts
from agv_mujoco.maps.specs import LayoutSource
from agv_mujoco.runs.transfer import summarize, transfer

COLUMNS = ("success_grid", "success_mujoco", "identical_paths", "contacts", "timeouts", "failed_tasks",
           "estimate_error_mean_m", "estimate_error_max_m", "belief_off_map", "belief_in_shelf")


def main() -> int:
    parser = OneLineParser(description=__doc__.splitlines()[0])
    parser.add_argument("--policy", type=Path, default=Path("policies/agv-generalist.pt"))
    parser.add_argument("--tasks", type=int, default=200, help="tasks in all, spread evenly over the families")
    parser.add_argument("--per-size", type=int, default=10, help="held-out layouts per map size")
    parser.add_argument("--families", default=",".join(FAMILIES))
    add_physics_arguments(parser, "physics.localisation=odometry+scan")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--workers", type=int, default=1)
    parser.add_argument("--json", type=Path)
    args = parser.parse_args()
    families = [f for f in args.families.split(",") if f]
    if sorted(set(families) - set(FAMILIES)) or args.tasks < len(families) or not args.policy.is_file():
        print("transfer_generalist: bad --families, --tasks below one per family, or no --policy file",
              file=sys.stderr)
        return 2
    try:
        physics = physics_overrides(args)[0]
    except ConfigError as exc:
        print(f"transfer_generalist: {exc}", file=sys.stderr)
        return 2
    policy = load_policy(args.policy)
    reports, every = {}, []
    for k, family in enumerate(families):
        count = args.tasks // len(families) + (k < args.tasks % len(families))
        source = LayoutSource(f"held-out {family}", layouts=tuple(held_out_layouts(family, args.per_size)))
        report = transfer(policy, source, tasks=count, seed=args.seed, task=SET[family].task, physics=physics,
                          workers=args.workers)
        report["settings"]["map"] = source.spec
        reports[family] = report
        every += report["episodes"]
        print(f"{family}: {json.dumps({c: report['summary'][c] for c in COLUMNS})}", file=sys.stderr, flush=True)
    total = summarize(every, sum(r["summary"]["wall_s"] for r in reports.values()), args.workers)
    where = next(iter(reports.values()))["settings"]["localisation"]
    print(f"{args.policy} on the held-out layouts, {args.tasks} tasks, seed {args.seed}; physics "
          f"{physics or 'default'}; localisation grid {where['grid']}, mujoco {where['mujoco']}; cap "
          f"{next(iter(reports.values()))['settings']['cap_rule']}")
    print("| family | tasks | success grid / MuJoCo | identical paths | contacts | timeouts | failed | estimate error "
          "mean / max (m) | belief off map / in shelf |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    for name, s in [*((f, r["summary"]) for f, r in reports.items()), ("all", total)]:
        mean, worst = s["estimate_error_mean_m"], s["estimate_error_max_m"]
        error = "-" if mean is None else f"{mean:.4f} / {worst:.4f}"
        print(f"| {name} | {s['tasks']} | {s['success_grid']:.3f} / {s['success_mujoco']:.3f} | "
              f"{s['identical_paths']:.3f} | {s['contacts']} | {s['timeouts']} | {s['failed_tasks']} | {error} | "
              f"{s['belief_off_map']} / {s['belief_in_shelf']} |")
    if args.json is not None:
        atomic_write_text(args.json, json.dumps({"families": reports, "summary": total}, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(run_script(main))
