"""A real recording process, stopped by a signal mid-episode: SIGINT and SIGTERM close the file cleanly, SIGKILL
loses at most the episode in flight and salvage recovers every episode before it."""

from __future__ import annotations

import signal
import subprocess
import sys
import textwrap

import pytest
from mcap.exceptions import McapError
from mcap.reader import make_reader

from agv_mujoco.recording import topics
from agv_mujoco.recording.inspection import check, tally
from agv_mujoco.recording.salvage import salvage

FINISHED = 3

CHILD = textwrap.dedent(f"""
    import sys, time
    from agv_mujoco.envs.agv_env import AGVEnv
    from agv_mujoco.envs.mdp import MDPConfig
    from agv_mujoco.recording import RecordingWrapper

    env = RecordingWrapper(AGVEnv("paper-10", mdp_config=MDPConfig(max_steps=30)), sys.argv[1])
    for episode in range({FINISHED}):
        env.reset(seed=episode)
        done = False
        while not done:
            done = any(env.step(episode % 4)[2:4])
    env.reset(seed=99)
    for _ in range(5):
        env.step(3)
    print("in flight", flush=True)
    time.sleep(60)
""")


def run_until_in_flight(path, sig: int) -> int:
    # A shell without job control starts background jobs with SIGINT ignored, and Python then never installs its
    # KeyboardInterrupt handler: give the child the default disposition whatever this process inherited.
    child = subprocess.Popen([sys.executable, "-c", CHILD, str(path)], stdout=subprocess.PIPE, text=True,
                             preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        assert child.stdout.readline().strip() == "in flight"
        child.send_signal(sig)
        return child.wait(timeout=30)
    finally:
        child.kill()


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_interrupt_and_terminate_close_the_file(tmp_path, sig):
    path = tmp_path / "run.mcap"
    code = run_until_in_flight(path, sig)
    assert code != 0
    report = check(path)
    assert report.problems == []
    assert report.notes == [f"episode {FINISHED} has 5 steps and no summary (the run stopped during it)"]


def test_sigkill_loses_at_most_the_episode_in_flight(tmp_path):
    path = tmp_path / "run.mcap"
    assert run_until_in_flight(path, signal.SIGKILL) == -signal.SIGKILL
    with path.open("rb") as f, pytest.raises(McapError):  # the stock reader looks for the index at the end
        make_reader(f).get_summary()
    assert any("truncated" in p for p in check(path).problems)
    report = salvage(path, tmp_path / "saved.mcap")
    assert report.episodes == FINISHED and not report.was_complete
    saved = tally(tmp_path / "saved.mcap")
    assert [e["episode"] for e in saved.episodes] == list(range(FINISHED))
    assert all(len(saved.steps[e["episode"]]) == e["steps"] for e in saved.episodes)
    assert check(tmp_path / "saved.mcap").problems == []
    assert {s.topic for s in saved.channel_stats()} >= {topics.STEP, topics.ROOT.tf, topics.MAP}
