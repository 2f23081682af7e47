"""`agv fleet`: N AGVs with lifelong tasks on one map, driven by a named planner or a policy file on every AGV."""

from __future__ import annotations

import argparse
from pathlib import Path

from agv_mujoco.cli import fleet_guidance_cmd, fleet_train_cmd
from agv_mujoco.cli.common import (
    CLIError,
    OneLineParser,
    add_dynamic_argument,
    add_physics_arguments,
    add_seed_argument,
    check_paths,
    choice_argument,
    dynamic_map,
    examples,
    load_map,
    load_policy_file,
    map_file,
    physics_overrides,
    positive_int,
    report_deprecated,
    require_rendering,
    user_errors,
)
from agv_mujoco.recording.cli_support import add_profile_argument, check_profile
from agv_mujoco.worlds.mujoco.config import PhysicsConfig

WORLDS = ("grid", "mujoco")


def register(sub: argparse._SubParsersAction) -> None:
    from agv_mujoco.fleet import PLANNERS, TASK_KINDS
    from agv_mujoco.fleet.planners import EXECUTIONS

    parser = sub.add_parser(
        "fleet", help="a fleet of AGVs with lifelong tasks: throughput, conflicts, deadlocks",
        description="Run N AGVs on one map, each with its own lifelong task stream, planned by a classical planner "
                    "or by a policy on every AGV, and report throughput, collisions, deadlocks, task "
                    "times against the shortest path and planner time (docs/explanation/fleet.md). With --world "
                    "mujoco the grid plan is executed by physical AGVs through the visit-order layer. `agv fleet "
                    "train` trains the fleet policy.",
        epilog=examples("agv fleet --map warehouse-20x30 --agvs 16 --planner pibt --steps 1000 --json fleet.json",
                        "agv fleet --agvs 8 --policy policies/fleet-heuristic-8.pt --steps 1000",
                        "agv fleet --agvs 8 --steps 200 --world mujoco --set physics.odometry=true --record fleet.mcap "
                        "--profile ros2"))
    parser.add_argument("--map", default="warehouse-20x30", help="map spec (a generator spec draws one layout)")
    parser.add_argument("--agvs", type=positive_int, default=8, help="number of AGVs")
    how = parser.add_mutually_exclusive_group()
    how.add_argument("--planner", **choice_argument(PLANNERS, "a registered planner (default: prioritised)"))
    how.add_argument("--policy", type=Path, help="a policy.pt run on every AGV (decentralised): a fleet policy "
                     "(policies/fleet-heuristic-8.pt, it uses the map) or a single-AGV one; or a guidance graph "
                     "for PIBT (policies/guidance-pibt.pt)")
    parser.add_argument("--execution", choices=EXECUTIONS,
                        help="how a fleet policy's moves are executed: rules (default: the greedy choice with the "
                             "right of way and unjamming, decentralised), shield (PIBT ranks every AGV's moves by "
                             "the network's values, CS-PIBT: collision-free, centralised) or network (the greedy "
                             "choice alone); docs/explanation/fleet.md")
    parser.add_argument("--steps", type=positive_int, default=1000,
                        help="plan steps (every AGV moves one cell or waits once per step)")
    parser.add_argument("--world", choices=WORLDS, default="grid",
                        help="grid, or mujoco: the plan executed by physical AGVs (seconds per AGV move)")
    add_physics_arguments(parser, "physics.odometry=true (--world mujoco: every AGV's "
                          "physical-world settings; with odometry the fleet re-localises against the map, "
                          "physics.map_ranging=false turns it off)")
    parser.add_argument("--tasks", choices=TASK_KINDS, default="shelves",
                        help="shelves: shelf face -> dock -> shelf face ...; uniform: any free cell")
    parser.add_argument("--task-file", type=Path, metavar="FILE.json",
                        help="the starts and goal lists of a benchmark (agv bench fleet --write-tasks) instead of "
                             "--tasks; --agvs is then the file's count")
    parser.add_argument("--rotations", action="store_true",
                        help="execute closed rotations of AGVs (POGEMA's rule; a physical fleet cannot)")
    add_dynamic_argument(parser)
    add_seed_argument(parser, "the starts, every task stream and the planners' tie-breaks")
    parser.add_argument("--json", type=Path, metavar="FILE.json", help="write the report here (atomically)")
    parser.add_argument("--record", type=Path, metavar="FILE.mcap",
                        help="--world mujoco: log every AGV's pose, goal and the scene as MCAP for Foxglove")
    add_profile_argument(parser)
    parser.add_argument("--video", type=Path, metavar="FILE.mp4",
                        help="--world mujoco: a top-down video, each AGV in its own colour with its id")
    parser.set_defaults(func=run)
    actions = parser.add_subparsers(dest="fleet_action", metavar="ACTION", parser_class=OneLineParser,
                                    title="actions (without one, agv fleet runs the fleet)")
    fleet_train_cmd.register(actions)
    fleet_guidance_cmd.register(actions)


