"""Algorithm 1 end to end: a seeded run learns a small map, writes its run directory, repeats itself exactly,
resumes bit-for-bit, and calls its observers."""

import json
import time

import pytest

from agv_mujoco.agents import load_policy
from agv_mujoco.training import METRIC_FIELDS, TrainConfig, read_metrics, train

SMALL_MAP = "S..#..\n.#....\n...#.#\n.#....\n...##.\n.#...G\n"


@pytest.fixture()
def small_map(tmp_path):
    path = tmp_path / "small.txt"
    path.write_text(SMALL_MAP)
    return str(path)


def test_bper_learns_a_small_map_in_under_a_minute(small_map, tmp_path):
    # CPU time, not wall time: the machines are shared, and a busy neighbour should not fail this test
    start = time.process_time()
    result = train(TrainConfig(algo="bper", map=small_map, episodes=150, seed=0, out=str(tmp_path / "run")),
                   progress=False, tensorboard=False)
    assert time.process_time() - start < 60
    assert result.completion_rate >= 0.9  # Eq. 13 over all 150 episodes
    assert sum(row["success"] for row in result.metrics[-50:]) >= 45


def test_run_directory_and_determinism(small_map, tmp_path):
    runs = []
    for name in ("a", "b"):
        config = TrainConfig(algo="per", map=small_map, episodes=15, seed=7, out=str(tmp_path / name))
        runs.append(train(config, progress=False, tensorboard=name == "a"))
    a, b = (tmp_path / "a"), (tmp_path / "b")
    assert (a / "metrics.csv").read_bytes() == (b / "metrics.csv").read_bytes()
    assert (a / "metrics.csv").read_text().splitlines()[0] == ",".join(METRIC_FIELDS)
    assert list((a / "tb").glob("events.out.tfevents.*"))
    saved = json.loads((a / "config.json").read_text())
    assert saved["train"]["seed"] == 7 and saved["learner"]["replay"] == "prioritized"
    assert saved["mdp"]["rho"] == "divide"
    policy = load_policy(a / "policy.pt")
    assert policy.config.algo == "per" and policy.spec["obs_dim"] == 6
    rows = read_metrics(a / "metrics.csv")
    assert [r["episode"] for r in rows] == list(range(15))
    assert rows[-1]["completion_rate"] == pytest.approx(sum(r["success"] for r in rows) / 15)
    assert [r["epsilon"] for r in rows[:2]] == [1.0, 0.995]


def test_resume_continues_exactly(small_map, tmp_path):
    whole = TrainConfig(algo="bper", map=small_map, episodes=12, seed=1, out=str(tmp_path / "whole"),
                        checkpoint_every=4)
    train(whole, progress=False, tensorboard=False)
    part = TrainConfig(algo="bper", map=small_map, episodes=8, seed=1, out=str(tmp_path / "part"),
                       checkpoint_every=4)
    train(part, progress=False, tensorboard=False)
    train(TrainConfig(episodes=12, out=str(tmp_path / "part")), resume=True, progress=False, tensorboard=False)
    assert (tmp_path / "part" / "metrics.csv").read_bytes() == (tmp_path / "whole" / "metrics.csv").read_bytes()


class Counter:
    def __init__(self):
        self.starts, self.steps, self.ends, self.closed = 0, 0, [], False

    def on_episode_start(self, episode, env):
        self.starts += 1

    def on_step(self, event):
        self.steps += 1
        assert event.q_values.shape == (4,)

    def on_episode_end(self, summary):
        self.ends.append(summary.steps)

    def close(self):
        self.closed = True


def test_observers_see_every_step(small_map, tmp_path):
    counter = Counter()
    result = train(TrainConfig(algo="dqn", map=small_map, episodes=3, seed=0, out=str(tmp_path / "o")),
                   observers=[counter], progress=False, tensorboard=False)
    assert counter.starts == 3 and counter.closed
    assert counter.ends == [r["steps"] for r in result.metrics]
    assert counter.steps == result.env_steps
