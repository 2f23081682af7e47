"""scripts/bench/ros2_cost_split.py, the instrument behind the ROS 2 profile's cost split: each variant must leave out
exactly what it says, or its figure measures something else without a word."""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "scripts" / "bench"))
import ros2_cost_split  # noqa: E402
from bench_mcap import observers_for, ros2_log_path, shortest_path_episodes  # noqa: E402

from agv_mujoco.recording.inspection import tally  # noqa: E402


def test_the_variant_without_channel_writes_builds_the_log_but_writes_no_message(tmp_path: Path) -> None:
    shipped, unwritten = tmp_path / "shipped.mcap", tmp_path / "unwritten.mcap"
    shortest_path_episodes(observers_for("ros2", shipped), 1)
    with ros2_cost_split.VARIANTS["ros2, no channel writes"]():
        shortest_path_episodes(observers_for("ros2", unwritten), 1)
    assert tally(ros2_log_path(shipped)).messages > 100
    written = tally(ros2_log_path(unwritten))
    assert written.messages == 0
    assert written.metadata, "the run's metadata is still written: only channel writes are left out"


def test_the_variant_without_a_sink_opens_no_file_and_restores_the_recorder(tmp_path: Path) -> None:
    log = tmp_path / "none.mcap"
    with ros2_cost_split.VARIANTS["recorder, no sink"]():
        shortest_path_episodes(observers_for("ros2", log), 1)
    assert not ros2_log_path(log).exists()
    shortest_path_episodes(observers_for("ros2", log), 1)  # after the variant: the shipped recorder again
    assert tally(ros2_log_path(log)).messages > 100
