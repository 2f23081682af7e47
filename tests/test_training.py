"""Algorithm 1 end to end: a seeded run learns a small map, writes its run directory, repeats itself exactly,
resumes bit-for-bit, and calls its observers."""

import json
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import torch
from cli_helpers import agv

from agv_mujoco.agents import load_policy
from agv_mujoco.agents.dqn import DQNLearner
from agv_mujoco.agents.policy import read_checkpoint
from agv_mujoco.envs.agv_env import AGVEnv
from agv_mujoco.envs.mdp import MDPConfig
from agv_mujoco.maps.planning import shortest_path
from agv_mujoco.runs.batch_envs import SharedGridEnvs
from agv_mujoco.runs.training import (
    METRIC_FIELDS,
    TrainConfig,
    TrainingDiverged,
    _RunFiles,
    read_metrics,
    train,
    train_many,
)

SMALL_MAP = "S..#..\n.#....\n...#.#\n.#....\n...##.\n.#...G\n"


@pytest.fixture()
def small_map(tmp_path):
    path = tmp_path / "small.txt"
    path.write_text(SMALL_MAP)
    return str(path)


@pytest.mark.slow
def test_bper_learns_a_small_map_in_under_a_minute(small_map, tmp_path):
    # CPU time, not wall time: the machines are shared, and a busy neighbour should not fail this test
    start = time.process_time()
    result = train(TrainConfig(algo="bper", map=small_map, episodes=150, seed=0, out=str(tmp_path / "run")),
                   progress=False, tensorboard=False)
    assert time.process_time() - start < 60
    assert result.completion_rate >= 0.9  # Eq. 13 over all 150 episodes
    assert sum(row["success"] for row in result.metrics[-50:]) >= 45


@pytest.mark.slow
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
    assert saved["seed"] == 7 and saved["learner"]["replay"] == "prioritized"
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


@pytest.mark.slow
@pytest.mark.parametrize("shared", [True, False], ids=["one vector env", "an env per run"])
def test_batched_seeds_write_exactly_the_files_of_single_runs(small_map, tmp_path, monkeypatch, shared):
    """K = 3 runs of two algorithms in one process against each run alone: a seed's learning does not depend on
    which seeds share its process, to the bit (docs/explanation/learner.md), whether the batch steps the runs' grid
    worlds as one `SharedGridEnvs` (one map, task and MDP) or each run its own env (here one run's MDP differs)."""
    shared_steps = []
    step = SharedGridEnvs.step
    monkeypatch.setattr(SharedGridEnvs, "step", lambda envs, *args: shared_steps.append(1) or step(envs, *args))
    last_mdp = MDPConfig() if shared else MDPConfig(max_steps=40)
    configs = [TrainConfig(algo=algo, map=small_map, episodes=10, seed=seed, out=str(tmp_path / "batch" / name),
                           mdp=mdp) for algo, seed, name, mdp in (("bper", 0, "a", None), ("bper", 1, "b", None),
                                                                 ("per", 2, "c", last_mdp))]
    train_many(configs, progress=False, tensorboard=False)
    assert bool(shared_steps) == shared
    for config in configs:
        alone = replace(config, out=str(tmp_path / "alone" / Path(config.out).name))
        train(alone, progress=False, tensorboard=False)
        for name in ("metrics.csv", "config.json"):
            assert (Path(alone.out) / name).read_text() == (Path(config.out) / name).read_text().replace(
                str(tmp_path / "batch"), str(tmp_path / "alone")), name
        a, b = load_policy(Path(alone.out) / "policy.pt"), load_policy(Path(config.out) / "policy.pt")
        for key, tensor in a.module.state_dict().items():
            assert torch.equal(tensor, b.module.state_dict()[key])


