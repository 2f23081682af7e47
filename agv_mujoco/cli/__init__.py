"""The `agv` command: it parses arguments and calls the library, nothing else.

Each subcommand lives in its own module with a `register(subparsers)` function; `COMMAND_MODULES` lists them.
Every user error (bad file, bad flag, bad value) and every disk that fails under a file being written ends as one
line on stderr and exit status 2, never a traceback.  SIGINT and SIGTERM stop any command the same way
(`agv_mujoco.core.signals`): the command closes or checkpoints what it has on the way out, one line says so, and
the exit status is 130 or 143.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import os
import sys
import threading
import warnings
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path

from agv_mujoco.cli.common import CLIError, OneLineParser, as_user_errors, examples
from agv_mujoco.core import signals
from agv_mujoco.core.atomic import WriteError

COMMAND_MODULES = (
    "agv_mujoco.cli.demo_cmd",
    "agv_mujoco.cli.map_cmd",
    "agv_mujoco.cli.inspect_cmd",
    "agv_mujoco.cli.render_cmd",
    "agv_mujoco.cli.train_cmd",
    "agv_mujoco.cli.eval_cmd",
    "agv_mujoco.cli.transfer_cmd",
    "agv_mujoco.cli.fleet_cmd",
    "agv_mujoco.cli.bench_cmd",
    "agv_mujoco.cli.sweep_cmd",
    "agv_mujoco.cli.export_cmd",
)


@contextlib.contextmanager
def quiet_libraries() -> Iterator[None]:
    """Library warnings (NumPy overflow, deprecations, gymnasium's checker) never reach the user's terminal: what
    they signal is checked where it matters (a NaN loss stops training with one line, `TrainingDiverged`; config
    values must be finite).  A user who asks for warnings (``python -W ...``, PYTHONWARNINGS) still gets them."""
    if sys.warnoptions:
        yield
        return
    import numpy as np

    with warnings.catch_warnings(), np.errstate(all="ignore"):
        warnings.simplefilter("ignore")
        yield


@contextlib.contextmanager
def quiet_threads() -> Iterator[None]:
    """A library's writer thread that hits a failing disk (TensorBoard's) prints no traceback: the library raises
    the same error in the command's own thread at its next write, where it becomes the one-line `WriteError`."""
    previous = threading.excepthook

    def hook(args: threading.ExceptHookArgs) -> None:
        if not isinstance(args.exc_value, OSError):
            previous(args)

    threading.excepthook = hook
    try:
        yield
    finally:
        threading.excepthook = previous


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(prog="agv", description="Warehouse AGV path planning with B-PER DQN in MuJoCo.",
                           epilog=examples("agv demo", "agv train --map paper-10 --episodes 500 --out runs/p10",
                                           "agv eval --policy runs/p10/policy.pt --map paper-10 --tasks 500"))
    from agv_mujoco import __version__

    parser.add_argument("--version", action="version", version=f"agv-mujoco {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=OneLineParser)
    sub.required = True
    for name in COMMAND_MODULES:
        importlib.import_module(name).register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    with signals.interruptible():  # from the start: a Ctrl-C while the parser loads is one line too
        try:
            parser = build_parser()
            argv = list(sys.argv[1:] if argv is None else argv)
            args = parser.parse_args(argv)
        except signals.Interrupted as exc:
            print(f"agv: {exc.message()}", file=sys.stderr)
            return exc.exit_code
        return _run(lambda: args.func(args), f"agv {args.command}")


def run_script(main: Callable[[], int | None]) -> int:
    """A script of scripts/ run as the `agv` commands are: ``raise SystemExit(run_script(main))``, with `main`
    parsing its arguments with a `OneLineParser` (bad arguments: one line, exit 2) and the CLI's argument types
    and checks (`agv_mujoco.cli.common`); its errors, a full disk and SIGINT/SIGTERM then end as they do for a
    command: one line on stderr, exit 2, 130 or 143."""
    def work() -> int | None:
        with as_user_errors():
            return main()

    with signals.interruptible():
        return _run(work, Path(sys.argv[0]).name)


def _run(work: Callable[[], int | None], name: str) -> int:
    """`work` with every way it can stop turned into an exit status and at most one line on stderr."""
    try:
        with quiet_libraries(), quiet_threads():
            return int(work() or 0)
    except (CLIError, WriteError) as exc:
        message = " ".join(str(exc).split())  # one line, whatever the library put in it
        print(f"{name}: {message}", file=sys.stderr)
        return exc.code if isinstance(exc, CLIError) else 2
    except signals.Interrupted as exc:
        print(f"{name}: {exc.message()}", file=sys.stderr)
        return exc.exit_code
    except RuntimeError as exc:
        if "MUJOCO_GL" not in str(exc):  # MuJoCo refuses to import with a MUJOCO_GL it does not know
            raise
        print(f"{name}: {exc} (headless machines use MUJOCO_GL=egl)", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"{name}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # `agv ... | head` closed the pipe: not an error worth a traceback
        with contextlib.suppress(OSError):  # nor is the flush at exit into the same closed pipe
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