def summary_lines(report: dict) -> list[str]:
    collisions = report["collisions"]
    ratio = report["mean_task_time_ratio"]
    lines = [
        f"{report['planner']} on {report['map']}: {report['agvs']} AGVs, {report['steps']} steps, "
        f"seed {report['seed']}",
        f"tasks completed {report['tasks_completed']}: {report['throughput_per_100_steps']:.2f} per 100 steps, "
        f"{report['throughput_per_hour']:.0f} per hour ({report['step_seconds']} s per step)",
        f"collisions {collisions['total']} (vertex {collisions['vertex']}, swap {collisions['swap']}, rotation "
        f"{collisions['rotation']}), bumps {report['bumps']}, deadlocks {report['deadlocks']} "
        f"(window {report['deadlock_window']} steps)",
        "mean task time " + ("n/a" if ratio is None else f"{report['mean_task_steps']:.1f} steps, {ratio:.3f}x the "
                             "single-AGV shortest path"),
        f"planner time {report['planner_ms_per_step']:.3f} ms per step",
    ]
    rules = report.get("execution_rules")
    if rules is not None and rules.get("shield"):
        changed = rules["changed_actions"]
        lines.append(f"collision shield (CS-PIBT, centralised: PIBT ranks every AGV's moves by the network's values): "
                     f"{changed['shield']} of {changed['agv_steps']} AGV actions not the network's first preference")
    elif rules is not None:
        changed = rules["changed_actions"]
        lines.append(f"execution rules (right of way {'on' if rules['right_of_way'] else 'off'}, unjam after "
                     f"{rules['patience']} steps without progress): changed {changed['right_of_way']} + "
                     f"{changed['unjam']} of {changed['agv_steps']} AGV actions")
    dynamic = report.get("dynamic")
    if dynamic is not None:
        near = dynamic["near_misses_per_100m"]
        lines.append(f"moving obstacles ({dynamic['people']} people, {dynamic['forklifts']} forklifts, sensed cells "
                     f"blocked {dynamic['horizon']} steps): contacts AGV at fault {dynamic['agv_contacts']}, obstacle "
                     f"into a standing AGV {dynamic['obstacle_contacts']}, near misses "
                     f"{'-' if near is None else f'{near:.2f}'} per 100 m")
    physical = report.get("mujoco")
    if physical is not None:
        lines.append(
            f"mujoco: {physical['moves_executed']}/{physical['moves_planned']} moves, {physical['tasks_completed']} "
            f"tasks in {physical['sim_seconds']:.1f} s simulated ({physical['throughput_per_hour']:.0f} per hour, "
            f"{physical['throughput_vs_grid']:.3f}x the grid's), contacts AGV-AGV {physical['agv_agv_contacts']}, "
            f"AGV-shelf {physical['agv_shelf_contacts']}, visit order kept {physical['visit_order_kept']}, "
            f"deadlock {physical['deadlock']}"
            + (f", AGV-obstacle contacts {physical['agv_mover_contacts']}" if "agv_mover_contacts" in physical else ""))
    return lines


