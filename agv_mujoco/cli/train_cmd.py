"""`agv train`: Algorithm 1 on a map spec, writing a run directory (see `agv_mujoco.training`)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from agv_mujoco.agents import PRESETS
from agv_mujoco.cli.common import CLIError, user_errors
from agv_mujoco.recording.cli_support import add_record_argument, record_observers


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser("train", help="train B-PER DQN or a baseline; writes config, metrics, TensorBoard, "
                                          "policy.pt")
    parser.add_argument("--algo", choices=tuple(PRESETS), default="bper")
    parser.add_argument("--map", default="paper-10",
                        help="shipped name, map file, folder of maps, or generator spec such as random:10x10")
    parser.add_argument("--episodes", type=int, default=500)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--task", choices=("fixed", "random"), default="fixed",
                        help="fixed: each map's own start and goal (the paper); random: drawn among free cells")
    parser.add_argument("--world", choices=("grid", "mujoco"), default="grid",
                        help="grid (default) or mujoco: train on the physical AGV (~20 ms per move; short budgets)")
    parser.add_argument("--out", type=Path, required=True, help="run directory")
    parser.add_argument("--resume", action="store_true", help="continue the run in --out from its state.pt")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                        help="override a learner option (DQNConfig field), e.g. --set tau_start=0.1; repeatable")
    parser.add_argument("--mdp", action="append", default=[], metavar="KEY=VALUE",
                        help="override an MDP option (MDPConfig field), e.g. --mdp observation_extension=offset")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    add_record_argument(parser)
    parser.set_defaults(func=run)


def parse_overrides(items: list[str]) -> dict:
    """KEY=VALUE pairs; VALUE is read as JSON when it parses (numbers, true/false, null), else kept as a string."""
    out = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise CLIError(f"expected KEY=VALUE, got {item!r}")
        try:
            out[key] = json.loads(value)
        except json.JSONDecodeError:
            out[key] = value
    return out


@user_errors
def run(args: argparse.Namespace) -> int:
    from agv_mujoco.mdp import MDPConfig
    from agv_mujoco.training import TrainConfig, train

    if args.episodes < 1:
        raise CLIError("--episodes must be at least 1")
    if args.resume and not (args.out / "state.pt").exists():
        raise CLIError(f"nothing to resume: {args.out / 'state.pt'} does not exist")
    mdp = parse_overrides(args.mdp)
    unknown = sorted(set(mdp) - set(MDPConfig.__dataclass_fields__))
    if unknown:
        raise CLIError(f"unknown MDP options: {', '.join(unknown)}")
    config = TrainConfig(algo=args.algo, map=args.map, episodes=args.episodes, seed=args.seed, task=args.task,
                         world=args.world, out=str(args.out), learner=parse_overrides(args.set), mdp=mdp)
    observers = record_observers(args, config=config.to_dict(), seeds={"train": args.seed})
    result = train(config, observers=observers, resume=args.resume, progress=not args.no_progress)
    print(f"{result.out_dir}: {len(result.metrics)} episodes, completion rate {result.completion_rate:.3f}, "
          f"{result.env_steps} env steps in {result.wall_s:.1f} s; policy {result.policy_path}")
    return 0
