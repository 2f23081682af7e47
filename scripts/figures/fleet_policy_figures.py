"""The learned fleet policy beside its baselines (fleet results): warehouse-20x30, 8 AGVs, 1000 steps, seeds 0-4.

    python scripts/figures/fleet_policy_figures.py [--policy policies/fleet-heuristic-8.pt ...] [--agvs 8]
        [--steps 1000]

Rows: prioritised planning and PIBT (classical, centralised), ``inheritance`` (the execution rules alone: the same
observation and decentralised acting, no network), random moves, an untrained network with the same
observation and acting (greedy, blocked moves masked, may wait, the execution rules on), and every `--policy` file
twice: with the execution rules (`agv_mujoco.fleet.planners.execution_rules`: the right of way and unjamming, what
``agv fleet --policy`` runs) and the network alone (``--execution network``).  The fleet observation holds the map's
shortest-path distance field (`agv_mujoco.fleet.observation`), so the learned and untrained rows use the map; the
task time column's denominator is the optimum, the single-AGV shortest path.  ``--first-seed`` moves the seeds
(the rules were chosen on seeds 1000-1007, never on the evaluation's 0-4).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from agv_mujoco.agents import DQNLearner, load_policy
from agv_mujoco.cli import run_script
from agv_mujoco.cli.common import OneLineParser, check_paths, positive_int, seed_value
from agv_mujoco.core.atomic import atomic_write_text
from agv_mujoco.fleet import LearnedPlanner, make_planner, run_grid
from agv_mujoco.fleet.conflicts import N_FLEET_ACTIONS
from agv_mujoco.fleet.observation import FLEET_OBS_DIM
from agv_mujoco.fleet.planners.execution_rules import NO_RULES
from agv_mujoco.fleet.training import fleet_learner_config, policy_of
from agv_mujoco.maps.specs import load_named


def changed_by_rules(reports: list[dict]) -> str:
    """'a + b of c (p %)' summed over runs with the execution rules on, '–' for a row without them."""
    counts = [r["execution_rules"]["changed_actions"] for r in reports if "execution_rules" in r]
    if not counts or not (reports[0]["execution_rules"]["right_of_way"] or reports[0]["execution_rules"]["patience"]):
        return "–"
    right, unjam, total = (sum(c[k] for c in counts) for k in ("right_of_way", "unjam", "agv_steps"))
    return f"{right} + {unjam} of {total} ({100.0 * (right + unjam) / total:.2f} %)"


def main() -> None:
    parser = OneLineParser(description=__doc__.splitlines()[0])
    parser.add_argument("--map", default="warehouse-20x30")
    parser.add_argument("--agvs", type=positive_int, default=8)
    parser.add_argument("--steps", type=positive_int, default=1000)
    parser.add_argument("--seeds", type=positive_int, default=5)
    parser.add_argument("--first-seed", type=seed_value, default=0)
    parser.add_argument("--policy", type=Path, action="append", default=[], help="a fleet policy file (repeatable)")
    parser.add_argument("--json", type=Path)
    args = parser.parse_args()
    check_paths(outputs={"--json": args.json})
    for policy in args.policy:
        check_paths(inputs={"--policy": policy})
    layout = load_named(args.map)
    untrained = policy_of(DQNLearner(fleet_learner_config(), FLEET_OBS_DIM, N_FLEET_ACTIONS, 0))
    rows = [("prioritised", lambda: make_planner("prioritised")), ("pibt", lambda: make_planner("pibt")),
            ("inheritance (the execution rules alone, no network)", lambda: make_planner("inheritance")),
            ("random", lambda: make_planner("random")),
            ("untrained network, same observation and acting (seed 0)", lambda: LearnedPlanner(untrained))]
    for path in args.policy:
        policy = load_policy(path)
        rows.append((f"learned ({path.name}) + execution rules", lambda policy=policy: LearnedPlanner(policy)))
        rows.append((f"learned ({path.name}), network alone", lambda policy=policy: LearnedPlanner(policy, NO_RULES)))
    seeds = range(args.first_seed, args.first_seed + args.seeds)
    print(f"{args.map}, {args.agvs} AGVs, {args.steps} steps, seeds {seeds[0]}-{seeds[-1]}; mean ± std over seeds, "
          "collisions and deadlocks summed; global deadlocks and actions changed by the execution rules summed")
    print("| planner | tasks / 100 steps | x prioritised | conflicts / 1000 AGV-steps | collisions | deadlocks "
          "| global deadlocks | task time / shortest | actions changed by the rules (right of way + unjam) "
          "| tasks / 100 steps per seed |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    out, reference = [], None
    for label, build in rows:
        reports = [run_grid(layout, args.agvs, build(), args.steps, seed=s).report for s in seeds]
        throughput = np.array([r["throughput_per_100_steps"] for r in reports])
        reference = throughput.mean() if reference is None else reference
        conflicts = sum(r["collisions"]["total"] for r in reports)
        rate = 1000.0 * conflicts / (args.seeds * args.steps * args.agvs)
        ratios = [r["mean_task_time_ratio"] for r in reports if r["mean_task_time_ratio"] is not None]
        print(f"| {label} | {throughput.mean():.2f} ± {throughput.std():.2f} | {throughput.mean() / reference:.3f} | "
              f"{rate:.2f} | {conflicts} | {sum(r['deadlocks'] for r in reports)} | "
              f"{sum(r['global_deadlocks'] for r in reports)} | {np.mean(ratios) if ratios else float('nan'):.3f} | "
              f"{changed_by_rules(reports)} | {', '.join(f'{t:.1f}' for t in throughput)} |", flush=True)
        out.append({"planner": label, "runs": reports})
    if args.json is not None:
        atomic_write_text(args.json, json.dumps(out) + "\n")


if __name__ == "__main__":
    raise SystemExit(run_script(main))
