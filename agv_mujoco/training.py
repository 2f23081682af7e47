"""Algorithm 1: train a DQN-family learner on AGVEnv and write a run directory.

A run directory holds:
- ``config.json``: the full training, learner and MDP configuration;
- ``metrics.csv``: one row per episode (return, steps, success, completion rate Eq. 13, epsilon, tau, mean loss,
  updates).  It is a pure function of the configuration: the same seed on the same machine gives the same file,
  byte for byte.  Wall-clock figures therefore live beside it in ``timing.csv`` (episode, wall seconds, steps/s);
- a TensorBoard event file (``tb/``) with the same curves plus wall time;
- ``policy.pt``: weights, config and the obs/action spec (`agv_mujoco.agents.load_policy`);
- ``state.pt``: everything needed to continue bit-for-bit (``resume=True`` / ``agv train --resume``).

Nothing is lost to a crash: metrics.csv and timing.csv are flushed after every episode (so after a SIGKILL they
agree with the MCAP log to within the episode in flight), config.json, state.pt and policy.pt are replaced
atomically (`agv_mujoco.atomic`), a resumed run tells TensorBoard to drop the events after its checkpoint
(``purge_step``) so each episode appears once, a NaN or infinite loss stops the run before it can overwrite the last
good checkpoint (`TrainingDiverged`), and ``.agv.lock`` keeps a second process out of the folder (`run_lock`).
"""

from __future__ import annotations

import csv
import json
import math
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from agv_mujoco.agents import DQNLearner, preset
from agv_mujoco.agents.policy import read_checkpoint, save_checkpoint
from agv_mujoco.agents.presets import PRESET_MDP
from agv_mujoco.atomic import atomic_write_json, atomic_write_text
from agv_mujoco.env import AGVEnv, TaskMode
from agv_mujoco.mdp import MDPConfig
from agv_mujoco.observers import EpisodeSummary, RunObserver, observed_step
from agv_mujoco.run_lock import run_lock

METRIC_FIELDS = ("episode", "return", "steps", "success", "completion_rate", "epsilon", "tau", "mean_loss",
                 "updates")
RUN_FILES = ("config.json", "metrics.csv", "timing.csv", "policy.pt", "state.pt", "tb")
"""What a run folder holds (the module doc); `holds_run` and `clear_run` look at these names only."""


class TrainingDiverged(ValueError):
    """The loss became NaN or infinite: the run stopped and its last checkpoint (state.pt) is as it was."""


def holds_run(out: str | Path) -> bool:
    """Whether `out` already holds (part of) a run, which a new run would overwrite."""
    return any((Path(out) / name).exists() for name in RUN_FILES)


def clear_run(out: str | Path) -> None:
    """Delete a run's files from `out` (``agv train --force``), leaving anything else there alone."""
    import shutil

    for name in RUN_FILES:
        path = Path(out) / name
        if path.is_dir():
            shutil.rmtree(path)
        else:
            path.unlink(missing_ok=True)


@dataclass(frozen=True)
class TrainConfig:
    """What to train, where, for how long.  `learner` and `mdp` override fields of the preset / `MDPConfig`."""

    algo: str = "bper"
    map: str = "paper-10"
    episodes: int = 500
    seed: int = 0
    task: TaskMode = "fixed"
    world: str = "grid"
    out: str = "runs/default"
    """The run directory."""
    learner: dict[str, Any] = field(default_factory=dict)
    mdp: dict[str, Any] = field(default_factory=dict)
    checkpoint_every: int = 50
    """Write state.pt every this many episodes (and at the end), so an interrupted run loses little."""

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


@dataclass
class TrainResult:
    out_dir: Path
    metrics: list[dict[str, Any]]
    policy_path: Path
    env_steps: int
    wall_s: float

    @property
    def completion_rate(self) -> float:
        return self.metrics[-1]["completion_rate"] if self.metrics else 0.0


def _fmt(value: Any) -> str:
    if isinstance(value, float):
        return "nan" if math.isnan(value) else repr(round(value, 6))
    return str(value)


