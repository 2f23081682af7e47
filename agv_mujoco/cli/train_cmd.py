"""`agv train`: Algorithm 1 on a map spec, writing a run directory (see `agv_mujoco.runs.training`)."""

from __future__ import annotations

import argparse
import json
from contextlib import ExitStack
from pathlib import Path

from agv_mujoco.agents import PRESETS
from agv_mujoco.agents.dqn import DQNConfig
from agv_mujoco.cli.common import (
    MAX_SEED,
    CLIError,
    add_cell_size_argument,
    add_dynamic_argument,
    add_legacy_set_argument,
    add_progress_argument,
    add_set_argument,
    check_output_dir,
    check_paths,
    config_overrides,
    examples,
    load_map,
    map_file,
    positive_int,
    report_deprecated,
    seed_value,
    show_progress,
    sized_map,
    user_errors,
)
from agv_mujoco.core.run_lock import LOCK_NAME
from agv_mujoco.envs.mdp import MDPConfig
from agv_mujoco.maps.layout import N_ACTIONS
from agv_mujoco.recording.cli_support import add_record_argument, check_profile, record_observers
from agv_mujoco.runs.training import RUN_FILES, TrainConfig, TrainResult
from agv_mujoco.worlds.mujoco.config import PhysicsConfig

MAX_SEEDS = 1000
"""Most seeds one ``--seeds`` trains: each is a member of one batched learner with its own replay buffer and a run
folder, and a thousand runs of one process already take hours."""


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser(
        "train", help="train B-PER DQN or a baseline; writes config, metrics, TensorBoard, policy.pt",
        description="Train a DQN-family learner (Algorithm 1) and write a run folder: config.json, metrics.csv, "
                    "timing.csv, tb/ (TensorBoard), state.pt (for --resume) and policy.pt. The run's settings "
                    "compose: the preset (--algo), then a config file (--config), then the flags and --set.",
        epilog=examples("agv train --map paper-10 --episodes 500 --set learner.lr=3e-4 --out runs/p10",
                        "agv train --config runs/p10/config.json --seeds 0-9 --envs 8 --out runs/p10-seeds",
                        "agv train --out runs/p10 --episodes 800 --resume --record runs/p10/log.mcap"))
    parser.add_argument("--config", type=Path, metavar="FILE",
                        help="start from this config (JSON, YAML or TOML: TrainConfig fields, sections learner, "
                             "mdp, physics as tables), e.g. a run's own config.json to train it again; the flags "
                             "and --set go over it")
    parser.add_argument("--algo", choices=tuple(PRESETS),
                        help=f"learner preset: the learner's and MDP's starting values (docs/explanation/learner.md; "
                             f"default: {TrainConfig.algo})")
    parser.add_argument("--map", help="shipped name, map file, folder of maps, or generator spec such as "
                                      f"random:10x10 (default: {TrainConfig.map})")
    parser.add_argument("--episodes", type=positive_int,
                        help=f"training episodes in total (with --resume: the new total; default: "
                             f"{TrainConfig.episodes})")
    parser.add_argument("--seed", type=seed_value,
                        help=f"random seed for the learner and the tasks (default: {TrainConfig.seed})")
    parser.add_argument("--seeds", type=seed_list, metavar="LIST",
                        help="train several seeds as one batched learner in this process, e.g. 0-9 or 0,3,7 "
                             "(instead of --seed); each writes OUT/seed-S/ exactly as a single run would")
    parser.add_argument("--envs", type=positive_int, metavar="N",
                        help="feed each learner from N envs stepped together (a vector env); a tick stores N "
                             "transitions and makes one update (docs/explanation/learner.md; "
                             f"default: {TrainConfig.envs})")
    parser.add_argument("--task", choices=("fixed", "random"),
                        help="fixed: each map's own start and goal (the paper); random: drawn among free cells "
                             f"(default: {TrainConfig.task})")
    parser.add_argument("--world", choices=("grid", "mujoco"),
                        help="grid or mujoco: train on the physical AGV (~20 ms per move; short budgets; default: "
                             f"{TrainConfig.world})")
    parser.add_argument("--out", type=Path, required=True,
                        help="run folder; one that holds a run needs --resume or --force")
    what = parser.add_mutually_exclusive_group()
    what.add_argument("--resume", action="store_true", help="continue the run in --out from its state.pt")
    what.add_argument("--force", action="store_true", help="delete the run already in --out and start afresh")
    parser.add_argument("--from", dest="source", type=Path, metavar="RUN",
                        help="a new stage of a curriculum: copy the run folder RUN to --out and train on from its "
                             "state.pt (weights, optimizer, replay buffer, exploration, random streams) to --episodes "
                             "in total, on --map and --task if given, under RUN's other settings; RUN is left as it "
                             "was and metrics.csv goes on with its episode numbers")
    parser.add_argument("--init-weights", metavar="POLICY",
                        help="start the networks from this policy.pt's weights (same network shape) instead of "
                             "random ones, e.g. one taught by scripts/train_imitation.py, for DQN fine-tuning; the "
                             "replay buffer, exploration and optimiser start afresh")
    add_set_argument(parser, SECTIONS, "learner.lr=3e-4 mdp.goal_reward=50 physics.rangefinder_noise=0.3")
    add_legacy_set_argument(parser, "--mdp", "mdp")
    add_legacy_set_argument(parser, "--physics", "physics")
    parser.add_argument("--checkpoint-every", type=positive_int, metavar="EPISODES",
                        help="write state.pt every this many episodes (and at the end; default: "
                             f"{TrainConfig.checkpoint_every})")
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

