"""`agv bench fleet`: the fleet on the field's public benchmarks (POGEMA's lifelong warehouse, MovingAI's warehouses
with the League of Robot Runners' tasks), with the published figures beside ours."""

from __future__ import annotations

import argparse
import shlex
import sys
from pathlib import Path

from agv_mujoco.cli.common import (
    CLIError,
    check_output_dir,
    check_paths,
    examples,
    load_policy_file,
    positive_int,
    user_errors,
)


def register(sub: argparse._SubParsersAction) -> None:
    from agv_mujoco.fleet.benchmarks.suites import RULES, SUITES

    parser = sub.add_parser("bench", help="benchmarks against the field's public tables",
                            description="Benchmarks against the field's public tables.",
                            epilog=examples("agv bench fleet --suite pogema-warehouse --seeds 10 --out runs/pogema",
                                            "agv bench fleet --suite movingai-warehouse --out runs/movingai"))
    benches = parser.add_subparsers(dest="bench_command", metavar="SUBCOMMAND", parser_class=type(parser))
    benches.required = True
    fleet = benches.add_parser(
        "fleet", help="a fleet planner on a public lifelong benchmark suite, beside the published figures",
        description="Run fleet planners on a public lifelong benchmark with its own protocol: pogema-warehouse "
                    "(POGEMA 1.4's lifelong warehouse: its starts, seeded goal generator and counting, every run "
                    "replayed in POGEMA itself) or movingai-warehouse (MovingAI's warehouses with the League of "
                    "Robot Runners' round-robin tasks). Writes runs.csv, timing.csv, report.md (published figures "
                    "and their sources beside ours, the rules that still differ) and throughput.png.",
        epilog=examples("agv bench fleet --suite pogema-warehouse --planner pibt,windowed-lns --seeds 4 --out runs/p",
                        "agv bench fleet --suite pogema-warehouse --seeds 128 --ray 127.0.0.1:6379 --out runs/p",
                        "agv bench fleet --suite pogema-warehouse --agents 64 --seeds 1 --write-tasks tasks/"))
    fleet.add_argument("--suite", choices=tuple(SUITES), required=True,
                       help="pogema-warehouse (POGEMA's lifelong warehouse) or movingai-warehouse (MovingAI's "
                            "warehouses, League of Robot Runners tasks)")
    fleet.add_argument("--planner", default="windowed-lns",
                       help="comma-separated planner names (agv fleet --help lists them)")
    fleet.add_argument("--policy", type=Path, action="append", default=[], metavar="FILE",
                       help="also run the planner a policy file drives (a guidance graph for PIBT, "
                            "policies/guidance-pibt.pt, or a fleet policy on every AGV); repeatable")
    fleet.add_argument("--execution", metavar="NAMES",
                       help="comma-separated executions every fleet policy runs under, each its own row: rules "
                            "(default), shield (CS-PIBT, centralised), network (agv fleet --help)")
    fleet.add_argument("--agents", help="comma-separated agent counts (default: the suite's)")
    fleet.add_argument("--seeds", type=positive_int, help="seeds 0..N-1 (default: the suite's, 128 for POGEMA)")
    fleet.add_argument("--steps", type=positive_int, help="steps per run (default: the suite's)")
    fleet.add_argument("--rules", choices=RULES, help="pogema: closed rotations executed, as POGEMA does; agv: this "
                       "project's rules (default: the suite's)")
    fleet.add_argument("--map", help="movingai-warehouse: the MovingAI warehouse, e.g. warehouse-10-20-10-2-2")
    fleet.add_argument("--out", type=Path, metavar="DIR", help="folder for the results (default: print the report)")
    fleet.add_argument("--ray", metavar="ADDRESS", help="run the jobs as Ray tasks on the cluster at ADDRESS "
                       "(HOST:PORT, ray://HOST:PORT or auto)")
    fleet.add_argument("--pogema-python", type=Path, default=Path(".venv-pogema/bin/python"),
                       help="POGEMA 1.4's interpreter, for the replay (python3 -m venv .venv-pogema && "
                            ".venv-pogema/bin/pip install pogema==1.4.0)")
    fleet.add_argument("--no-replay", action="store_true",
                       help="pogema-warehouse: report the fleet's own count without replaying in POGEMA")
    fleet.add_argument("--write-tasks", type=Path, metavar="DIR",
                       help="write every run's task file (for agv fleet --task-file) there instead of running")
    fleet.set_defaults(func=run)


