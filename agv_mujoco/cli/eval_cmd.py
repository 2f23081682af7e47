"""`agv eval`: a trained policy on a map spec, with the paper's statistics (Tables 2-3) and our loop accounting."""

from __future__ import annotations

import argparse
from pathlib import Path

from agv_mujoco.cli.common import (
    BASELINE_PREFIX,
    CLIError,
    add_acting_arguments,
    add_cell_size_argument,
    add_dynamic_argument,
    add_progress_argument,
    add_seed_argument,
    check_paths,
    check_policy_fits,
    examples,
    load_map,
    load_planner,
    map_file,
    positive_int,
    show_progress,
    sized_map,
    user_errors,
)
from agv_mujoco.cli.eval_suite import SUITE_TASKS, add_suite_arguments, run_suite, suite_only_given
from agv_mujoco.recording.cli_support import add_record_argument, check_profile, record_observers

DEFAULT_MAP, DEFAULT_TASKS = "paper-10", 500


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser(
        "eval", help="evaluate a policy: path-length statistics, completion rate, loops",
        description="Run a trained policy (or a baseline) on a map spec and report the paper's statistics (Tables "
                    "2-3): success and completion rate, path lengths, their ratio to the optimum, and looped/bumped "
                    "failures; or, with --suite heldout, the generalisation table: the policy beside every baseline "
                    "on the held-out layouts.",
        epilog=examples("agv eval --policy policies/bper-paper10.pt --map paper-10 --tasks 500",
                        "agv eval --policy baseline:bug2 --map random:10x10 --task random --json bug2.json",
                        "agv eval --suite heldout --policy policies/agv-generalist.pt --json heldout.json"))
    parser.add_argument("--policy",
                        help="policy.pt from agv train, policies/*.pt, or baseline:NAME with NAME one of random, "
                             "untrained (with loop memory: uses the AGV's own cell), bug2, mapping (both use the "
                             "AGV's own cell), astar (uses the full map: the optimum); among moving obstacles "
                             "(--dynamic) also stop_wait, replan, reservations (the AGV's own cell and its LiDAR scan)")
    parser.add_argument("--like", type=Path, metavar="POLICY.pt",
                        help="with baseline:NAME: use this policy's MDP (observation, episode cap) and, for "
                             "untrained, its network and acting rules (default: the generalist preset's MDP)")
    parser.add_argument("--max-steps", type=positive_int,
                        help="episode cap for every planner (default: the larger of the policy's own cap and the "
                             "map's default)")
    parser.add_argument("--map", help=f"map spec (as for agv train; default: {DEFAULT_MAP})")
    parser.add_argument("--tasks", type=positive_int,
                        help=f"episodes to run (default: {DEFAULT_TASKS}; with --suite: {SUITE_TASKS} per family "
                             "and column)")
    add_seed_argument(parser, "the tasks and softmax acting")
    add_acting_arguments(parser)
    parser.add_argument("--task", choices=("fixed", "random"),
                        help="fixed: the map's own start and goal (the paper); random: drawn among free cells "
                             "(default: fixed)")
    parser.add_argument("--world", choices=("grid", "mujoco"),
                        help="grid, or mujoco: the physical AGV (about 20 ms per move; default: grid)")
    parser.add_argument("--json", type=Path, metavar="FILE.json",
                        help="write the full report (with every episode) here")
    add_cell_size_argument(parser)
    add_dynamic_argument(parser)
    parser.add_argument("--field", choices=("halt", "directional"),
                        help="drive the policy under the protective field, among moving obstacles (--dynamic): halt "
                             "while a sensed moving obstacle is within 2 cells (stop_wait's rule), or directional: "
                             "refuse only a move that ends within 2 cells of one; the field reads the LiDAR scan and "
                             "the AGV's own cell (default: no field)")
    add_progress_argument(parser)
    add_record_argument(parser)
    add_suite_arguments(parser)
    parser.set_defaults(func=run)


