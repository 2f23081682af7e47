"""`--record FILE.mcap`, `--profile foxglove|ros2` and `--live [HOST:PORT]` for the commands that run episodes
(train, eval, render, transfer), defined once here.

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
from agv_mujoco.recording.recorder import PROFILES


def _address(text: str) -> Address:
    try:
        return parse_address(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def add_record_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--record", type=Path, metavar="FILE.mcap",
                        help="log the run as MCAP (opens in Foxglove; see agv inspect)")
    add_profile_argument(parser)
    parser.add_argument("--live", type=_address, nargs="?", const=Address(), metavar="HOST:PORT",
                        help=f"stream the run to Foxglove while it goes on (Foxglove WebSocket; default "
                             f"{DEFAULT_HOST}:{DEFAULT_PORT}); with or without --record")


def add_profile_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--profile", choices=PROFILES, default="foxglove",
                        help="what --record writes: foxglove (Foxglove's schemas, JSON RL records) or ros2 (ROS 2 "
                             "messages with REP-105 frames that ros2 bag play -s mcap replays; docs/how-to/ros2.md)")


def check_profile(args: argparse.Namespace) -> None:
    """Refuse, before any work, a ROS 2 profile without a file or beside the (Foxglove) live view."""
    if getattr(args, "profile", "foxglove") != "ros2":
        return
    if getattr(args, "live", None) is not None:
        raise ValueError("--live streams the Foxglove profile; drop --live or --profile ros2")
    if args.record is None:
        raise ValueError("--profile ros2 says what --record writes; give --record FILE.mcap")


def record_observers(args: argparse.Namespace, *, config: Any = None, seeds: dict[str, Any] | None = None,
                     **options: Any) -> list[RunObserver]:
    """[] without --record or --live; otherwise one recorder, with the command line, `config` and `seeds` as
    metadata; `options` go to `McapRecorder`."""
    check_profile(args)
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
                             live=live, profile=getattr(args, "profile", "foxglove"), **options)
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
