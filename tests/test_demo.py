"""`agv demo`, the README's main job: it trains, evaluates, and leaves a playable video and a readable MCAP log."""

from __future__ import annotations

import imageio.v3 as iio
import pytest

from agv_mujoco.cli import main
from agv_mujoco.recording import read_messages

pytestmark = pytest.mark.mujoco


@pytest.mark.slow
def test_demo_trains_films_and_logs(tmp_path, capsys) -> None:
    assert main(["demo", "--episodes", "60", "--tasks", "5", "--out", str(tmp_path), "--no-progress"]) == 0
    out = capsys.readouterr().out
    assert "completion rate (Eq. 13)" in out and out.count("success rate") == 2
    assert (tmp_path / "train" / "policy.pt").exists() and (tmp_path / "train" / "metrics.csv").exists()
    frames = iio.imread(tmp_path / "demo.mp4", index=None)
    assert frames.shape[0] > 30 and frames.shape[1:] == (240, 320, 3)
    topics = {topic for topic, _, _ in read_messages(tmp_path / "demo.mcap")}
    assert {"/camera", "/tf", "/agv/rangefinders", "/rl/step", "/rl/episode"} <= topics