FLAG_FIELDS = ("algo", "map", "episodes", "seed", "task", "world", "envs", "checkpoint_every", "init_weights")
"""TrainConfig fields that have a flag of their own; a flag given goes over the config file."""


SECTIONS = {"learner": DQNConfig, "mdp": MDPConfig, "physics": PhysicsConfig}
"""What ``--set SECTION.KEY=VALUE`` reaches: the TrainConfig's sections."""


def train_config(args: argparse.Namespace) -> tuple[TrainConfig, dict, str | None]:
    """The run's config from the preset, ``--config``, the flags and ``--set``, in that order, every value checked
    under the flag or file it came from; the values the user gave (nested, as `merge` lays them); and the deprecation
    line for old override forms (printed by the caller)."""
    from agv_mujoco.core.typed_config import build_config, check_values, merge, read_config_file
    from agv_mujoco.runs.training import run_config_values

    sources = []
    file_values: dict = {}
    if args.config is not None:
        flag = f"--config {args.config}"
        file_values = run_config_values(read_config_file(args.config))
        check_values(TrainConfig, file_values, flag)
        sources.append(flag)
    flags = {name: getattr(args, name) for name in FLAG_FIELDS if getattr(args, name) is not None}
    overrides, deprecated = config_overrides(args, SECTIONS, {"--mdp": "mdp", "--physics": "physics"},
                                             undotted="learner")
    sources += [flag for flag, given in (("--mdp", args.mdp), ("--physics", args.physics), ("--set", args.set))
                if given]
    given = merge(file_values, flags, overrides)
    config = build_config(TrainConfig, merge(given, {"out": str(args.out)}), sources[-1] if sources else "agv train")
    return config, given, deprecated


