"""What every subcommand shares: one error path, argument checks that run before any work, help that explains.

The one error path: a user error is a `CLIError` (or a `ValueError`/`OSError` from the library, turned into one by
`user_errors`), printed by `agv_mujoco.cli.main` as one line on stderr, exit status 2, no traceback.  Commands call
`check_paths` first, so a missing input, an output that cannot be written, or an output that would overwrite an
input is refused before anything runs; `config_overrides` checks ``--set SECTION.KEY=VALUE`` values (and the
deprecated ``--mdp``/``--physics KEY=VALUE`` forms) against the config dataclasses' declared field types and ranges
(`agv_mujoco.core.typed_config`).
"""

from __future__ import annotations

import argparse
import contextlib
import difflib
import os
import sys
import tempfile
from collections.abc import Callable, Iterable, Iterator, Mapping
from functools import wraps
from pathlib import Path
from typing import Any, NoReturn

from agv_mujoco.core.atomic import WriteError
from agv_mujoco.core.spelling import aliases, canonical_choice
from agv_mujoco.core.typed_config import ConfigError, build_config, check_values, merge, nest, parse_assignments
from agv_mujoco.maps.dynamic import split_dynamic
from agv_mujoco.maps.layout import N_ACTIONS, LayoutError
from agv_mujoco.maps.specs import split_cell_size, with_cell_size
from agv_mujoco.worlds.base import MIN_CELL_SIZE


class CLIError(Exception):
    """A user error: printed as one line on stderr, the command exits with `code`."""

    def __init__(self, message: str, code: int = 2):
        super().__init__(message)
        self.code = code


class HelpFormatter(argparse.RawDescriptionHelpFormatter):
    """Keeps the examples epilog as written and appends "(default: X)" to a flag's help unless it says already."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        default = action.default
        unset = default is None or default is False or default is argparse.SUPPRESS or default == []
        if action.option_strings and not unset and "default" not in text:
            text += " (default: %(default)s)"
        return text


class OneLineParser(argparse.ArgumentParser):
    """argparse prints usage plus the error; we print one line naming the problem and point at --help."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        kwargs.setdefault("formatter_class", HelpFormatter)
        super().__init__(*args, **kwargs)

    def error(self, message: str) -> NoReturn:
        print(f"{self.prog}: {message} (see {self.prog} --help)", file=sys.stderr)
        raise SystemExit(2)


def examples(*lines: str) -> str:
    """The epilog every `agv` help ends with: two or three command lines a user can copy."""
    return "examples:\n" + "\n".join(f"  {line}" for line in lines)


def _number(text: str, kind: type) -> Any:
    try:
        return kind(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"invalid {'integer' if kind is int else 'number'}: {text!r}") from None


def positive_float(text: str) -> float:
    """argparse type for a number that must be > 0 (a temperature, a rate)."""
    value = _number(text, float)
    if not 0 < value < float("inf"):
        raise argparse.ArgumentTypeError(f"must be a positive number, got {text}")
    return value


def non_negative_float(text: str) -> float:
    """argparse type for a finite number that may be 0 (a noise level, a delay)."""
    value = _number(text, float)
    if not 0 <= value < float("inf"):
        raise argparse.ArgumentTypeError(f"must be 0 or more, got {text}")
    return value


def positive_ints(text: str) -> list[int]:
    """argparse type for a comma-separated list of counts of at least 1 ("8,16,32")."""
    try:
        values = [int(part) for part in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected whole numbers separated by commas, such as 8,16,32, got "
                                         f"{text!r}") from None
    if min(values) < 1:
        raise argparse.ArgumentTypeError(f"each must be at least 1, got {text}")
    return values


def unit_float(text: str) -> float:
    """argparse type for a fraction in [0, 1] (a density)."""
    value = _number(text, float)
    if not 0 <= value <= 1:
        raise argparse.ArgumentTypeError(f"must be between 0 and 1, got {text}")
    return value


def positive_int(text: str) -> int:
    """argparse type for a count that must be at least 1 (episodes, tasks, moves, workers)."""
    value = _number(text, int)
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be at least 1, got {text}")
    return value


