"""`agv train`: Algorithm 1 on a map spec, writing a run directory (see `agv_mujoco.runs.training`)."""

from __future__ import annotations

import argparse
from contextlib import ExitStack
from pathlib import Path

from agv_mujoco.agents import PRESETS
from agv_mujoco.agents.presets import PRESET_MDP
from agv_mujoco.cli.common import (
    CLIError,
    add_cell_size_argument,
    add_progress_argument,
    add_seed_argument,
    check_output_dir,
    check_paths,
    config_overrides,
    examples,
    load_map,
    map_file,
    positive_int,
    show_progress,
    sized_map,
    user_errors,
)
from agv_mujoco.recording.cli_support import add_record_argument, record_observers
from agv_mujoco.runs.training import TrainConfig, TrainResult


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser(
        "train", help="train B-PER DQN or a baseline; writes config, metrics, TensorBoard, policy.pt",
        description="Train a DQN-family learner (Algorithm 1) and write a run folder: config.json, metrics.csv, "
                    "timing.csv, tb/ (TensorBoard), state.pt (for --resume) and policy.pt.",
        epilog=examples("agv train --map paper-10 --episodes 500 --out runs/p10",
                        "agv train --out runs/p10 --episodes 800 --resume --record runs/p10/log.mcap",
                        "agv train --map random:10x10 --task random --seeds 0-9 --envs 8 --out runs/r10"))
    parser.add_argument("--algo", choices=tuple(PRESETS), default="bper",
                        help="learner preset (docs/explanation/learner.md)")
    parser.add_argument("--map", default="paper-10",
                        help="shipped name, map file, folder of maps, or generator spec such as random:10x10")
    parser.add_argument("--episodes", type=positive_int, default=500,
                        help="training episodes in total (with --resume: the new total)")
    add_seed_argument(parser, "the learner and the tasks")
    parser.add_argument("--seeds", type=seed_list, metavar="LIST",
                        help="train several seeds as one batched learner in this process, e.g. 0-9 or 0,3,7 "
                             "(instead of --seed); each writes OUT/seed-S/ exactly as a single run would")
    parser.add_argument("--envs", type=positive_int, default=1, metavar="N",
                        help="feed each learner from N envs stepped together (a vector env); a tick stores N "
                             "transitions and makes one update (docs/explanation/learner.md)")
    parser.add_argument("--task", choices=("fixed", "random"), default="fixed",
                        help="fixed: each map's own start and goal (the paper); random: drawn among free cells")
    parser.add_argument("--world", choices=("grid", "mujoco"), default="grid",
                        help="grid or mujoco: train on the physical AGV (~20 ms per move; short budgets)")
    parser.add_argument("--physics", action="append", default=[], metavar="KEY=VALUE",
                        help="with --world mujoco: a physical-world setting (PhysicsConfig field), e.g. "
                             "rangefinder_noise=0.3 to train with noise; repeatable")
    parser.add_argument("--out", type=Path, required=True,
                        help="run folder; one that holds a run needs --resume or --force")
    what = parser.add_mutually_exclusive_group()
    what.add_argument("--resume", action="store_true", help="continue the run in --out from its state.pt")
    what.add_argument("--force", action="store_true", help="delete the run already in --out and start afresh")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                        help="override a learner option (DQNConfig field, checked against its type and range), "
                             "e.g. --set tau_start=0.1; repeatable")
    parser.add_argument("--mdp", action="append", default=[], metavar="KEY=VALUE",
                        help="override an MDP option (MDPConfig field), e.g. --mdp observation_extension=offset; "
                             "repeatable")
    parser.add_argument("--checkpoint-every", type=positive_int, default=TrainConfig.checkpoint_every,
                        metavar="EPISODES", help="write state.pt every this many episodes (and at the end)")
    add_cell_size_argument(parser)
    add_progress_argument(parser)
    add_record_argument(parser)
    parser.set_defaults(func=run)


def seed_list(text: str) -> list[int]:
    """argparse type: comma-separated seeds and inclusive ranges ("0-9", "0,3,7", "0-4,10"), no repeats."""
    seeds: list[int] = []
    try:
        for part in text.split(","):
            first, sep, last = part.strip().partition("-")
            seeds.extend(range(int(first), int(last) + 1) if sep else [int(first)])
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected seeds such as 0-9 or 0,3,7, got {text!r}") from None
    if not seeds or len(set(seeds)) != len(seeds) or min(seeds) < 0:
        raise argparse.ArgumentTypeError(f"expected distinct non-negative seeds such as 0-9, got {text!r}")
    return seeds


