"""Planners among people and forklifts: every contender on the same unseen warehouses 20x30-50x50 with the same
moving obstacles (agv_mujoco.experiments.dynamic_set), one row each with success, collision rate (episodes with a
contact the AGV was at fault for), episodes where an obstacle ran into the standing AGV, near misses per 100 m,
time over the obstacle-free shortest path and timeouts.

    python scripts/figures/eval_dynamic.py [--policy runs/dyn/policy.pt] [--generalist policies/agv-generalist.pt]
        [--guarded runs/dyn/policy.pt] [--fields halt,directional] [--dynamic people=4,forklifts=1] [--tasks 200]
        [--slow-tasks 25] [--per-size 5] [--only NAME,...] [--sizes 20x30,30x30] [--json out.json]

--policy is the planner trained with moving obstacles, --generalist the one trained without (evaluated untouched).
--guarded (default: --policy) is evaluated under each protective field of --fields (`agents.protective_field`), one
row each, beside stop_wait and directional_wait: A* on the sensed static map under the same fields.
The random policy and the untrained network run to the episode cap on most tasks: they get --slow-tasks tasks per
size (the first ones of the same task stream).
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

from agv_mujoco.agents.presets import preset_mdp
from agv_mujoco.agents.protective_field import FIELD_RULES, GuardedPolicy, ProtectiveField
from agv_mujoco.cli import run_script
from agv_mujoco.cli.common import OneLineParser, check_paths, load_policy_file, positive_int, seed_value
from agv_mujoco.core.atomic import atomic_write_text
from agv_mujoco.envs.mdp import MDPConfig
from agv_mujoco.experiments.dynamic_set import BASELINE_ROWS, SIZES, contender, run
from agv_mujoco.maps.dynamic import parse_dynamic

SLOW = ("random", "untrained")
FUTURE_ROWS = ("oracle_seen", "oracle")
"""The rows that plan on the bodies' future trajectories, which only non-reactive obstacles have."""
COLUMNS = ("success", "collisions", "hit standing", "near/100 m", "time", "timeouts")


def row(report: dict) -> list[str]:
    d = report["dynamic"]
    near = "-" if d["near_misses_per_100m"] is None else f"{d['near_misses_per_100m']:.2f}"
    time_ratio = d["time_ratio"]["mean"]
    return [f"{d['success_rate']:.3f}", f"{d['collision_rate']:.3f}", f"{d['hit_while_standing_rate']:.3f}", near,
            "-" if time_ratio is None else f"{time_ratio:.2f}", str(d["timeouts"])]