@pytest.mark.slow
def test_batched_seeds_resume_exactly(small_map, tmp_path):
    """Interrupted after 6 episodes (checkpoints every 3) and resumed to 10: the seeds' checkpoints sit at different
    update counts, so they continue in separate batches, and end as the uninterrupted batch did."""
    def configs(root, episodes):
        return [TrainConfig(algo="bper", map=small_map, episodes=episodes, seed=s, out=str(tmp_path / root / f"s{s}"),
                            checkpoint_every=3) for s in (0, 1)]

    train_many(configs("whole", 10), progress=False, tensorboard=False)
    train_many(configs("part", 6), progress=False, tensorboard=False)
    train_many(configs("part", 10), resume=True, progress=False, tensorboard=False)
    for s in (0, 1):
        assert (tmp_path / "part" / f"s{s}" / "metrics.csv").read_bytes() == (
            tmp_path / "whole" / f"s{s}" / "metrics.csv").read_bytes()


@pytest.mark.slow
def test_a_diverged_seed_leaves_the_batch_and_the_others_train_on(small_map, tmp_path, monkeypatch):
    """Seed 1's loss turns NaN at its 120th update (injected after the real update, as a diverging network would
    report it): seed 1 stops with its last good checkpoint and no policy, and seeds 0 and 2 finish with exactly the
    files they write alone, so one bad seed costs nothing of the others' work."""
    real_update = DQNLearner.update

    def update_that_diverges(learner, batch=None):
        losses = real_update(learner, batch)
        for k, member in enumerate(learner.members):
            if member.seed == 1 and member.updates == 120:
                losses[k] = float("nan")
        return losses

    configs = [TrainConfig(algo="bper", map=small_map, episodes=8, seed=s, out=str(tmp_path / "batch" / f"s{s}"),
                           checkpoint_every=1) for s in (0, 1, 2)]
    monkeypatch.setattr(DQNLearner, "update", update_that_diverges)
    with pytest.raises(TrainingDiverged, match=r"training diverged in 1 of 3 runs") as caught:
        train_many(configs, progress=False, tensorboard=False)
    monkeypatch.undo()
    assert [r is None for r in caught.value.results] == [False, True, False]
    diverged = tmp_path / "batch" / "s1"
    state = read_checkpoint(diverged / "state.pt")["learner_state"]
    assert f"(episode {state['episode']})" in str(caught.value) and 0 < state["episode"] < 8
    assert len(read_metrics(diverged / "metrics.csv")) == state["episode"] and not (diverged / "policy.pt").exists()
    for config in (configs[0], configs[2]):
        alone = replace(config, out=str(tmp_path / "alone" / Path(config.out).name))
        train(alone, progress=False, tensorboard=False)
        assert (Path(alone.out) / "metrics.csv").read_bytes() == (Path(config.out) / "metrics.csv").read_bytes()
        a, b = load_policy(Path(alone.out) / "policy.pt"), load_policy(Path(config.out) / "policy.pt")
        assert all(torch.equal(t, b.module.state_dict()[key]) for key, t in a.module.state_dict().items())


def test_metrics_rows_of_numpy_floats_read_back(tmp_path):
    """A NumPy float in a metrics row (np.float64's repr is "np.float64(...)") is written as the plain number, so
    `read_metrics`, which a resume needs, reads the file back."""
    files = _RunFiles(tmp_path, 0, tensorboard=False)
    row = {name: 0 for name in METRIC_FIELDS} | {"return": np.float64(-134.7248581), "tau": np.float64("nan"),
                                                 "epsilon": np.float64(0.99)}
    files.write(row, 1.0, 100.0)
    files.close()
    back = read_metrics(tmp_path / "metrics.csv")[0]
    assert back["return"] == -134.724858 and back["epsilon"] == 0.99 and np.isnan(back["tau"])
    assert "np." not in (tmp_path / "metrics.csv").read_text()