def non_negative_int(text: str) -> int:
    """argparse type for a count that may be 0."""
    value = _number(text, int)
    if value < 0:
        raise argparse.ArgumentTypeError(f"must be 0 or more, got {text}")
    return value


def choice_argument(choices: Iterable[str], help: str) -> dict[str, Any]:
    """`add_argument` keywords for a choice among `choices` that also takes each one's other English spelling
    (``--planner prioritized`` is ``prioritised``, `agv_mujoco.core.spelling`), stored as the canonical name and
    listed in the help beside the choices."""
    choices = tuple(choices)

    def canonical(text: str) -> str:
        return canonical_choice(text, choices) or text  # an unknown name is left for argparse's choices to refuse

    others = aliases(choices)
    spelled = "; accepts " + ", ".join(f"{alias} for {name}" for alias, name in others.items()) if others else ""
    return {"type": canonical, "choices": choices, "help": help + spelled}


MAX_SEED = 2**32 - 1
"""The largest seed: every generator a seed reaches (NumPy's, torch's, Python's) takes it whole."""
BASELINE_PREFIX = "baseline:"
"""``--policy baseline:NAME`` names a baseline planner instead of a policy file."""


def seed_value(text: str) -> int:
    """argparse type for a seed: 0 to `MAX_SEED`."""
    value = non_negative_int(text)
    if value > MAX_SEED:
        raise argparse.ArgumentTypeError(f"must be at most {MAX_SEED}, got {text}")
    return value


def add_seed_argument(parser: argparse.ArgumentParser, what: str) -> None:
    parser.add_argument("--seed", type=seed_value, default=0, help=f"random seed for {what}")


def add_progress_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--no-progress", action="store_true",
                        help="no progress bar (there is none either when stderr is not a terminal)")


def show_progress(args: argparse.Namespace) -> bool:
    """A progress bar only for a person watching: not with --no-progress, not into a file or a pipe."""
    return not args.no_progress and sys.stderr.isatty()


def add_acting_arguments(parser: argparse.ArgumentParser) -> None:
    """How a trained policy chooses actions, the same in every command that runs one (eval, transfer)."""
    parser.add_argument("--mode", choices=("greedy", "softmax"), default="greedy",
                        help="greedy: the best action by Q; softmax: sample by softmax(Q / tau)")
    parser.add_argument("--tau", type=positive_float,
                        help="softmax temperature, no unit (default: the policy's final training tau)")
    parser.add_argument("--loop-memory", action="store_true",
                        help="greedy mode: in a cell seen before, take the least-tried action (ties by Q); uses the "
                             "AGV's own cell (its localisation), which the observation lacks")


def add_set_argument(parser: argparse.ArgumentParser, sections: Mapping[str, type], example: str) -> None:
    """``--set SECTION.KEY=VALUE ...``: config options by dotted key, several per flag and the flag repeatable."""
    named = ", ".join(f"{section}.KEY for {cls.__name__}" for section, cls in sections.items())
    parser.add_argument("--set", action="extend", nargs="+", default=[], metavar="SECTION.KEY=VALUE",
                        help=f"set config options by dotted key ({named}), each checked against its type and range, "
                             f"e.g. --set {example}; several per flag, repeatable; the last one given wins")


def add_legacy_set_argument(parser: argparse.ArgumentParser, flag: str, section: str) -> None:
    """A deprecated ``--mdp/--physics KEY=VALUE`` flag: still accepted, the same as ``--set SECTION.KEY=VALUE``."""
    parser.add_argument(flag, action="append", default=[], metavar="KEY=VALUE",
                        help=f"deprecated: the same as --set {section}.KEY=VALUE")


