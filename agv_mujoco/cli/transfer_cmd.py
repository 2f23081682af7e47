"""`agv transfer`: one policy on the same tasks in the grid and the physical world, compared episode by episode."""

from __future__ import annotations

import argparse
import dataclasses
import json
from pathlib import Path

from agv_mujoco.cli.common import CLIError, add_acting_arguments, user_errors
from agv_mujoco.cli.train_cmd import parse_overrides
from agv_mujoco.recording.cli_support import add_record_argument, record_observers


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser("transfer", help="run a policy in the grid and the MuJoCo world on the same tasks and "
                                             "compare them: success, paths, where and why they diverge")
    parser.add_argument("--policy", type=Path, required=True,
                        help="policy.pt from agv train (trained on either world), or policies/*.pt")
    parser.add_argument("--map", default="paper-10", help="map spec (as for agv train), e.g. random:10x10")
    parser.add_argument("--tasks", type=int, default=200)
    parser.add_argument("--seed", type=int, default=0, help="task i is drawn from (seed, i) alone")
    parser.add_argument("--task", choices=("fixed", "random"), default="random",
                        help="random (default): start and goal drawn among free cells; fixed: the map's own")
    add_acting_arguments(parser)
    parser.add_argument("--physics", action="append", default=[], metavar="KEY=VALUE",
                        help="override a physical-world setting (PhysicsConfig field), e.g. rangefinder_noise=0.2, "
                             "floor_friction=0.3, wheel_torque_limit=4; repeatable")
    parser.add_argument("--max-steps", type=int,
                        help="episode cap (default: the policy's MDP cap); a looping greedy episode costs the cap")
    parser.add_argument("--workers", type=int, default=1, help="worker processes for the episodes (default 1)")
    parser.add_argument("--json", type=Path, help="write the full report (every episode, both worlds) here")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    add_record_argument(parser)
    parser.set_defaults(func=run)


@user_errors
def run(args: argparse.Namespace) -> int:
    from agv_mujoco.agents import load_policy
    from agv_mujoco.transfer import divergence_lines, summary_lines, transfer
    from agv_mujoco.worlds.mujoco import PhysicsConfig

    if args.tasks < 1:
        raise CLIError("--tasks must be at least 1")
    if args.max_steps is not None and args.max_steps < 1:
        raise CLIError("--max-steps must be at least 1")
    if args.record is not None and args.workers != 1:
        raise CLIError("--record watches the live episodes, so it needs --workers 1")
    physics = parse_overrides(args.physics)
    unknown = sorted(set(physics) - {f.name for f in dataclasses.fields(PhysicsConfig)})
    if unknown:
        raise CLIError(f"unknown physics settings: {', '.join(unknown)} (see PhysicsConfig in docs/transfer.md)")
    try:
        PhysicsConfig(**physics)  # check the values before any episode runs
    except TypeError:
        raise CLIError(f"--physics values must be numbers, true/false or null, got {physics}") from None
    policy = load_policy(args.policy)
    observers = record_observers(args, config={"policy": str(args.policy), "mdp": policy.mdp, "physics": physics},
                                 seeds={"transfer": args.seed})
    report = transfer(policy, args.map, tasks=args.tasks, seed=args.seed, mode=args.mode, task=args.task,
                      physics=physics, workers=args.workers, observers=observers, tau=args.tau,
                      loop_memory=args.loop_memory, max_steps=args.max_steps, progress=not args.no_progress)
    report["settings"]["policy"] = str(args.policy)
    print("\n".join(summary_lines(report) + divergence_lines(report)))
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(report) + "\n")
        print(f"wrote {args.json}")
    return 0