class _RunFiles:
    """metrics.csv, timing.csv and TensorBoard, opened for appending (a resumed run continues the same files from
    its checkpoint: rows after it are dropped, and TensorBoard purges its events from that episode on)."""

    def __init__(self, out: Path, keep_episodes: int, tensorboard: bool) -> None:
        self.metrics_path, self.timing_path = out / "metrics.csv", out / "timing.csv"
        for path, header in ((self.metrics_path, METRIC_FIELDS), (self.timing_path, ("episode", "wall_s",
                                                                                      "steps_per_s"))):
            rows = path.read_text().splitlines()[1:keep_episodes + 1] if keep_episodes and path.exists() else []
            atomic_write_text(path, "\n".join([",".join(header), *rows]) + "\n")
        self.metrics = self.metrics_path.open("a", newline="")
        self.timing = self.timing_path.open("a", newline="")
        self.tb = None
        if tensorboard:
            from torch.utils.tensorboard import SummaryWriter  # imported here: it costs ~1 s and tests skip it

            self.tb = SummaryWriter(str(out / "tb"), purge_step=keep_episodes or None)

    def write(self, row: dict[str, Any], wall_s: float, steps_per_s: float) -> None:
        self.metrics.write(",".join(_fmt(row[k]) for k in METRIC_FIELDS) + "\n")
        self.timing.write(f"{row['episode']},{wall_s:.3f},{steps_per_s:.1f}\n")
        if self.tb is not None:
            for key in ("return", "steps", "success", "completion_rate", "epsilon", "tau", "mean_loss"):
                if not math.isnan(row[key]):  # tau of an epsilon-greedy run, loss before learning starts
                    self.tb.add_scalar(f"train/{key}", row[key], row["episode"])
            self.tb.add_scalar("train/steps_per_s", steps_per_s, row["episode"])
        self.metrics.flush()  # per episode: after a kill the CSV agrees with the MCAP log (flushed per episode too)
        self.timing.flush()

    def flush(self) -> None:
        self.metrics.flush()
        self.timing.flush()
        if self.tb is not None:
            self.tb.flush()

    def close(self) -> None:
        self.metrics.close()
        self.timing.close()
        if self.tb is not None:
            self.tb.close()


def read_metrics(path: str | Path) -> list[dict[str, Any]]:
    """metrics.csv back as typed rows."""
    with Path(path).open(newline="") as fh:
        rows = list(csv.DictReader(fh))
    ints = {"episode", "steps", "success", "updates"}
    return [{k: (int(v) if k in ints else float(v)) for k, v in row.items()} for row in rows]


def _saved_config(out: Path) -> TrainConfig:
    """The configuration a run folder was trained with (config.json), or ValueError naming what is wrong."""
    path = out / "config.json"
    try:
        return TrainConfig(**json.loads(path.read_text())["train"])
    except FileNotFoundError:
        raise ValueError(f"{path} is missing: the run cannot be resumed") from None
    except (json.JSONDecodeError, KeyError, TypeError):
        raise ValueError(f"{path} is not a run configuration written by agv train") from None


def make_env(config: TrainConfig, world_options: dict | None = None) -> AGVEnv:
    """The training env; the preset's MDP settings (`PRESET_MDP`) first, the run's own `mdp` over them."""
    mdp = {**PRESET_MDP.get(config.algo, {}), **config.mdp}
    return AGVEnv(config.map, world=config.world, mdp_config=MDPConfig(**mdp), task=config.task,
                  world_options=world_options)


def train(config: TrainConfig, observers: Sequence[RunObserver] = (), resume: bool = False, progress: bool = True,
          tensorboard: bool = True) -> TrainResult:
    """Run Algorithm 1 for `config.episodes` episodes and write the run directory (see the module doc).

    With `resume`, the run continues from ``out/state.pt`` under the configuration saved in config.json (its
    `episodes` replaced by this call's, so a run can also be extended) and the files continue where the state was
    saved; the result is the same as an uninterrupted run.  Raises `RunLocked` if another process trains in the
    same folder and `TrainingDiverged` on a NaN or infinite loss.
    """
    with run_lock(config.out):
        return _train(config, observers, resume, progress, tensorboard)


