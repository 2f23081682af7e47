"""Salvage at random cut points recovers every episode that was flushed before the cut."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from agv_mujoco.envs.agv_env import AGVEnv
from agv_mujoco.envs.mdp import MDPConfig
from agv_mujoco.recording import RecordingWrapper
from agv_mujoco.recording.inspection import check, tally
from agv_mujoco.recording.salvage import salvage

EPISODES = 6


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    """A log and, for each episode, the file size right after its end was flushed."""
    path = tmp_path_factory.mktemp("salvage") / "run.mcap"
    env = RecordingWrapper(AGVEnv("paper-10", mdp_config=MDPConfig(max_steps=25)), path)
    rng = np.random.default_rng(1)
    flushed = []
    for episode in range(EPISODES):
        env.reset(seed=episode)
        done = False
        while not done:
            done = any(env.step(int(rng.integers(4)))[2:4])
        flushed.append(path.stat().st_size)
    env.close()
    return path.read_bytes(), flushed


@settings(max_examples=25, deadline=None)
@given(per_million=st.integers(0, 1_000_000))  # integers: another test's library may have set flush-to-zero,
def test_every_flushed_episode_survives_a_cut(recorded, tmp_path_factory, per_million):  # which hypothesis refuses
    data, flushed = recorded
    cut = 8 + per_million * (len(data) - 8) // 1_000_000  # keep the magic: a file without it is not MCAP at all
    folder = tmp_path_factory.mktemp("cut")
    (folder / "cut.mcap").write_bytes(data[:cut])
    report = salvage(folder / "cut.mcap", folder / "saved.mcap")
    expected = sum(size <= cut for size in flushed)
    assert report.episodes >= expected
    saved = tally(folder / "saved.mcap")
    assert [e["episode"] for e in saved.episodes] == list(range(report.episodes))
    assert saved.scan.complete and check(folder / "saved.mcap").problems == []


def test_a_complete_file_is_rewritten_whole(recorded, tmp_path):
    data, _ = recorded
    (tmp_path / "whole.mcap").write_bytes(data)
    report = salvage(tmp_path / "whole.mcap", tmp_path / "copy.mcap")
    assert report.was_complete and report.episodes == EPISODES and report.in_flight == {}
    assert tally(tmp_path / "copy.mcap").messages == report.messages == tally(tmp_path / "whole.mcap").messages


def test_salvage_refuses_to_overwrite_its_source(recorded, tmp_path):
    (tmp_path / "a.mcap").write_bytes(recorded[0])
    with pytest.raises(ValueError, match="new file"):
        salvage(tmp_path / "a.mcap", tmp_path / "a.mcap")


def test_a_damaged_chunk_costs_only_its_own_episode(recorded, tmp_path):
    data, flushed = recorded
    damaged = bytearray(data)
    damaged[(flushed[1] + flushed[2]) // 2] ^= 0xFF  # inside the chunk of episode 2
    (tmp_path / "bad.mcap").write_bytes(bytes(damaged))
    assert any(p.startswith("damaged chunk") for p in check(tmp_path / "bad.mcap").problems)
    report = salvage(tmp_path / "bad.mcap", tmp_path / "saved.mcap")
    saved = tally(tmp_path / "saved.mcap")
    assert len(report.damaged) == 1 and [e["episode"] for e in saved.episodes] == [0, 1, 3, 4, 5]
    assert check(tmp_path / "saved.mcap").problems == []