@user_errors
def run(args: argparse.Namespace) -> int:
    from agv_mujoco.core.atomic import atomic_write_json
    from agv_mujoco.fleet import make_planner, run_grid
    from agv_mujoco.fleet.planners import DEFAULT_EXECUTION, policy_planner

    check_paths(inputs={"--policy": args.policy, "--map": map_file(args.map), "--task-file": args.task_file},
                outputs={"--json": args.json, "--record": args.record, "--video": args.video})
    check_profile(args)
    for flag, value in (("--record", args.record), ("--video", args.video)):
        if value is not None and args.world != "mujoco":
            raise CLIError(f"{flag} needs --world mujoco (the grid fleet has no physical scene to show)")
    if args.execution is not None and args.policy is None:
        raise CLIError("--execution needs --policy (the classical planners have no network)")
    if (args.physics or args.set) and args.world != "mujoco":
        flag = "--physics" if args.physics else "--set physics.KEY"
        raise CLIError(f"{flag} needs --world mujoco (the grid fleet has no physics)")
    overrides, deprecated = physics_overrides(args)
    physics = PhysicsConfig(**overrides)
    if args.video is not None:
        require_rendering()  # before the plan and the physical run, not at the first frame
    import numpy as np

    args.map = dynamic_map(args.map, args.dynamic)
    source = load_map(args.map, physical=args.world == "mujoco")
    if source.dynamic is not None and source.dynamic.reactive:
        raise CLIError("--dynamic reactive=true: the fleet's people and forklifts do not react to the AGVs")
    layout = source.sample(np.random.default_rng(args.seed))
    tasks = args.tasks
    if args.task_file is not None:
        from agv_mujoco.fleet.task_files import TaskFileError, read_task_file

        try:
            tasks = read_task_file(args.task_file, layout.shape)
        except TaskFileError as exc:
            raise CLIError(f"--task-file {exc}") from None
        args.agvs = tasks.n
    if args.rotations and args.world == "mujoco":
        raise CLIError("--rotations cannot run on --world mujoco: physical AGVs cannot execute a closed rotation")
    report_deprecated(args, deprecated)
    if args.policy is not None:
        policy = load_policy_file(args.policy)
        if args.execution is not None and "fleet_observation" not in policy.meta:
            raise CLIError(f"--execution: {args.policy} is not a fleet policy (a guidance graph for PIBT or a "
                           "single-AGV policy has no execution to choose)")
        planner = policy_planner(policy, args.execution or DEFAULT_EXECUTION)
    else:
        planner = make_planner(args.planner or "prioritised")
    try:
        run_ = run_grid(layout, args.agvs, planner, args.steps, seed=args.seed, tasks=tasks,
                        keep_log=args.world == "mujoco", allow_rotations=args.rotations, dynamic=source.dynamic)
    except ValueError as exc:
        if args.task_file is None:
            raise
        raise CLIError(f"--task-file {args.task_file}: {exc}") from None
    report = run_.report
    if args.policy is not None:
        report["policy"] = str(args.policy)
    if args.world == "mujoco":
        from agv_mujoco.fleet.physical_run import execute_plan
        from agv_mujoco.fleet.views import fleet_views

        with fleet_views(layout, args.record, args.video, report, args.profile) as attach:
            report["mujoco"] = execute_plan(layout, run_, physics, seed=args.seed, on_fleet=attach,
                                           dynamic=source.dynamic)
        report["world"] = "mujoco"
    print("\n".join(summary_lines(report)))
    if args.json is not None:
        atomic_write_json(args.json, report, indent=1)
        print(f"wrote {args.json}")
    return 0
