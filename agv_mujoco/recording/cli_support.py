"""`--record FILE.mcap` and `--live [HOST:PORT]` for the commands that run episodes (train, eval, render,
transfer), defined once here.

A command adds the flags with `add_record_argument(parser)` and passes ``observers=record_observers(args, ...)`` to
its loop, which closes the recorder like any other observer; for a loop that leaves its observers open,
``with recording(args, ...) as observers:`` closes them.  Either flag alone, or both, opens one recorder.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from agv_mujoco.envs.observers import RunObserver
from agv_mujoco.recording import open_recorder
from agv_mujoco.recording.live import DEFAULT_HOST, DEFAULT_PORT, Address, parse_address


def _address(text: str) -> Address:
    try:
        return parse_address(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def add_record_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--record", type=Path, metavar="FILE.mcap",
                        help="log the run as MCAP (opens in Foxglove; see agv inspect)")
    parser.add_argument("--live", type=_address, nargs="?", const=Address(), metavar="HOST:PORT",
                        help=f"stream the run to Foxglove while it goes on (Foxglove WebSocket; default "
                             f"{DEFAULT_HOST}:{DEFAULT_PORT}); with or without --record")


def record_observers(args: argparse.Namespace, *, config: Any = None, seeds: dict[str, Any] | None = None,
                     **options: Any) -> list[RunObserver]:
    """[] without --record or --live; otherwise one recorder, with the command line, `config` and `seeds` as
    metadata; `options` go to `McapRecorder`."""
    path: Path | None = args.record
    live: Address | None = getattr(args, "live", None)
    if path is None and live is None:
        return []
    if path is not None:
        if path.is_dir():
            raise ValueError(f"--record {path} is a directory; give a file name such as {path / 'run.mcap'}")
        path.parent.mkdir(parents=True, exist_ok=True)
    arguments = {k: str(v) if isinstance(v, Address) else v for k, v in vars(args).items()
                 if k != "func" and not k.startswith("_")}
    recorder = open_recorder(path, command=f"agv {args.command}", arguments=arguments, config=config, seeds=seeds,
                             live=live, **options)
    if recorder.live is not None:
        print(f"agv {args.command}: live view at {recorder.live.address} (Foxglove: Open connection -> "
              "Foxglove WebSocket)", file=sys.stderr)
    return [recorder]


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