def _counts(text: str) -> list[int]:
    try:
        counts = [int(v) for v in text.split(",")]
    except ValueError:
        raise CLIError(f"--agents {text}: expected comma-separated whole numbers, e.g. 32,64") from None
    if not counts or min(counts) < 1:
        raise CLIError(f"--agents {text}: agent counts are at least 1")
    return counts


@user_errors
def run(args: argparse.Namespace) -> int:
    from agv_mujoco.core.ray_address import ray_address_problem
    from agv_mujoco.fleet.benchmarks.suites import SUITES, jobs, report_text, run_jobs, write_results
    from agv_mujoco.fleet.planners import DEFAULT_EXECUTION, EXECUTIONS, planner_name
    from agv_mujoco.fleet.task_files import write_task_file

    suite = SUITES[args.suite]
    try:
        planners = [planner_name(p) for p in args.planner.split(",")] if args.planner else []
    except ValueError as exc:
        raise CLIError(f"--planner {args.planner}: {exc}") from None
    for path in args.policy:
        check_paths(inputs={"--policy": path})
        load_policy_file(path)
    executions = args.execution.split(",") if args.execution is not None else [DEFAULT_EXECUTION]
    if not executions or any(e not in EXECUTIONS for e in executions) or len(set(executions)) < len(executions):
        raise CLIError(f"--execution {args.execution}: expected distinct names from {', '.join(EXECUTIONS)}, "
                       "comma-separated")
    if args.execution is not None and not args.policy:
        raise CLIError("--execution needs --policy (the classical planners have no network)")
    if not planners and not args.policy:
        raise CLIError("--planner '': name a planner or give --policy FILE")
    agents = _counts(args.agents) if args.agents else list(suite.agents)
    if args.map is not None and (suite.name != "movingai-warehouse" or not args.map.startswith("warehouse-")):
        raise CLIError("--map takes a MovingAI warehouse (warehouse-B-R-L-D-C) and only for movingai-warehouse")
    try:
        layout = suite.layout(args.map)
    except ValueError as exc:
        raise CLIError(f"--map {args.map}: {exc}") from None
    limit = 192 if suite.name == "pogema-warehouse" else int((~layout.obstacles).sum()) - 1
    if max(agents) > limit:
        raise CLIError(f"--agents {max(agents)}: {suite.map_name if args.map is None else args.map} holds at most "
                       f"{limit} agents")
    for flag, folder in (("--out", args.out), ("--write-tasks", args.write_tasks)):
        if folder is not None:
            check_output_dir(folder, flag)
    replayed = suite.name == "pogema-warehouse" and not args.no_replay and args.write_tasks is None
    if replayed and not args.pogema_python.exists():
        raise CLIError(f"--pogema-python {args.pogema_python}: no such interpreter; make POGEMA's own environment "
                       "with: python3 -m venv .venv-pogema && .venv-pogema/bin/pip install pogema==1.4.0 "
                       "(or pass --no-replay)")
    if args.ray is not None and (problem := ray_address_problem(args.ray)):
        raise CLIError(f"--ray {args.ray}: {problem}")
    if args.write_tasks is not None:
        for job in jobs(suite, ["random"], agents, range(args.seeds or suite.seeds), args.steps, args.rules,
                        args.map):
            path = args.write_tasks / f"{suite.name}-{job.map_name}-{job.agents}-seed{job.seed}.json"
            write_task_file(path, suite.tasks(layout, job.agents, job.seed, job.steps), layout.shape, job.map_name)
        print(f"wrote {len(agents) * (args.seeds or suite.seeds)} task files to {args.write_tasks}")
        return 0

    todo = jobs(suite, planners, agents, range(args.seeds or suite.seeds), args.steps, args.rules, args.map,
                [str(path) for path in args.policy], executions)

    def progress(row: dict) -> None:
        print(f"{row['planner']} {row['agents']} agents seed {row['seed']}: {row['throughput']:.3f} goals/step, "
              f"{row['collisions']} collisions, {row['deadlocks']} deadlocks, "
              f"{row['planner_ms_per_step']:.1f} ms/step", file=sys.stderr, flush=True)

    rows = run_jobs(todo, args.ray, str(args.pogema_python) if replayed else None, progress)
    command = "agv " + " ".join(shlex.quote(a) for a in sys.argv[1:]) if sys.argv[1:2] == ["bench"] else \
        f"agv bench fleet --suite {suite.name}"
    if args.out is None:
        print(report_text(suite, rows, command), end="")
    else:
        write_results(args.out, suite, rows, command)
        print(f"wrote {args.out}/report.md, runs.csv, timing.csv and throughput.png")
    return 0