def main() -> int:
    parser = OneLineParser(description=__doc__.splitlines()[0])
    parser.add_argument("--policy", type=Path, help="the planner trained with moving obstacles")
    parser.add_argument("--generalist", type=Path, default=Path("policies/agv-generalist.pt"),
                        help="the planner trained without them, evaluated untouched")
    parser.add_argument("--guarded", type=Path,
                        help="the planner driven under the protective fields (default: --policy)")
    parser.add_argument("--fields", default=",".join(FIELD_RULES),
                        help="comma-separated protective fields to drive --guarded under, one row each ('' for none)")
    parser.add_argument("--dynamic", default="people=4,forklifts=1", help="the moving obstacles (as agv --dynamic)")
    parser.add_argument("--tasks", type=positive_int, default=200, help="random tasks per size and contender")
    parser.add_argument("--slow-tasks", type=positive_int, default=25, help="tasks per size for random and untrained")
    parser.add_argument("--per-size", type=positive_int, default=5, help="layouts per size")
    parser.add_argument("--seed", type=seed_value, default=0)
    parser.add_argument("--only", default="", help="comma-separated rows to run (default: all)")
    parser.add_argument("--sizes", default=",".join(f"{r}x{c}" for r, c in SIZES),
                        help="comma-separated map sizes of the set, ROWSxCOLS (default: all four)")
    parser.add_argument("--json", type=Path, help="write every report's summary here")
    args = parser.parse_args()
    try:
        sizes = [tuple(int(v) for v in size.split("x", 1)) for size in args.sizes.split(",") if size]
    except ValueError:
        sizes = []
    if not sizes or any(len(size) != 2 for size in sizes):
        parser.error(f"--sizes: expected ROWSxCOLS,..., got {args.sizes!r}")
    fields = [rule for rule in args.fields.split(",") if rule]
    if unknown := [rule for rule in fields if rule not in FIELD_RULES]:
        parser.error(f"--fields: unknown field {unknown[0]!r}; choose among {', '.join(FIELD_RULES)}")
    args.guarded = args.guarded or args.policy
    check_paths(inputs={"--policy": args.policy, "--generalist": args.generalist, "--guarded": args.guarded},
                outputs={"--json": args.json})
    dynamic = parse_dynamic(args.dynamic)  # a ConfigError (a ValueError) is one line
    for flag, path in (("--policy", args.policy), ("--generalist", args.generalist), ("--guarded", args.guarded)):
        if path is not None and not path.is_file():
            print(f"eval_dynamic: {flag}: no such file {path}", file=sys.stderr)
            return 2
    mdp = MDPConfig(observation=preset_mdp("generalist").observation)
    learned = {}
    if args.policy is not None:
        learned["learned (trained with obstacles)"] = load_policy_file(args.policy)
    if args.generalist is not None:
        learned["generalist (untouched)"] = load_policy_file(args.generalist, "--generalist")
    guarded = {} if args.guarded is None else {rule: load_policy_file(args.guarded, "--guarded") for rule in fields}
    for policy in (*learned.values(), *guarded.values()):
        policy.mdp = {**policy.mdp, "max_steps": None}  # every row runs to the same episode cap
    rows = [(label, policy, False) for label, policy in learned.items()]
    rows += [(f"learned under the {rule} field", GuardedPolicy(policy, ProtectiveField(rule)), False)
             for rule, policy in guarded.items()]
    rows += [(name, *contender(name, mdp, learned.get("learned (trained with obstacles)")))
             for name in BASELINE_ROWS]
    only = {name.strip() for name in args.only.split(",") if name.strip()}
    if only:
        rows = [r for r in rows if r[0] in only or r[0].split(" ")[0] in only]
    if dynamic.reactive:
        print(f"eval_dynamic: no {' or '.join(FUTURE_ROWS)} row: a reactive crowd's future depends on the AGV",
              file=sys.stderr)
        rows = [r for r in rows if r[0] not in FUTURE_ROWS]
    results: dict[str, dict[str, dict]] = {}
    start = time.perf_counter()
    for rows_, cols in sizes:
        size = f"{rows_}x{cols}"
        for label, actor, memory in rows:
            tasks = args.slow_tasks if label in SLOW else args.tasks
            report = run(actor, rows_, cols, args.per_size, dynamic, tasks, args.seed, memory)
            report.pop("episodes")
            results.setdefault(label, {})[size] = report
            print(f"{size} {label}: {' / '.join(row(report))} ({time.perf_counter() - start:.0f} s)", file=sys.stderr,
                  flush=True)
    width = max(len(label) for label in results) + 2
    print(f"{'size':<7}{'planner':<{width}}" + "".join(f"{c:>14}" for c in COLUMNS))
    for rows_, cols in sizes:
        size = f"{rows_}x{cols}"
        for label in results:
            print(f"{size:<7}{label:<{width}}" + "".join(f"{c:>14}" for c in row(results[label][size])))
    print(f"{args.dynamic}, non-reactive={not dynamic.reactive}; collisions: share of episodes with a contact the "
          "AGV was at fault for; hit standing: share with an obstacle running into the standing AGV; time: steps "
          "(waits included) over the obstacle-free shortest path, successful episodes")
    if args.json is not None:
        atomic_write_text(args.json, json.dumps(results, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(run_script(main))
