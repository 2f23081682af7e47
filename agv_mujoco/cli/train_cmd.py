"""`agv train`: Algorithm 1 on a map spec, writing a run directory (see `agv_mujoco.runs.training`)."""

from __future__ import annotations

import argparse
from contextlib import ExitStack
from pathlib import Path

from agv_mujoco.agents import PRESETS
from agv_mujoco.agents.presets import PRESET_MDP
from agv_mujoco.cli.common import (
    MAX_SEED,
    CLIError,
    add_cell_size_argument,
    add_dynamic_argument,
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
from agv_mujoco.core.run_lock import LOCK_NAME
from agv_mujoco.recording.cli_support import add_record_argument, check_profile, record_observers
from agv_mujoco.runs.training import RUN_FILES, TrainConfig, TrainResult

MAX_SEEDS = 1000
"""Most seeds one ``--seeds`` trains: each is a member of one batched learner with its own replay buffer and a run
folder, and a thousand runs of one process already take hours."""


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
    add_dynamic_argument(parser)
    add_progress_argument(parser)
    add_record_argument(parser)
    parser.set_defaults(func=run)


def seed_list(text: str) -> list[int]:
    """argparse type: comma-separated seeds and inclusive ranges ("0-9", "0,3,7", "0-4,10"), no repeats, at most
    `MAX_SEEDS` of them (each a run folder and a member of one batched learner), each a valid `--seed`."""
    seeds: list[int] = []
    try:
        for part in text.split(","):
            first, sep, last = part.strip().partition("-")
            low, high = (int(first), int(last)) if sep else (int(first), int(first))
            if high - low + 1 > MAX_SEEDS - len(seeds):  # checked before the range is made: 0-10**12 is one line
                raise argparse.ArgumentTypeError(f"at most {MAX_SEEDS} seeds in one process, got {text!r}; split "
                                                 "the seeds over several runs")
            seeds.extend(range(low, high + 1))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected seeds such as 0-9 or 0,3,7, got {text!r}") from None
    if not seeds or len(set(seeds)) != len(seeds) or min(seeds) < 0:
        raise argparse.ArgumentTypeError(f"expected distinct non-negative seeds such as 0-9, got {text!r}")
    if max(seeds) > MAX_SEED:
        raise argparse.ArgumentTypeError(f"seeds must be at most {MAX_SEED}, got {max(seeds)}")
    return seeds


RUN_FOLDER_FILES = (*RUN_FILES, LOCK_NAME)
"""What a run folder holds that the run writes itself: no other input or output may be one of them."""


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
    check_paths(inputs={"--map": map_file(args.map)}, outputs={"--record": args.record},
                folders={"--out": (args.out, RUN_FOLDER_FILES)})
    check_profile(args)
    learner = config_overrides(DQNConfig, args.set, "--set", base=PRESETS[args.algo])
    mdp = config_overrides(MDPConfig, args.mdp, "--mdp", base=MDPConfig(**PRESET_MDP.get(args.algo, {})))
    physics = {}
    if args.physics:
        if args.world != "mujoco":
            raise CLIError("--physics sets the physical world; it needs --world mujoco")
        from agv_mujoco.worlds.mujoco import PhysicsConfig  # imports MuJoCo, which a grid run does not need

        physics = config_overrides(PhysicsConfig, args.physics, "--physics")
    load_map(args.map, physical=args.world == "mujoco")  # a bad map is refused before any file is written
    config = TrainConfig(algo=args.algo, map=args.map, episodes=args.episodes, seed=args.seed, task=args.task,
                         world=args.world, out=str(args.out), learner=learner, mdp=mdp, physics=physics,
                         checkpoint_every=args.checkpoint_every, envs=args.envs)
    for out in outs:
        if args.resume:
            check_same_run(args, config, out)
        elif not args.force and holds_run(out):
            raise CLIError(f"--out {out} already holds a run; --resume continues it, --force replaces it")
    record = args.record
    if args.resume and record is not None and record.exists():
        record = _beside(record)  # the killed run's log is kept; the resumed part goes in a new file beside it
    if args.seeds is not None:
        return _train_seeds(args, config, outs)
    with run_lock(args.out):
        if not args.resume:
            clear_run(args.out)  # --force, or what a run stopped before its first checkpoint left
        if record != args.record:
            print(f"--record {args.record} exists: the resumed run is logged to {record}")
        args.record = record
        observers = record_observers(args, config=config.to_dict(), seeds={"train": args.seed})
        result = train(config, observers=observers, resume=args.resume, progress=show_progress(args))
    _report(result)
    return 0


RESUME_SETTINGS = {"algo": "--algo", "map": "--map", "seed": "--seed", "task": "--task", "world": "--world",
                   "envs": "--envs", "checkpoint_every": "--checkpoint-every"}
"""TrainConfig fields a resumed run keeps as it was trained, with their flags (``--cell-size`` is part of the map)."""


def check_same_run(args: argparse.Namespace, config: TrainConfig, out: Path) -> None:
    """Refuse ``--resume`` of a folder that cannot be continued (its files are checked before any is touched), and
    a setting typed on the command line that differs from the one the run was trained with: the resumed run keeps
    its own, so the flag would be silently ignored.  Says on stdout what it continues."""
    from agv_mujoco.runs.training import check_resumable, training_mdp

    try:
        saved, state = check_resumable(out)
    except ValueError as exc:
        raise CLIError(f"--resume: {exc}") from None
    given = getattr(args, "_given", set())
    typed = {field: flag for field, flag in RESUME_SETTINGS.items()
             if field in given or (field == "map" and "cell_size" in given)}
    for field, flag in typed.items():
        new, old = getattr(config, field), getattr(saved, field)
        if field == "map" and map_file(new) is not None and map_file(old) is not None:
            new, old = map_file(new).resolve(), map_file(old).resolve()
        if new != old:
            _refuse_change(out, flag, getattr(config, field), getattr(saved, field))
    from agv_mujoco.agents import preset

    trained = {"--set": preset(saved.algo, **saved.learner).to_dict(), "--mdp": training_mdp(saved).to_dict(),
               "--physics": saved.physics}
    for flag, values in (("--set", config.learner), ("--mdp", config.mdp), ("--physics", config.physics)):
        for key, value in values.items():
            if flag == "--physics" and key not in trained[flag]:
                from agv_mujoco.worlds.mujoco import PhysicsConfig

                trained[flag] = {**PhysicsConfig().__dict__, **trained[flag]}
            old = trained[flag].get(key)
            if _comparable(value) != _comparable(old):
                _refuse_change(out, f"{flag} {key}=", value, old, joined=True)
    print(f"resuming {out} at episode {state['episode']} of {config.episodes} ({saved.algo} on {saved.map}, as "
          "trained)")


def _comparable(value: object) -> object:
    return list(value) if isinstance(value, tuple) else value


def _refuse_change(out: Path, flag: str, new: object, old: object, joined: bool = False) -> None:
    shown = (lambda v: f"{flag}{v}") if joined else (lambda v: f"{flag} {v}")
    raise CLIError(f"--resume continues {out} as it was trained: {shown(new)} differs from its {shown(old)}; drop "
                   f"{flag.rstrip('= ').split()[0]} or start a new run (--force replaces this one)")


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
            if not args.resume:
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
