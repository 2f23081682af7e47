"""What every subcommand shares: one-line errors with exit 2, and turning library errors into them."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable
from functools import wraps
from typing import Any, NoReturn

from agv_mujoco.layout import LayoutError


class CLIError(Exception):
    """A user error: printed as one line on stderr, the command exits with `code`."""

    def __init__(self, message: str, code: int = 2):
        super().__init__(message)
        self.code = code


class OneLineParser(argparse.ArgumentParser):
    """argparse prints usage plus the error; we print one line naming the problem and point at --help."""

    def error(self, message: str) -> NoReturn:
        print(f"{self.prog}: {message} (see {self.prog} --help)", file=sys.stderr)
        raise SystemExit(2)


def positive_float(text: str) -> float:
    """argparse type for a number that must be > 0 (a temperature, a rate)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"invalid number: {text!r}") from None
    if not value > 0:
        raise argparse.ArgumentTypeError(f"must be positive, got {text}")
    return value


def add_acting_arguments(parser: argparse.ArgumentParser) -> None:
    """How a trained policy chooses actions, the same in every command that runs one (eval, transfer)."""
    parser.add_argument("--mode", choices=("greedy", "softmax"), default="greedy")
    parser.add_argument("--tau", type=positive_float,
                        help="softmax temperature (default: the policy's final training tau)")
    parser.add_argument("--loop-memory", action="store_true",
                        help="greedy mode: in a cell seen before, take the least-tried action (ties by Q)")


def user_errors(func: Callable[[argparse.Namespace], Any]) -> Callable[[argparse.Namespace], Any]:
    """Decorate a subcommand so that bad maps, missing files and bad values become a `CLIError`."""

    @wraps(func)
    def run(args: argparse.Namespace) -> Any:
        try:
            return func(args)
        except (LayoutError, ValueError) as exc:
            raise CLIError(str(exc)) from None
        except FileNotFoundError as exc:
            raise CLIError(f"no such file: {exc.filename}") from None
        except IsADirectoryError as exc:
            raise CLIError(f"{exc.filename} is a directory") from None
        except PermissionError as exc:
            raise CLIError(f"permission denied: {exc.filename}") from None

    return run