@user_errors
def run(args: argparse.Namespace) -> int:
    from agv_mujoco.agents.dqn import DQNConfig
    from agv_mujoco.core.run_lock import run_lock
    from agv_mujoco.envs.mdp import MDPConfig
    from agv_mujoco.runs.training import clear_run, holds_run, train

    args.map = sized_map(args, physical=args.world == "mujoco")
    check_output_dir(args.out, "--out")
    if args.seeds is not None:
        if args.seed != 0:
            raise CLIError("--seed and --seeds exclude each other; give the seeds as --seeds LIST")
        if args.record is not None:
            raise CLIError("--record logs a single run; drop --seeds or --record")
    if args.envs > 1 and args.record is not None:
        raise CLIError("--record logs a run on one env; drop --envs or --record")
    outs = [args.out / f"seed-{s}" for s in args.seeds] if args.seeds is not None else [args.out]
    for out in outs:
        if args.resume and not (out / "state.pt").is_file():
            raise CLIError(f"--resume: nothing to resume, {out / 'state.pt'} does not exist")
        if not args.resume and not args.force and holds_run(out):
            raise CLIError(f"--out {out} already holds a run; --resume continues it, --force replaces it")
    learner = config_overrides(DQNConfig, args.set, "--set", base=PRESETS[args.algo])
    mdp = config_overrides(MDPConfig, args.mdp, "--mdp", base=MDPConfig(**PRESET_MDP.get(args.algo, {})))
    physics = {}
    if args.physics:
        if args.world != "mujoco":
            raise CLIError("--physics sets the physical world; it needs --world mujoco")
        from agv_mujoco.worlds.mujoco import PhysicsConfig  # imports MuJoCo, which a grid run does not need

        physics = config_overrides(PhysicsConfig, args.physics, "--physics")
    load_map(args.map)  # a bad map is refused before any file is written
    record = args.record
    if args.resume and record is not None and record.exists():
        record = _beside(record)  # the killed run's log is kept; the resumed part goes in a new file beside it
    check_paths(inputs={"--map": map_file(args.map)}, outputs={"--record": record})
    config = TrainConfig(algo=args.algo, map=args.map, episodes=args.episodes, seed=args.seed, task=args.task,
                         world=args.world, out=str(args.out), learner=learner, mdp=mdp, physics=physics,
                         checkpoint_every=args.checkpoint_every, envs=args.envs)
    if args.seeds is not None:
        return _train_seeds(args, config, outs)
    with run_lock(args.out):
        if args.force:
            clear_run(args.out)
        if record != args.record:
            print(f"--record {args.record} exists: the resumed run is logged to {record}")
        args.record = record
        observers = record_observers(args, config=config.to_dict(), seeds={"train": args.seed})
        result = train(config, observers=observers, resume=args.resume, progress=show_progress(args))
    _report(result)
    return 0


def _beside(path: Path) -> Path:
    """The first free ``NAME.resumeN.mcap`` next to `path`."""
    n = 1
    while (candidate := path.with_name(f"{path.stem}.resume{n}{path.suffix}")).exists():
        n += 1
    return candidate


def _report(result: TrainResult) -> None:
    print(f"{result.out_dir}: {len(result.metrics)} episodes, completion rate {result.completion_rate:.3f}, "
          f"{result.env_steps} env steps in {result.wall_s:.1f} s; policy {result.policy_path}")


def _train_seeds(args: argparse.Namespace, config: TrainConfig, outs: list[Path]) -> int:
    """--seeds: one batched learner, one run folder per seed (``OUT/seed-S``), each locked while it trains."""
    from dataclasses import replace

    from agv_mujoco.core.run_lock import run_lock
    from agv_mujoco.runs.training import TrainingDiverged, clear_run, train_many

    configs = [replace(config, seed=s, out=str(out)) for s, out in zip(args.seeds, outs, strict=True)]
    with ExitStack() as locks:
        for out in outs:
            locks.enter_context(run_lock(out))
            if args.force:
                clear_run(out)
        try:
            results = train_many(configs, resume=args.resume, progress=show_progress(args))
        except TrainingDiverged as exc:  # the runs that did not diverge finished: say so, then the one-line error
            for result in exc.results:
                if result is not None:
                    _report(result)
            raise
    for result in results:
        _report(result)
    return 0