@user_errors
def run(args: argparse.Namespace) -> int:
    from agv_mujoco.core.atomic import atomic_write_json
    from agv_mujoco.envs.observers import EpisodeProgress
    from agv_mujoco.runs.evaluation import evaluate, summary_lines

    single = [flag for flag, value in (("--map", args.map), ("--task", args.task), ("--world", args.world),
                                       ("--cell-size", args.cell_size), ("--record", args.record),
                                       ("--live", args.live), ("--tau", args.tau), ("--like", args.like),
                                       ("--max-steps", args.max_steps), ("--dynamic", args.dynamic),
                                       ("--field", args.field))
              if value is not None]
    single += [flag for flag, given in (("--mode", args.mode != "greedy"), ("--loop-memory", args.loop_memory),
                                        ("--profile", args.profile != "foxglove")) if given]
    if args.suite is not None:
        return run_suite(args, single)
    if (flag := suite_only_given(args)) is not None:
        raise CLIError(f"{flag} is an option of the held-out suite; add --suite heldout")
    if args.policy is None:
        raise CLIError("--policy is needed: a policy file or baseline:NAME (or --suite heldout for the table)")
    args.map, args.task, args.world = args.map or DEFAULT_MAP, args.task or "fixed", args.world or "grid"
    args.tasks = args.tasks or DEFAULT_TASKS
    args.map = sized_map(args, physical=args.world == "mujoco")
    policy_file = None if args.policy.startswith(BASELINE_PREFIX) else Path(args.policy)
    if args.like is not None and policy_file is not None:
        raise CLIError("--like names the policy whose MDP a baseline takes; use it with --policy baseline:NAME")
    check_paths(inputs={"--policy": policy_file, "--like": args.like, "--map": map_file(args.map)},
                outputs={"--json": args.json, "--record": args.record})
    check_profile(args)
    if args.loop_memory and args.mode != "greedy":
        raise CLIError("--loop-memory is an option of greedy acting; drop it or use --mode greedy")
    source = load_map(args.map, physical=args.world == "mujoco")  # a bad map is refused before the log is opened
    policy, loop_memory, mdp_source = load_planner(args.policy, args.loop_memory, args.like,
                                                   waits=source.dynamic is not None)
    if policy_file is not None:
        check_policy_fits(policy, args.map, policy_file)
    if args.field is not None:
        policy = _guarded(policy, args, policy_file is None)
    observers = record_observers(args, config={"policy": str(args.policy), "mdp": policy.mdp},
                                 seeds={"eval": args.seed})
    if show_progress(args):
        observers.append(EpisodeProgress(args.tasks, f"eval {args.map}"))
    result = evaluate(policy, args.map, tasks=args.tasks, seed=args.seed, mode=args.mode, world=args.world,
                      task=args.task, observers=observers, tau=args.tau, loop_memory=loop_memory,
                      max_steps=args.max_steps)
    result["policy"] = args.policy
    result["mdp_from"] = mdp_source
    result["field"] = args.field
    field = "" if args.field is None else f" under the {args.field} protective field"
    print(f"policy        {args.policy}{field} (MDP of {mdp_source})")
    print("\n".join(summary_lines(result)))
    if args.json is not None:
        atomic_write_json(args.json, result)
        print(f"wrote {args.json}")
    return 0


def _guarded(policy, args: argparse.Namespace, baseline: bool):
    """The policy under the ``--field`` protective field (`agents.protective_field`), refused where it cannot run."""
    from agv_mujoco.agents.protective_field import GuardedPolicy, ProtectiveField
    from agv_mujoco.maps.specs import resolve

    if baseline:
        raise CLIError("--field guards a policy file; stop_wait is A* under the halt field already")
    if args.loop_memory:
        raise CLIError("--field: the guarded policy acts through the field, not through loop memory; drop one")
    if resolve(args.map).dynamic is None:
        raise CLIError("--field halts the AGV for moving obstacles: add --dynamic")
    try:
        return GuardedPolicy(policy, ProtectiveField(args.field))
    except ValueError as exc:  # an observation without a LiDAR scan
        raise CLIError(f"--field: {exc}") from None
