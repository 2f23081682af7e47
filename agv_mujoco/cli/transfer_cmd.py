"""`agv transfer`: one policy on the same tasks in the grid and the physical world, compared episode by episode."""

from __future__ import annotations

import argparse
from pathlib import Path

from agv_mujoco.cli.common import (
    BASELINE_PREFIX,
    CLIError,
    add_acting_arguments,
    add_cell_size_argument,
    add_dynamic_argument,
    add_physics_arguments,
    add_progress_argument,
    add_seed_argument,
    check_paths,
    check_policy_fits,
    examples,
    load_map,
    load_planner,
    map_file,
    physics_overrides,
    positive_int,
    report_deprecated,
    show_progress,
    sized_map,
    user_errors,
)
from agv_mujoco.recording.cli_support import add_record_argument, check_profile, record_observers


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser(
        "transfer", help="run a policy in the grid and the MuJoCo world on the same tasks and compare them: "
                         "success, paths, where and why they diverge",
        description="Run one policy on the same tasks in the grid world and on the physical MuJoCo AGV and "
                    "compare them episode by episode (docs/explanation/transfer.md).",
        epilog=examples("agv transfer --policy policies/bper-paper10.pt --map paper-10 --tasks 50",
                        "agv transfer --policy policies/agv-generalist.pt --map mix:10-30 --task random "
                        "--set physics.localisation=odometry+scan",
                        "agv transfer --policy runs/p10/policy.pt --tasks 5 --record transfer.mcap --json t.json"))
    parser.add_argument("--policy", required=True,
                        help="policy.pt from agv train (trained on either world), policies/*.pt, or baseline:NAME "
                             "(the names of agv eval --policy; under the generalist preset's MDP), to set a "
                             "classical planner or an oracle beside a learned one on the same tasks")
    parser.add_argument("--map", default="paper-10", help="map spec (as for agv train), e.g. random:10x10")
    parser.add_argument("--tasks", type=positive_int, default=200, help="tasks, each run in both worlds")
    add_seed_argument(parser, "the tasks (task i is drawn from (seed, i) alone)")
    parser.add_argument("--task", choices=("fixed", "random"), default="random",
                        help="random: start and goal drawn among free cells; fixed: the map's own")
    add_acting_arguments(parser)
    add_physics_arguments(parser, "physics.localisation=odometry+scan (truth, floor_codes, "
                          "odometry, odometry+map, odometry+scan) physics.rangefinder_noise=0.2 (m) "
                          "physics.floor_friction=0.3 physics.wheel_torque_limit=4 (N m)")
    parser.add_argument("--max-steps", type=positive_int,
                        help="episode cap in moves in both worlds (default: the larger of the policy's own cap and "
                             "the map's default, as agv eval); a looping greedy episode costs the cap")
    parser.add_argument("--workers", type=positive_int, default=1, help="worker processes for the episodes")
    parser.add_argument("--json", type=Path, metavar="FILE.json",
                        help="write the full report (every episode, both worlds) here")
    add_cell_size_argument(parser)
    add_dynamic_argument(parser)
    add_progress_argument(parser)
    add_record_argument(parser)
    parser.set_defaults(func=run)


@user_errors
def run(args: argparse.Namespace) -> int:
    from agv_mujoco.core.atomic import atomic_write_json
    from agv_mujoco.runs.transfer import divergence_lines, summary_lines, transfer

    args.map = sized_map(args)
    policy_file = None if args.policy.startswith(BASELINE_PREFIX) else Path(args.policy)
    check_paths(inputs={"--policy": policy_file, "--map": map_file(args.map)},
                outputs={"--json": args.json, "--record": args.record})
    check_profile(args)
    if (args.record is not None or args.live is not None) and args.workers != 1:
        raise CLIError("--record and --live watch the episodes as they run: each needs --workers 1")
    if args.loop_memory and args.mode != "greedy":
        raise CLIError("--loop-memory is an option of greedy acting; drop it or use --mode greedy")
    physics, deprecated = physics_overrides(args)
    source = load_map(args.map, physical=True)  # a bad map is refused before the log is opened
    policy, loop_memory, _ = load_planner(args.policy, args.loop_memory, waits=source.dynamic is not None)
    if policy_file is not None:
        check_policy_fits(policy, args.map, policy_file)
    report_deprecated(args, deprecated)
    observers = record_observers(args, config={"policy": str(args.policy), "mdp": policy.mdp, "physics": physics},
                                 seeds={"transfer": args.seed}, world_namespaces=True)
    report = transfer(policy, args.map, tasks=args.tasks, seed=args.seed, mode=args.mode, task=args.task,
                      physics=physics, workers=args.workers, observers=observers, tau=args.tau,
                      loop_memory=loop_memory, max_steps=args.max_steps, progress=show_progress(args))
    report["settings"]["policy"] = args.policy
    print("\n".join(summary_lines(report) + divergence_lines(report)))
    if args.json is not None:
        atomic_write_json(args.json, report)
        print(f"wrote {args.json}")
    return 0
