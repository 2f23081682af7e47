"""`agv eval --suite heldout`: the generalisation table, a policy beside every baseline on the held-out layouts
(`agv_mujoco.experiments.heldout`): per family (warehouse 10x10-50x50, random 20 % 10x10-30x30, U-traps, mazes) the
success rate and mean path over the shortest of the learned policy greedy, the same with loop memory (which uses the
true cell), a uniform random policy, an untrained network of the same shape with loop memory, Bug2, the mapping
planner and A* on the full map (the optimum), every column on the same layouts and tasks."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from agv_mujoco.cli.common import CLIError, check_paths, load_policy_file, positive_int, show_progress

SUITES = ("heldout",)
SUITE_TASKS = 200
"""Episodes per family and column by default (a single evaluation's default is 500)."""


def families(text: str) -> list[str]:
    """argparse type: a comma-separated subset of the held-out families."""
    from agv_mujoco.experiments.heldout import FAMILIES

    chosen = [name for name in text.split(",") if name]
    unknown = sorted(set(chosen) - set(FAMILIES))
    if not chosen or unknown:
        raise argparse.ArgumentTypeError(f"expected families from {', '.join(FAMILIES)}, got {text!r}")
    return chosen


def add_suite_arguments(parser: argparse.ArgumentParser) -> None:
    from agv_mujoco.experiments.heldout import FAMILIES, SPLITS

    group = parser.add_argument_group("the held-out suite (--suite heldout)")
    group.add_argument("--suite", choices=SUITES,
                       help="instead of one map: the generalisation table, the policy (optional: without it, the "
                            "baselines alone) beside every baseline on the held-out layouts")
    group.add_argument("--families", type=families, metavar="LIST",
                       help=f"comma-separated families (default: {','.join(FAMILIES)})")
    group.add_argument("--per-size", type=positive_int, metavar="N", help="layouts per map size (default: 10)")
    group.add_argument("--split", choices=tuple(SPLITS),
                       help="held-out: the reported layouts; validation: the same families and sizes on other "
                            "layouts, where training choices are made (default: held-out)")
    group.add_argument("--learned-only", action="store_true",
                       help="only the policy's two columns (the baselines' do not depend on the policy)")


SUITE_ONLY = ("--families", "--per-size", "--split", "--learned-only")


def suite_only_given(args: argparse.Namespace) -> str | None:
    """The first suite option given without --suite, if any."""
    return next((flag for flag in SUITE_ONLY if getattr(args, flag.lstrip("-").replace("-", "_"))), None)


def run_suite(args: argparse.Namespace, not_for_suite: list[str]) -> int:
    """The table on stdout (and --json); `not_for_suite` are the single-evaluation flags the user gave, refused."""
    from agv_mujoco.core.atomic import atomic_write_json
    from agv_mujoco.experiments.heldout import FAMILIES, evaluate_suite, table

    if not_for_suite:
        raise CLIError(f"{not_for_suite[0]}: the held-out suite has its own layouts, tasks and acting (the policy "
                       "greedy and with loop memory, beside every baseline)")
    if args.policy is not None and args.policy.startswith("baseline:"):
        raise CLIError("--policy: the held-out suite runs every baseline already; give a policy file, or none for "
                       "the baselines alone")
    if args.learned_only and args.policy is None:
        raise CLIError("--learned-only needs --policy")
    policy_file = Path(args.policy) if args.policy is not None else None
    check_paths(inputs={"--policy": policy_file}, outputs={"--json": args.json})
    policy = load_policy_file(policy_file) if policy_file is not None else None
    chosen = args.families or list(FAMILIES)
    start = time.perf_counter()

    def done(family: str) -> None:
        if show_progress(args):
            print(f"{family}: done ({time.perf_counter() - start:.0f} s)", file=sys.stderr, flush=True)

    results = evaluate_suite(policy, chosen, args.tasks or SUITE_TASKS, args.seed, args.per_size or 10,
                             args.split or "held-out", args.learned_only, on_family=done)
    print("\n".join(table(results, chosen)))
    if args.json is not None:
        atomic_write_json(args.json, results, indent=1)
        print(f"wrote {args.json}")
    return 0