def config_overrides(args: argparse.Namespace, sections: Mapping[str, type], legacy: Mapping[str, str] = {},  # noqa: B006
                     undotted: str | None = None) -> tuple[dict[str, Any], str | None]:
    """The command's ``--set`` items and its deprecated flags (`legacy`: flag -> section, e.g. ``{"--mdp": "mdp"}``)
    as one nested mapping of section overrides, ``--set`` winning; plus the deprecation line to print once the
    command goes ahead (None if only dotted ``--set`` was used).  Each source is checked under the flag the user
    typed, so a refusal names it; an undotted ``--set KEY=VALUE`` is section `undotted`'s (deprecated) when given,
    else refused.  Rules across fields apply when the caller builds its config from the result."""
    layers: list[dict[str, Any]] = []
    deprecated: list[str] = []
    for flag, section in legacy.items():
        items = getattr(args, flag.lstrip("-").replace("-", "_"))
        if items:
            values = parse_assignments(items, flag)
            check_values(sections[section], values, flag)
            layers.append({section: values})
            deprecated.append(f"{flag} KEY=VALUE is now --set {section}.KEY=VALUE")
    dotted = parse_assignments(args.set, "--set")
    plain = {key: value for key, value in dotted.items() if "." not in key}
    if undotted is not None and plain:
        check_values(sections[undotted], plain, "--set")
        dotted = {key if "." in key else f"{undotted}.{key}": value for key, value in dotted.items()}
        deprecated.append(f"--set KEY=VALUE without a section is now --set {undotted}.KEY=VALUE")
    nested = nest(dotted, "--set")
    for name, values in nested.items():
        if name not in sections or not isinstance(values, dict):
            close = difflib.get_close_matches(name, list(sections), n=1)
            raise ConfigError(f"--set {name}: options are named SECTION.KEY with SECTION one of "
                              f"{', '.join(sections)}{f'; did you mean {close[0]}?' if close else ''}")
        check_values(sections[name], values, "--set", f"{name}.")
    layers.append(nested)
    return merge(*layers), ("deprecated: " + "; ".join(deprecated) if deprecated else None)


def add_physics_arguments(parser: argparse.ArgumentParser, example: str) -> None:
    """``--set physics.KEY=VALUE ...`` and the deprecated ``--physics KEY=VALUE``, for a command (or script) whose only
    config is the physical world's (`physics_overrides` reads them)."""
    from agv_mujoco.worlds.mujoco.config import PhysicsConfig

    add_set_argument(parser, {"physics": PhysicsConfig}, example)
    add_legacy_set_argument(parser, "--physics", "physics")


def physics_overrides(args: argparse.Namespace) -> tuple[dict[str, Any], str | None]:
    """``--set physics.KEY=VALUE`` (and the deprecated ``--physics KEY=VALUE``) as ``{KEY: typed value}``, the whole
    `PhysicsConfig` built once so that rules across fields apply; and the deprecation line, as `config_overrides`."""
    from agv_mujoco.worlds.mujoco.config import PhysicsConfig

    overrides, deprecated = config_overrides(args, {"physics": PhysicsConfig}, {"--physics": "physics"})
    values = overrides.get("physics", {})
    config = build_config(PhysicsConfig, values, "--set" if args.set else "--physics")
    return {name: getattr(config, name) for name in values}, deprecated


def report_deprecated(args: argparse.Namespace, line: str | None) -> None:
    """The one stderr line that names the deprecated forms a command was given (once it has checked them)."""
    if line is not None:
        print(f"agv {args.command}: {line}", file=sys.stderr)


