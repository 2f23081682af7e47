"""`--record FILE.mcap` for the commands that run episodes (train, eval, render, transfer), defined once here.

A command adds the flag with `add_record_argument(parser)` and passes ``observers=record_observers(args, ...)`` to
its loop, which closes the recorder like any other observer; for a loop that leaves its observers open,
``with recording(args, ...) as observers:`` closes them.
"""

from __future__ import annotations

import argparse
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from agv_mujoco.observers import RunObserver
from agv_mujoco.recording import open_recorder


def add_record_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--record", type=Path, metavar="FILE.mcap",
                        help="log the run as MCAP (opens in Foxglove; see agv inspect)")


def record_observers(args: argparse.Namespace, *, config: Any = None, seeds: dict[str, Any] | None = None,
                     **options: Any) -> list[RunObserver]:
    """[] without --record; otherwise one recorder, with the command line, `config` and `seeds` as metadata."""
    path: Path | None = args.record
    if path is None:
        return []
    if path.is_dir():
        raise ValueError(f"--record {path} is a directory; give a file name such as {path / 'run.mcap'}")
    path.parent.mkdir(parents=True, exist_ok=True)
    arguments = {k: v for k, v in vars(args).items() if k != "func"}
    return [open_recorder(path, command=f"agv {args.command}", arguments=arguments, config=config, seeds=seeds,
                          **options)]


@contextmanager
def recording(args: argparse.Namespace, *, config: Any = None, seeds: dict[str, Any] | None = None,
              **options: Any) -> Iterator[list[RunObserver]]:
    """`record_observers` for loops that do not close their observers (`rendering.render_episode`)."""
    observers = record_observers(args, config=config, seeds=seeds, **options)
    try:
        yield observers
    finally:
        for observer in observers:
            observer.close()