@user_errors
def run(args: argparse.Namespace) -> int:
    from dataclasses import replace

    from agv_mujoco.core.run_lock import run_lock
    from agv_mujoco.runs.training import clear_run, holds_run, train

    check_output_dir(args.out, "--out")
    if args.seeds is not None:
        if args.seed is not None:
            raise CLIError("--seed and --seeds exclude each other; give the seeds as --seeds LIST")
        if args.record is not None:
            raise CLIError("--record logs a single run; drop --seeds or --record")
    if args.source is not None:
        return _train_from(args)
    if args.config is not None:
        check_paths(inputs={"--config": args.config})
    config, given, deprecated = train_config(args)
    args.map, args.world = config.map, config.world
    config = replace(config, map=sized_map(args, physical=config.world == "mujoco"))
    if config.envs > 1 and args.record is not None:
        raise CLIError("--record logs a run on one env; drop --envs or --record")
    outs = [args.out / f"seed-{s}" for s in args.seeds] if args.seeds is not None else [args.out]
    check_paths(inputs={"--map": map_file(config.map), "--config": args.config,
                        "--init-weights": None if args.init_weights is None else Path(args.init_weights)},
                outputs={"--record": args.record}, folders={"--out": (args.out, RUN_FOLDER_FILES)})
    check_profile(args)
    source = load_map(config.map, physical=config.world == "mujoco")  # a bad map is refused before any file is written
    if config.init_weights is not None:
        _check_init_weights(config, N_ACTIONS + (source.dynamic is not None))
    for out in outs:
        if args.resume:
            check_same_run(args, given, config, out)
        elif not args.force and holds_run(out):
            raise CLIError(f"--out {out} already holds a run; --resume continues it, --force replaces it")
    record = args.record
    if args.resume and record is not None and record.exists():
        record = _beside(record)  # the killed run's log is kept; the resumed part goes in a new file beside it
    report_deprecated(args, deprecated)
    if args.seeds is not None:
        return _train_seeds(args, config, outs)
    with run_lock(args.out):
        if not args.resume:
            clear_run(args.out)  # --force, or what a run stopped before its first checkpoint left
        if record != args.record:
            print(f"--record {args.record} exists: the resumed run is logged to {record}")
        args.record = record
        observers = record_observers(args, config=config.to_dict(), seeds={"train": config.seed})
        result = train(config, observers=observers, resume=args.resume, progress=show_progress(args))
    _report(result)
    return 0


def _check_init_weights(config: TrainConfig, actions: int) -> None:
    """``--init-weights``: a policy whose network is the one this run builds (`DQNConfig.net_spec` for the run's
    observation and its `actions`), checked before any file is written."""
    from agv_mujoco.agents.network import NetSpec
    from agv_mujoco.agents.policy import read_checkpoint
    from agv_mujoco.envs.mdp import observation_dim

    try:
        theirs = NetSpec.from_dict(read_checkpoint(config.init_weights)["spec"])
    except Exception as exc:  # a file that is no policy: whatever torch or the format says, in one line
        raise CLIError(f"--init-weights {config.init_weights}: not a policy.pt ({type(exc).__name__}: {exc})") from None
    ours = config.learner.net_spec(observation_dim(config.mdp), actions)
    if theirs != ours:
        raise CLIError(f"--init-weights {config.init_weights}: its network ({theirs.to_dict()}) is not this run's "
                       f"({ours.to_dict()})")


STAGE_FIXED = ("--config", "--algo", "--seed", "--seeds", "--envs", "--world", "--set", "--mdp", "--physics",
               "--resume", "--init-weights")
"""What a new stage cannot change: its learner, seed and world go on from RUN's state."""