def check_paths(inputs: Mapping[str, Path | None] = {}, outputs: Mapping[str, Path | None] = {},  # noqa: B006
                folders: Mapping[str, tuple[Path | None, Iterable[str]]] = {}) -> None:  # noqa: B006
    """Refuse, before any work, a missing or unreadable input, an output that cannot be written, an output that is
    one of the inputs or another output, and an input or output that is one of the files an output folder owns
    (`folders`: ``{"--out": (run folder, the names the run writes in it)}``, e.g. ``--record r/policy.pt`` for the
    run folder r).  Keys are the flags (``{"--policy": path}``); None values are skipped."""
    given_inputs = {flag: path for flag, path in inputs.items() if path is not None}
    given_outputs = {flag: path for flag, path in outputs.items() if path is not None}
    for flag, path in given_inputs.items():
        check_input_file(path, flag)
    seen: dict[str, str] = {os.path.realpath(path): flag for flag, path in given_inputs.items()}
    for flag, path in given_outputs.items():
        check_output_file(path, flag)
        other = seen.get(os.path.realpath(path))
        if other is not None:
            kind = "input" if other in given_inputs else "output"
            raise CLIError(f"{flag} {path} is also the {other} {kind}; writing it would destroy that file")
        seen[os.path.realpath(path)] = flag
    for folder_flag, (folder, owned) in folders.items():
        if folder is None:
            continue
        root = Path(os.path.realpath(folder))
        for flag, path in (*given_inputs.items(), *given_outputs.items()):
            real = Path(os.path.realpath(path))
            for name in owned:
                if real == root / name or root / name in real.parents:
                    raise CLIError(f"{flag} {path} is the {name} of {folder_flag} {folder}, which the run writes "
                                   "itself; give another path")


def load_map(spec: str, flag: str = "--map", physical: bool = False) -> Any:
    """`agv_mujoco.maps.specs.resolve(spec)`, with a bad map refused as a line that names the flag and the map; with
    `physical` (the command builds the MuJoCo world) every cell size the spec gives is checked against the AGV and
    its rangefinders here, before any file is written, rather than when the first world is built."""
    from agv_mujoco.maps.specs import resolve

    try:
        source = resolve(spec)
    except (LayoutError, ValueError, OSError) as exc:
        raise CLIError(f"{flag} {spec}: {error_text(exc)}") from None
    if physical:
        from agv_mujoco.worlds.mujoco import PhysicsConfig
        from agv_mujoco.worlds.mujoco.builder import check_cell_size

        sizes = {layout.cell_size for layout in source.layouts} if source.fixed else {source.cell_size or 1.0}
        for size in sorted(sizes):
            try:
                check_cell_size(size, PhysicsConfig().rangefinder_range)
            except ValueError as exc:
                raise CLIError(f"{flag} {spec}: {exc}") from None
    return source


def load_planner(name: str, loop_memory: bool, like: Path | None = None, waits: bool = False
                 ) -> tuple[Any, bool, str]:
    """``--policy``: a policy file, or ``baseline:NAME`` (`agv_mujoco.agents.baselines`) under the MDP of `like` (a
    policy file) or of the generalist preset, so `agv eval` and `agv transfer` run a baseline beside a learned
    planner; returns (planner, loop memory, whose MDP it is). `waits`: the map has moving obstacles, so the untrained
    network gets the fifth output (wait) a policy trained there has."""
    from agv_mujoco.agents.baseline_registry import BASELINE_NAMES, make_baseline, untrained_policy
    from agv_mujoco.agents.presets import preset, preset_mdp
    from agv_mujoco.envs.mdp import MDPConfig

    if not name.startswith(BASELINE_PREFIX):
        return load_policy_file(Path(name)), loop_memory, name
    baseline = name.removeprefix(BASELINE_PREFIX)
    if baseline not in BASELINE_NAMES:
        raise CLIError(f"--policy: unknown baseline {baseline!r}; choose one of {', '.join(BASELINE_NAMES)}")
    if like is not None:
        model = load_policy_file(like)
        mdp, learner, source = MDPConfig(**model.mdp), model.config, str(like)
    else:
        mdp, learner, source = preset_mdp("generalist"), preset("generalist"), "the generalist preset"
    if baseline == "untrained":
        return untrained_policy(mdp, learner, actions=N_ACTIONS + 1 if waits else N_ACTIONS), True, source
    if loop_memory:
        raise CLIError(f"--loop-memory: the {baseline} baseline has no Q-values to rank")
    try:
        return make_baseline(baseline, mdp), False, source
    except ValueError as exc:  # the mapping planner needs a window observation
        raise CLIError(f"--policy {name}: {exc}") from None


