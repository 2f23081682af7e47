"""Where the ROS 2 profile's recording overhead goes, on the physical evaluation of `scripts/bench/bench_mcap.py`
(the shortest-path policy on the MuJoCo AGV, random tasks on paper-10), in paired rounds (scripts/bench/paired.py):

* ``ros2``: the profile as shipped, against the same run without a recorder (``off``): bench_mcap's figure;
* ``ros2, no channel writes``: the same recorder and ROS 2 sink, every message built and packed as shipped, but every
  channel write to foxglove-sdk's MCAP writer a no-op, so no message reaches the writer and no chunk is compressed;
  ``ros2`` less this is what foxglove-sdk's writes cost in place;
* ``recorder, no sink``: the recorder with a sink that does nothing (no file, no message built): the recorder's own
  capture, which both profiles pay: the 10 Hz pose samples taken inside the physics loop, the step and episode
  captures, the MJCF text of the world.

It is an instrument for the issue's figure, not a figure with a target: it patches two private seams of the
recorder (`recorder._open_sink`, and `ros2_log._Topic.__init__`, which keeps each topic's channel write) for its
variants, and restores them after each run.

    python scripts/bench/ros2_cost_split.py [--physical-episodes 8] [--repeats 60]
"""

from __future__ import annotations

import contextlib
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any
from unittest import mock

import paired
from bench_mcap import observers_for, shortest_path_episodes

from agv_mujoco.cli import run_script
from agv_mujoco.cli.common import OneLineParser, positive_int
from agv_mujoco.recording import recorder, ros2_log
from agv_mujoco.recording.sink import Sink


class _NoSink(Sink):
    """A sink that keeps nothing: every method a sink has does nothing, so the recorder's capture is all a run pays."""

    wants_estimate = True
    """As the ROS 2 sink: the recorder samples the AGV's estimate beside its pose (where odometry is on)."""
    failed = False

    def failure(self, exc: BaseException) -> Exception | None:
        return None


def _nothing(*_args: Any, **_kwargs: Any) -> None:
    """Stands in for every write of a variant that writes nothing."""


for _name in Sink.__abstractmethods__ | {"motions", "flush", "close"}:
    setattr(_NoSink, _name, _nothing)
_NoSink.__abstractmethods__ = frozenset()


@contextlib.contextmanager
def _no_channel_writes() -> Iterator[None]:
    """Every topic the ROS 2 log opens gets a channel write that does nothing."""
    opened = ros2_log._Topic.__init__

    def topic(self: Any, log: Callable[..., None], msgtype: str, profiles: str) -> None:
        opened(self, _nothing, msgtype, profiles)

    with mock.patch.object(ros2_log._Topic, "__init__", topic):
        yield


VARIANTS: dict[str, Callable[[], contextlib.AbstractContextManager]] = {
    "off": contextlib.nullcontext,
    "ros2": contextlib.nullcontext,
    "ros2, no channel writes": _no_channel_writes,
    "recorder, no sink": lambda: mock.patch.object(recorder, "_open_sink", lambda *_a, **_k: _NoSink()),
}


def sides(episodes: int, log: Path) -> list[paired.Side]:
    """Each variant as one timed physical run, its recorder built inside the timed span (as bench_mcap times it)."""
    def once(variant: str) -> int:
        with VARIANTS[variant]():
            shortest_path_episodes(observers_for("off" if variant == "off" else "ros2", log), episodes)
        return 1

    here = paired.versions("mcap", "foxglove-sdk")
    return [paired.Side(variant, lambda v=variant: paired.timed(lambda: once(v)), here) for variant in VARIANTS]


def main(argv: list[str] | None = None) -> int:
    parser = OneLineParser(description=__doc__.splitlines()[0])
    parser.add_argument("--physical-episodes", type=positive_int, default=8)
    paired.add_arguments(parser, repeats=60)
    args = paired.parse_args(parser, argv)
    started = paired.machine()
    import torch

    torch.set_num_threads(1)
    with tempfile.TemporaryDirectory() as folder:
        variants = sides(args.physical_episodes, Path(folder) / "physical.mcap")
        samples = paired.rounds(variants, args.repeats)
    off, *others = variants
    figures = [paired.overhead(samples, side, off, f"physical evaluation: {side.name} vs off") for side in others]
    print(f"ros2_cost_split: {args.physical_episodes} physical episodes per run; overheads in per cent of the same run "
          "without a recorder")
    return paired.report("ros2_cost_split", figures, args.json, started)


if __name__ == "__main__":
    raise SystemExit(run_script(main))