def _train_from(args: argparse.Namespace) -> int:
    """``--from RUN``: the checks before anything is copied, then RUN's files in --out, its config.json with the new
    map, task and total, and a resume of the copy."""
    from dataclasses import replace

    from agv_mujoco.core.atomic import atomic_write_json
    from agv_mujoco.core.run_lock import run_lock
    from agv_mujoco.runs.training import check_resumable, clear_run, copy_run, holds_run, train

    fixed = [flag for flag in STAGE_FIXED if getattr(args, flag.lstrip("-").replace("-", "_"))]
    if fixed:
        raise CLIError(f"--from trains on RUN's learner under its settings; {fixed[0]} cannot change them (a stage "
                       "takes --map, --task and --episodes)")
    if args.episodes is None:
        raise CLIError("--from needs --episodes, the new stage's total (both stages together)")
    source, out = args.source, args.out
    if not (source / "state.pt").is_file() or not (source / "config.json").is_file():
        raise CLIError(f"--from {source} holds no run to continue (state.pt and config.json are needed)")
    if out.resolve() == source.resolve():
        raise CLIError("--out must differ from --from (the source run is kept as it is)")
    if holds_run(out) and not args.force:
        raise CLIError(f"--out {out} already holds a run; --force replaces it")
    try:
        saved, state = check_resumable(source)
    except ValueError as exc:
        raise CLIError(f"--from {source}: {exc}") from None
    done = int(state["episode"])
    if args.episodes <= done:
        raise CLIError(f"--episodes {args.episodes} is not more than the {done} episodes {source} has trained")
    args.map, args.world = args.map or saved.map, saved.world
    config = replace(saved, map=sized_map(args, physical=saved.world == "mujoco"), task=args.task or saved.task,
                     episodes=args.episodes, out=str(out),
                     checkpoint_every=args.checkpoint_every or saved.checkpoint_every)
    load_map(config.map, physical=config.world == "mujoco")
    check_paths(inputs={"--map": map_file(config.map)}, outputs={"--record": args.record},
                folders={"--out": (out, RUN_FOLDER_FILES)})
    with run_lock(source), run_lock(out):
        if args.force:
            clear_run(out)
        copy_run(source, out)
        atomic_write_json(out / "config.json", config.to_dict(), indent=2)
        observers = record_observers(args, config=config.to_dict(), seeds={"train": config.seed})
        result = train(config, observers=observers, resume=True, progress=show_progress(args))
    _report(result)
    return 0


RESUME_MAY_CHANGE = ("episodes", "out")
"""What a resumed run takes from the command line; every other setting is the run's own (its config.json)."""


def check_same_run(args: argparse.Namespace, given: dict, config: TrainConfig, out: Path) -> None:
    """Refuse ``--resume`` of a folder that cannot be continued (its files are checked before any is touched), and
    a setting given (a flag, a ``--config`` value, a ``--set``) that differs from the one the run was trained with:
    the resumed run keeps its own, so the given one would be ignored without a word.  Says on stdout what it
    continues."""
    from agv_mujoco.runs.training import check_resumable

    try:
        saved, state = check_resumable(out)
    except ValueError as exc:
        raise CLIError(f"--resume: {exc}") from None
    keys = _dotted_keys(given) + (["map"] if args.cell_size is not None else [])
    ours, theirs = config.to_dict(), saved.to_dict()
    for key in dict.fromkeys(keys):
        if key.split(".")[0] in RESUME_MAY_CHANGE:
            continue
        new, old = _at(ours, key), _at(theirs, key)
        if key == "map" and map_file(new) is not None and map_file(old) is not None:
            new, old = map_file(new).resolve(), map_file(old).resolve()
        if new != old:
            shown = (lambda v, key=key: f"--{key.replace('_', '-')} {v}") if "." not in key else (
                lambda v, key=key: f"--set {key}={json.dumps(v)}")
            raise CLIError(f"--resume continues {out} as it was trained: {shown(_at(ours, key))} differs from its "
                           f"{shown(_at(theirs, key))}; drop it or start a new run (--force replaces this one, --from "
                           "RUN starts a new stage on another map or task)")
    print(f"resuming {out} at episode {state['episode']} of {config.episodes} ({saved.algo} on {saved.map}, as "
          "trained)")


def _dotted_keys(values: dict, prefix: str = "") -> list[str]:
    return [key for name, value in values.items() for key in
            (_dotted_keys(value, f"{prefix}{name}.") if isinstance(value, dict) and value else [prefix + name])]


def _at(data: dict, key: str):
    for part in key.split("."):
        data = data.get(part) if isinstance(data, dict) else None
    return data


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