def _train(config: TrainConfig, observers: Sequence[RunObserver], resume: bool, progress: bool,
           tensorboard: bool) -> TrainResult:
    out = Path(config.out)
    if resume:
        config = replace(_saved_config(out), episodes=config.episodes, out=config.out)
    learner_config = preset(config.algo, **config.learner)
    env = make_env(config)
    learner = DQNLearner(learner_config, env.observation_space.shape[0], env.action_space.n, config.seed)
    start_episode, successes, env_steps, wall_offset = 0, 0, 0, 0.0
    state_path = out / "state.pt"
    if resume:
        state = read_checkpoint(state_path).get("learner_state")
        if state is None:
            raise ValueError(f"{state_path} is a policy, not a training state: it cannot be resumed")
        if config.episodes < int(state["episode"]):
            raise ValueError(f"--episodes {config.episodes} is fewer than the {state['episode']} episodes "
                             f"{state_path} has trained already")
        learner.load_state(state["learner"])
        env.np_random.bit_generator.state = state["env_rng"]
        start_episode, successes = int(state["episode"]), int(state["successes"])
        env_steps, wall_offset = int(state["env_steps"]), float(state["wall_s"])
    else:
        out.mkdir(parents=True, exist_ok=True)
        env.reset(seed=config.seed)  # seeds the env's rng once; every episode below draws from it
    atomic_write_json(out / "config.json", {"train": config.to_dict(), "learner": learner_config.to_dict(),
                                            "mdp": env.config.to_dict()}, indent=2)
    files = _RunFiles(out, start_episode, tensorboard)
    metrics = read_metrics(files.metrics_path)
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=config.episodes, initial=start_episode, unit="ep", dynamic_ncols=True,
                   desc=f"train {config.algo} {config.map}")
    t0 = time.perf_counter() - wall_offset
    checkpoint = start_episode

    def save_state(episode: int) -> None:
        nonlocal checkpoint
        state = {"learner": learner.state(), "env_rng": env.np_random.bit_generator.state, "episode": episode,
                 "successes": successes, "env_steps": env_steps, "wall_s": time.perf_counter() - t0}
        save_checkpoint(state_path, learner.online.params, learner.spec, learner_config, env.config.to_dict(),
                        learner.temperature.value, {"train": config.to_dict()}, learner_state=state)
        files.flush()
        checkpoint = episode

    try:
        for episode in range(start_episode, config.episodes):
            try:
                row = _run_episode(env, learner, episode, observers)
            except TrainingDiverged as exc:
                kept = (f"the last good checkpoint {state_path} (episode {checkpoint}) is kept" if checkpoint
                        else "no checkpoint had been written yet")
                raise TrainingDiverged(f"training diverged: {exc}; stopped, {kept}. A smaller --set lr usually "
                                       "helps") from None
            env_steps += row["steps"]
            successes += row["success"]
            row["completion_rate"] = successes / (episode + 1)
            metrics.append(row)
            wall = time.perf_counter() - t0
            files.write(row, wall, env_steps / max(wall, 1e-9))
            if bar is not None:
                bar.update(1)
                bar.set_postfix(SR=f"{row['completion_rate']:.3f}", steps_s=f"{env_steps / max(wall, 1e-9):.0f}")
            if (episode + 1) % config.checkpoint_every == 0 or episode + 1 == config.episodes:
                save_state(episode + 1)
    finally:
        if bar is not None:
            bar.close()
        files.close()
        for observer in observers:
            observer.close()
    policy_path = out / "policy.pt"
    save_checkpoint(policy_path, learner.online.params, learner.spec, learner_config, env.config.to_dict(),
                    learner.temperature.value, {"train": config.to_dict(), "episodes": len(metrics),
                                                "env_steps": env_steps, "completion_rate": metrics[-1][
                                                    "completion_rate"] if metrics else 0.0})
    return TrainResult(out, metrics, policy_path, env_steps, time.perf_counter() - t0)


def _run_episode(env: AGVEnv, learner: DQNLearner, episode: int, observers: Sequence[RunObserver]) -> dict:
    """One episode of Algorithm 1 (lines 4-13); returns its metrics row (completion rate filled in by the caller)."""
    obs, info = env.reset()
    for observer in observers:
        observer.on_episode_start(episode, env)
    episode_return, losses, steps, terminated = 0.0, [], 0, False
    epsilon, tau = learner.epsilon.value, learner.tau
    done = False
    while not done:
        action, q = learner.act(obs)
        next_obs, reward, terminated, truncated, info = observed_step(env, action, obs, episode, observers, q,
                                                                      epsilon, tau)
        loss = learner.observe(obs, action, reward, next_obs, terminated)
        if loss is not None:
            if not math.isfinite(loss):
                raise TrainingDiverged(f"the loss is {loss} at episode {episode}, update {learner.updates}")
            losses.append(loss)
        episode_return += reward
        steps += 1
        done = terminated or truncated
        obs = next_obs
    success = bool(info["success"])
    learner.end_episode(episode_return)
    summary = EpisodeSummary(episode, episode_return, steps, success, info["optimal_length"], info["collisions"],
                             {"epsilon": epsilon, "tau": tau})
    for observer in observers:
        observer.on_episode_end(summary)
    return {"episode": episode, "return": episode_return, "steps": steps, "success": int(success),
            "epsilon": epsilon, "tau": float("nan") if tau is None else tau,
            "mean_loss": float(np.mean(losses)) if losses else float("nan"), "updates": learner.updates}