def test_a_run_resumed_from_episode_zero_shows_each_episode_once_in_tensorboard(tmp_path):
    """A run killed after a few episodes but before its first checkpoint resumes from episode 0: TensorBoard purges
    the killed run's events, so each episode's point appears once, not twice."""
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    row = {name: 0 for name in METRIC_FIELDS}
    for episodes in (4, 6):  # the killed run's 4 episodes, then the resumed run's 6 from episode 0
        files = _RunFiles(tmp_path, 0, tensorboard=True)
        for episode in range(episodes):
            files.write(row | {"episode": episode}, 1.0, 100.0)
        files.close()
    events = EventAccumulator(str(tmp_path / "tb"))
    events.Reload()
    assert [e.step for e in events.Scalars("train/return")] == list(range(6))
    assert [r["episode"] for r in read_metrics(tmp_path / "metrics.csv")] == list(range(6))


def _goal_observation(map_path: str) -> np.ndarray:
    """What the AGV sees on arriving at the goal, by driving the shortest path in a single env."""
    env = AGVEnv(map_path)
    env.reset(seed=0)
    layout = env.layout
    path = shortest_path(layout.obstacles, layout.start, layout.goal)
    moves = {(-1, 0): 0, (1, 0): 1, (0, -1): 2, (0, 1): 3}
    for a, b in zip(path, path[1:], strict=False):
        obs, _, terminated, _, _ = env.step(moves[(b[0] - a[0], b[1] - a[1])])
    assert terminated
    return obs


@pytest.mark.slow
def test_several_envs_feed_one_learner(small_map, tmp_path):
    """--envs 4: one learner ticks four grid envs at once; each finished episode is a metrics row, terminal
    transitions keep the goal state (not the next episode's start, which the vector env has already reset to), one
    update per tick, and the same command twice writes the same files."""
    configs = [TrainConfig(algo="bper", map=small_map, episodes=120, seed=5, envs=4, out=str(tmp_path / n))
               for n in ("a", "b")]
    results = [train(c, progress=False, tensorboard=False) for c in configs]
    a, b = (Path(c.out) for c in configs)
    assert (a / "metrics.csv").read_bytes() == (b / "metrics.csv").read_bytes()
    weights = [load_policy(d / "policy.pt").module.state_dict() for d in (a, b)]
    assert all(torch.equal(t, weights[1][name]) for name, t in weights[0].items())
    rows = results[0].metrics
    assert [r["episode"] for r in rows] == list(range(120))
    assert sum(r["success"] for r in rows[-40:]) >= 36  # it learns the map from the four envs' transitions
    buffer = read_checkpoint(a / "state.pt")["learner_state"]["learner"]["buffer"]
    done = buffer["dones"][: buffer["size"]] == 1
    assert done.any()
    assert np.array_equal(buffer["next_obs"][: buffer["size"]][done],
                          np.repeat(_goal_observation(small_map)[None], done.sum(), axis=0))
    ticks = read_checkpoint(a / "state.pt")["learner_state"]["learner"]["ticks"]
    assert rows[-1]["updates"] == ticks - 256 // 4  # warm once over 256 transitions: from the 65th tick of 4


def test_several_envs_resume(small_map, tmp_path):
    """A run on several envs resumes from its checkpoint to the new total; the episodes in flight at the
    checkpoint start again (docs/explanation/learner.md), so the rows continue without a gap or a repeat."""
    config = TrainConfig(algo="dqn", map=small_map, episodes=8, seed=2, envs=3, out=str(tmp_path / "v"),
                         checkpoint_every=4)
    train(config, progress=False, tensorboard=False)
    result = train(replace(config, episodes=14), resume=True, progress=False, tensorboard=False)
    assert [r["episode"] for r in read_metrics(tmp_path / "v" / "metrics.csv")] == list(range(14))
    assert result.metrics[-1]["episode"] == 13


def test_the_cli_trains_on_several_envs(small_map, tmp_path, capsys):
    code, out, err = agv(capsys, "train", "--map", small_map, "--episodes", "6", "--envs", "3", "--out",
                         str(tmp_path / "cli"), "--no-progress")
    assert code == 0, err
    assert json.loads((tmp_path / "cli" / "config.json").read_text())["envs"] == 3
    assert len(read_metrics(tmp_path / "cli" / "metrics.csv")) == 6