def load_policy_file(path: Path, flag: str = "--policy") -> Any:
    """`agv_mujoco.agents.load_policy(path)`, with a file that is not a policy refused naming the flag."""
    from agv_mujoco.agents import load_policy

    try:
        return load_policy(path)
    except (ValueError, OSError, KeyError) as exc:
        raise CLIError(f"{flag} {path}: {error_text(exc)}") from None


def check_policy_fits(policy: Any, spec: str, path: Path, flag: str = "--policy") -> None:
    """Refuse, before any file is opened, a policy whose network does not take the observation an AGV gets on
    `spec` under the policy's own MDP settings: a fleet policy (its observation is the fleet's) on a single AGV."""
    from agv_mujoco.envs.agv_env import AGVEnv
    from agv_mujoco.envs.mdp import MDPConfig

    wanted = policy.module.spec.obs_dim
    try:
        given = AGVEnv(spec, mdp_config=MDPConfig(**policy.mdp)).observation_space.shape[0]
    except (TypeError, ValueError) as exc:
        raise CLIError(f"{flag} {path}: its MDP settings do not build an env ({exc})") from None
    if given != wanted:
        kind = ("a fleet policy (it takes the fleet's observation): agv fleet --policy runs it"
                if "fleet_observation" in policy.meta else "its network does not take this MDP's observation")
        raise CLIError(f"{flag} {path} takes {wanted}-D observations and an AGV on {spec} gives {given}-D; {kind}")


def error_text(exc: BaseException) -> str:
    """An exception as the tail of a one-line message (an OSError by its strerror, without the errno)."""
    return exc.strerror if isinstance(exc, OSError) and exc.strerror else str(exc)


def require_rendering() -> None:
    """Refuse, before any work, a command that writes video on a machine where MuJoCo cannot render offscreen."""
    from agv_mujoco.runs.rendering import OffscreenUnavailable, check_offscreen_rendering

    try:
        check_offscreen_rendering()
    except OffscreenUnavailable as exc:
        raise CLIError(str(exc)) from None


def map_file(spec: str) -> Path | None:
    """The file a map spec names, when it names one (not a shipped name or a generator), so outputs can be checked
    against it."""
    path = Path(split_cell_size(split_dynamic(spec)[0])[0])
    return path if path.is_file() else None


def add_cell_size_argument(parser: argparse.ArgumentParser) -> None:
    """``--cell-size`` for every command that builds a physical world (`agv_mujoco.maps.specs`: ``MAP@METRES``)."""
    parser.add_argument("--cell-size", type=positive_float, metavar="METRES",
                        help="side of one grid cell in metres; the MuJoCo warehouse, the AGV's moves, timeouts and "
                             f"sensing thresholds scale with it; the AGV needs at least {MIN_CELL_SIZE:.2f} m to turn "
                             "in a cell and "
                             "the 8 m rangefinders allow up to 8.18 m (default: the map file's 'cell_size:' header, "
                             "else 1 m)")


def add_dynamic_argument(parser: argparse.ArgumentParser) -> None:
    """``--dynamic`` for every command that runs an AGV on a map: people and forklifts in the aisles
    (`agv_mujoco.maps.dynamic`), carried as the map spec's ``+dynamic:...`` suffix into configs and reports."""
    parser.add_argument("--dynamic", metavar="KEY=VALUE,...", nargs="?", const="",
                        help="people and forklifts in the aisles, e.g. people=4,forklifts=1,speed=1.2,reactive=false "
                             "(alone: those defaults); options: people, forklifts, speed, forklift_speed (<= 2 m/s), "
                             "reactive, dwell, near_miss, contact_reward, near_miss_reward, memory_decay, horizon, "
                             "step_seconds (docs: Explanation, moving obstacles)")


def dynamic_map(spec: str, options: str | None, flag: str = "--dynamic") -> str:
    """`spec` with the moving obstacles of ``--dynamic`` `options` as its suffix (`spec` itself for None), the
    options checked before any work."""
    if options is None:
        return spec
    from agv_mujoco.core.typed_config import ConfigError
    from agv_mujoco.maps.dynamic import parse_dynamic, with_dynamic

    try:
        return with_dynamic(spec, parse_dynamic(options, flag))
    except ConfigError as exc:
        raise CLIError(str(exc)) from None


