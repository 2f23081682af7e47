"""`agv eval`: a trained policy on a map spec, with the paper's statistics (Tables 2-3) and our loop accounting."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from agv_mujoco.cli.common import CLIError, add_acting_arguments, user_errors
from agv_mujoco.recording.cli_support import add_record_argument, record_observers


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser("eval", help="evaluate a policy: path-length statistics, completion rate, loops")
    parser.add_argument("--policy", required=True,
                        help="policy.pt from agv train, policies/*.pt, or baseline:NAME with NAME one of random, "
                             "untrained (with loop memory: uses the true cell), bug2, mapping (both use the true "
                             "cell), astar (uses the full map: the optimum)")
    parser.add_argument("--map", default="paper-10", help="map spec (as for agv train)")
    parser.add_argument("--tasks", type=int, default=500)
    parser.add_argument("--seed", type=int, default=0)
    add_acting_arguments(parser)
    parser.add_argument("--task", choices=("fixed", "random"), default="fixed",
                        help="fixed: the map's own start and goal (the paper); random: drawn among free cells")
    parser.add_argument("--world", choices=("grid", "mujoco"), default="grid")
    parser.add_argument("--json", type=Path, help="write the full report (with every episode) here")
    add_record_argument(parser)
    parser.set_defaults(func=run)


@user_errors
def run(args: argparse.Namespace) -> int:
    from agv_mujoco.evaluation import evaluate, summary_lines

    if args.tasks < 1:
        raise CLIError("--tasks must be at least 1")
    policy, loop_memory = _policy(args.policy, args.loop_memory)
    observers = record_observers(args, config={"policy": str(args.policy), "mdp": policy.mdp},
                                 seeds={"eval": args.seed})
    result = evaluate(policy, args.map, tasks=args.tasks, seed=args.seed, mode=args.mode, world=args.world,
                      task=args.task, observers=observers, tau=args.tau, loop_memory=loop_memory)
    result["policy"] = args.policy
    print("\n".join(summary_lines(result)))
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(result) + "\n")
        print(f"wrote {args.json}")
    return 0


def _policy(name: str, loop_memory: bool):
    """A policy file, or a baseline (`agv_mujoco.agents.baselines`) with the observation the generalist uses."""
    from agv_mujoco.agents import load_policy
    from agv_mujoco.agents.baselines import BASELINE_NAMES, make_baseline, untrained_policy
    from agv_mujoco.mdp import MDPConfig

    if not name.startswith("baseline:"):
        return load_policy(Path(name)), loop_memory
    baseline = name.partition(":")[2]
    if baseline not in BASELINE_NAMES:
        raise CLIError(f"--policy: unknown baseline {baseline!r}; choose one of {', '.join(BASELINE_NAMES)}")
    mdp = MDPConfig(observation="local")
    if baseline == "untrained":
        return untrained_policy(mdp), True
    if loop_memory:
        raise CLIError(f"--loop-memory: the {baseline} baseline has no Q-values to rank")
    return make_baseline(baseline, mdp), False