def sized_map(args: argparse.Namespace, physical: bool = True) -> str:
    """``args.map`` with ``--cell-size`` applied, the size checked against the AGV and its rangefinders before any
    work when the command builds a physical world."""
    if args.cell_size is not None and physical:
        from agv_mujoco.worlds.mujoco import PhysicsConfig
        from agv_mujoco.worlds.mujoco.builder import check_cell_size

        try:
            check_cell_size(args.cell_size, PhysicsConfig().rangefinder_range)
        except ValueError as exc:
            raise CLIError(f"--cell-size: {exc}") from None
    return dynamic_map(with_cell_size(args.map, args.cell_size), getattr(args, "dynamic", None))


def check_input_file(path: Path, flag: str) -> None:
    if not path.exists():
        raise CLIError(f"{flag} {path}: no such file")
    if path.is_dir():
        raise CLIError(f"{flag} {path} is a directory, not a file")
    if not os.access(path, os.R_OK):
        raise CLIError(f"{flag} {path}: permission denied")


def check_output_file(path: Path, flag: str) -> None:
    """`path` can be created or replaced: not a folder, in a folder (or under one that can be made) we can write."""
    if path.is_dir():
        raise CLIError(f"{flag} {path} is a directory; give a file name such as {path / ('out' + _suffix(flag))}")
    if path.exists() and not os.access(path, os.W_OK):
        raise CLIError(f"{flag} {path}: permission denied")
    _check_writable_folder(path.parent, flag, path)


def check_output_dir(path: Path, flag: str) -> None:
    """`path` is or can become a folder we can write in."""
    if path.exists() and not path.is_dir():
        raise CLIError(f"{flag} {path} is a file, not a folder")
    _check_writable_folder(path, flag, path)


def _check_writable_folder(folder: Path, flag: str, shown: Path) -> None:
    """Write a probe file in `folder`, or in its nearest existing ancestor when it does not exist yet: a permission
    bit, a read-only file system or a pseudo file system (/proc) all fail here, before the work."""
    existing = folder.absolute()
    while not existing.exists():
        existing = existing.parent
    if not existing.is_dir():
        raise CLIError(f"{flag} {shown}: {existing} is a file, so nothing can be written under it")
    try:
        with tempfile.TemporaryFile(dir=existing, prefix=".agv-probe-"):
            pass
    except OSError as exc:
        raise CLIError(f"{flag} {shown}: cannot write in {existing} ({exc.strerror or exc})") from None


def _suffix(flag: str) -> str:
    return {"--record": ".mcap", "--json": ".json", "--csv": ".csv", "--salvage": ".mcap", "--png": ".png"}.get(
        flag, "")


def user_errors(func: Callable[[argparse.Namespace], Any]) -> Callable[[argparse.Namespace], Any]:
    """Decorate a subcommand so that bad maps, missing files and bad values become a `CLIError`."""

    @wraps(func)
    def run(args: argparse.Namespace) -> Any:
        with as_user_errors():
            return func(args)

    return run


@contextlib.contextmanager
def as_user_errors() -> Iterator[None]:
    """Inside the block, bad maps, missing files and bad values become a `CLIError` (`user_errors`, and
    `agv_mujoco.cli.run_script` for the scripts)."""
    try:
        yield
    except (WriteError, BrokenPipeError):
        raise  # already one line naming the file / a reader that left (`agv_mujoco.cli.main` handles both)
    except (LayoutError, ValueError) as exc:
        raise CLIError(str(exc)) from None
    except FileNotFoundError as exc:
        raise CLIError(f"no such file: {exc.filename}") from None
    except IsADirectoryError as exc:
        raise CLIError(f"{exc.filename} is a directory") from None
    except PermissionError as exc:
        raise CLIError(f"permission denied: {exc.filename}") from None
    except OSError as exc:
        raise CLIError(f"{exc.filename}: {error_text(exc)}" if exc.filename else error_text(exc)) from None
