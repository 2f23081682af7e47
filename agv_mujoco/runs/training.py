"""Algorithm 1: train DQN-family learners on AGVEnv, one or many seeds per process, each writing a run directory.

A run directory holds:
- ``config.json``: the run's whole `TrainConfig` (learner, MDP and physics sections in full), which
  ``agv train --config`` reads back to train the same run again;
- ``metrics.csv``: one row per episode (return, steps, success, completion rate Eq. 13, epsilon, tau, mean loss,
  updates).  It is a pure function of the configuration: the same seed on the same machine gives the same file,
  byte for byte.  Wall-clock figures therefore live beside it in ``timing.csv`` (episode, wall seconds, steps/s);
- a TensorBoard event file (``tb/``) with the same curves plus wall time;
- ``policy.pt``: weights, config and the obs/action spec (`agv_mujoco.agents.load_policy`);
- ``state.pt``: everything needed to continue bit-for-bit (``resume=True`` / ``agv train --resume``).

Nothing is lost to a crash: metrics.csv and timing.csv are flushed after every episode (so after a SIGKILL they
agree with the MCAP log to within the episode in flight), config.json, state.pt and policy.pt are replaced
atomically (`agv_mujoco.core.atomic`), a resumed run tells TensorBoard to drop the events after its checkpoint
(``purge_step``) so each episode appears once, a NaN or infinite loss stops the run before it can overwrite the last
good checkpoint (`TrainingDiverged`; in a batch only that run stops, the others train on), and ``.agv.lock`` keeps
a second process out of the folder (`run_lock`).  A new run writes state.pt before its first episode, so a run
killed at any moment can be resumed.  SIGINT and SIGTERM (`agv_mujoco.core.signals`) are held back until the
episode in flight ends; the run then writes state.pt there and stops (`Interrupted`), so ``--resume`` continues
exactly as if it had never stopped (a second signal stops at once, back to the last checkpoint).  A disk that fails
under any of these files is one `WriteError` naming it, and the last good checkpoint is kept.

`train_many` trains several runs (seeds, and algorithms sharing a network shape) as one batched learner
(`agv_mujoco.agents.DQNLearner`): every run steps its own env in lockstep with the others and writes exactly the
files a single `train` writes.  A run's files do not depend on which runs share its process
(docs/explanation/learner.md).
"""

from __future__ import annotations

import contextlib
import csv
import json
import math
import time
from collections.abc import Mapping, Sequence
from contextlib import ExitStack
from dataclasses import dataclass, fields, replace
from functools import partial
from pathlib import Path
from typing import Any, Literal

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode

from agv_mujoco.agents import PRESETS, DQNLearner
from agv_mujoco.agents.dqn import DQNConfig
from agv_mujoco.agents.policy import read_checkpoint, save_checkpoint
from agv_mujoco.agents.presets import check_preset, preset_mdp
from agv_mujoco.core import signals
from agv_mujoco.core.atomic import atomic_write_json, atomic_write_text, write_errors
from agv_mujoco.core.run_lock import run_lock
from agv_mujoco.core.typed_config import (
    ConfigError,
    PositiveInt,
    Seed,
    build_config,
    check_fields,
    config_dict,
)
from agv_mujoco.envs.agv_env import AGVEnv, TaskMode
from agv_mujoco.envs.mdp import MDPConfig
from agv_mujoco.envs.observers import EpisodeSummary, RunObserver, observed_step
from agv_mujoco.envs.vector_env import GridVectorEnv
from agv_mujoco.maps.dynamic import split_dynamic
from agv_mujoco.maps.layout import action_names
from agv_mujoco.runs.batch_envs import SharedGridEnvs
from agv_mujoco.worlds.mujoco.config import PhysicsConfig

METRIC_FIELDS = ("episode", "return", "steps", "success", "completion_rate", "epsilon", "tau", "mean_loss",
                 "updates")
RUN_FILES = ("config.json", "metrics.csv", "timing.csv", "policy.pt", "state.pt", "tb")
"""What a run folder holds (the module doc); `holds_run` and `clear_run` look at these names only."""


class TrainingDiverged(ValueError):
    """The loss became NaN or infinite: the run stopped and its last checkpoint (state.pt) is as it was.

    In a batch (`train_many`) the other runs are not stopped by it: a diverged member leaves the batch, the others
    train to the end and write their files, and then this is raised once for all that diverged.  `results` holds
    every run's `TrainResult` in the order given, None for a diverged run, so a caller can still report the rest."""

    def __init__(self, message: str, results: Sequence[TrainResult | None] = ()) -> None:
        super().__init__(message)
        self.results = list(results)


def holds_run(out: str | Path) -> bool:
    """Whether `out` holds a run a new one would overwrite: a checkpoint, a policy or an episode's row.  What a run
    stopped before its first checkpoint leaves (config.json, the CSV headers) is not one: a new run replaces it."""
    out = Path(out)
    if (out / "state.pt").exists() or (out / "policy.pt").exists():
        return True
    try:
        with (out / "metrics.csv").open("rb") as fh:
            return len(fh.readlines(4096)) > 1
    except OSError:
        return False


def check_resumable(out: str | Path) -> tuple[TrainConfig, dict[str, Any]]:
    """The configuration the run in `out` was trained with and its saved training state (``state["episode"]`` is
    where it continues), after checking every
    file a resume reads or continues (config.json, state.pt, the rows of metrics.csv up to the checkpoint) and
    before any of them is touched: a `ValueError` naming the file and what is wrong with it."""
    out = Path(out)
    state_path = out / "state.pt"
    if not state_path.is_file():
        raise ValueError(f"nothing to resume, {state_path} does not exist")
    config = read_run_config(out)
    saved = read_checkpoint(state_path).get("learner_state")
    if saved is None:
        raise ValueError(f"{state_path} is a policy, not a training state: it cannot be resumed")
    _check_metrics(out / "metrics.csv", int(saved["episode"]))
    return config, saved


def _check_metrics(path: Path, episodes: int) -> None:
    """metrics.csv holds a header and rows 0 .. `episodes` - 1 that parse (rows after them are dropped by a resume,
    so a row cut short by a kill or a full disk there is fine)."""
    try:
        lines = path.read_text().splitlines()
    except FileNotFoundError:
        raise ValueError(f"{path} is missing: the run cannot be resumed") from None
    except UnicodeDecodeError:
        raise ValueError(f"{path} is not a metrics file written by agv train (not text)") from None
    if not lines or lines[0] != ",".join(METRIC_FIELDS):
        raise ValueError(f"{path}: line 1 is not the metrics header ({','.join(METRIC_FIELDS)})")
    if len(lines) - 1 < episodes:
        raise ValueError(f"{path} has {len(lines) - 1} episode rows but the checkpoint state.pt holds {episodes}: "
                         "the file was cut")
    for number, line in enumerate(lines[1:episodes + 1], start=2):
        try:
            row = _parse_row(dict(zip(METRIC_FIELDS, line.split(","), strict=True)))
        except ValueError:
            raise ValueError(f"{path}: line {number} is damaged ({line[:40]!r})") from None
        if row["episode"] != number - 2:
            raise ValueError(f"{path}: line {number} is episode {row['episode']}, expected {number - 2}")


def copy_run(source: str | Path, out: str | Path) -> None:
    """Copy a run's files (`RUN_FILES`, nothing else the folder holds) from `source` into `out`: the start of a new
    stage that trains on from where `source` stopped (``agv train --from``), `source` left as it was."""
    import shutil

    Path(out).mkdir(parents=True, exist_ok=True)
    for name in RUN_FILES:
        path = Path(source) / name
        if path.is_dir():
            shutil.copytree(path, Path(out) / name, dirs_exist_ok=True)
        elif path.exists():
            shutil.copy2(path, Path(out) / name)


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
    """What to train, where, for how long: a run's whole configuration, its sections typed and checked when built.

    `algo` names the preset (`agv_mujoco.agents.PRESETS`) that gives `learner` and `mdp` their starting values: left
    None, they are the preset's; `physics` is the physical world's settings, None on the grid (a ``world="mujoco"``
    config without it gets `PhysicsConfig()`).  A bad value is a `ConfigError` naming the field; untyped data (a
    config file, ``--set learner.lr=3e-4``, a run's config.json) becomes one through `build_config` over the preset,
    e.g. ``build_config(TrainConfig, {"algo": "generalist", "mdp": {"max_steps": 60}}, "--set")``."""

    algo: str = "bper"
    """The preset the learner and MDP start from: dqn, ddqn, dueling, per, bper (the paper's five) or generalist."""
    map: str = "paper-10"
    """A map spec: a shipped name, a map file, a folder of maps or a generator such as ``random:10x10``."""
    episodes: PositiveInt = 500
    """Training episodes in total (a resumed run's new total)."""
    seed: Seed = 0
    """Seeds the learner (weights, replay draws, exploration) and the env (layouts, tasks)."""
    task: TaskMode = "fixed"
    """``fixed``: each map's own start and goal (the paper); ``random``: both drawn among free cells."""
    world: Literal["grid", "mujoco"] = "grid"
    """The grid world, or the physical AGV in MuJoCo (about 20 ms per move)."""
    out: str = "runs/default"
    """The run directory."""
    learner: DQNConfig | None = None
    """The learner's settings; None: the preset's."""
    mdp: MDPConfig | None = None
    """The MDP's settings (reward, observation, episode cap); None: the preset's (`preset_mdp`)."""
    checkpoint_every: PositiveInt = 50
    """Write state.pt every this many episodes (and at the end), so an interrupted run loses little."""
    physics: PhysicsConfig | None = None
    """`PhysicsConfig` for ``world="mujoco"`` (e.g. training with rangefinder noise, the paper's remedy)."""
    envs: PositiveInt = 1
    """Envs feeding the run's learner (``agv train --envs N``): each learner tick steps all N (a `GridVectorEnv` on
    the grid, a `SyncVectorEnv` of physical worlds) and stores N transitions; `train_freq` counts ticks.  See
    "Several envs per learner" in docs/explanation/learner.md for what changes with N > 1."""
    init_weights: str | None = None
    """A policy.pt whose weights start the online and target networks instead of random ones (``agv train
    --init-weights``): DQN fine-tuning of a network taught by imitation (scripts/train_imitation.py).  Its network
    must have this run's shape; everything else (replay buffer, exploration, optimiser) starts afresh."""

    def __post_init__(self) -> None:
        check_preset(self.algo)
        starts = {"learner": PRESETS[self.algo], "mdp": preset_mdp(self.algo),
                  "physics": PhysicsConfig() if self.world == "mujoco" else None}
        for name, start in starts.items():
            if getattr(self, name) is None:
                object.__setattr__(self, name, start)  # frozen: the preset fills what was left out, once
        check_fields(self)
        if self.world != "mujoco" and self.physics is not None:
            raise ValueError(f"physics settings need world 'mujoco' (--world mujoco): the {self.world} world has no "
                             "physics")

    def to_dict(self) -> dict[str, Any]:
        """Every field, sections in full, as JSON-ready data (config.json)."""
        return config_dict(self)


def run_config_values(data: Mapping[str, Any]) -> dict[str, Any]:
    """A run's config.json as `TrainConfig` values.  The current layout is the config's fields; the layout written
    before the sections were typed, ``{"train": {..., "learner": overrides, "mdp": overrides, "physics":
    overrides}, "learner": full, "mdp": full}``, is read with the full learner and MDP it saved, so a run trained
    then resumes (or trains again) under exactly the settings it had."""
    if "train" not in data:
        return dict(data)
    train = dict(data["train"])
    train["learner"] = data.get("learner", train.get("learner", {}))
    train["mdp"] = data.get("mdp", train.get("mdp", {}))
    train["physics"] = (train.get("physics") or {}) if train.get("world") == "mujoco" else None
    return train


def read_run_config(out: str | Path) -> TrainConfig:
    """The configuration a run folder was trained with (config.json, either layout), or ValueError naming what is
    wrong."""
    path = Path(out) / "config.json"
    try:
        data = json.loads(path.read_text())
    except FileNotFoundError:
        raise ValueError(f"{path} is missing: the run cannot be resumed") from None
    except (json.JSONDecodeError, UnicodeDecodeError):
        data = None
    if not isinstance(data, dict):
        raise ValueError(f"{path} is not a run configuration written by agv train (not a JSON object)")
    values = run_config_values(data)
    missing = [] if "train" in data else [f.name for f in fields(TrainConfig) if f.name not in values]
    if missing:  # the current layout holds every field; the earlier one filled the missing ones with defaults
        raise ValueError(f"{path} is not a run configuration written by agv train (no {', '.join(missing)})")
    try:
        return build_config(TrainConfig, values, str(path))
    except ConfigError as exc:
        raise ValueError(f"{path} is not a run configuration agv train can use ({exc})") from None


def _file_meta(config: TrainConfig) -> dict[str, Any]:
    """The config as a policy or state file records it: without `out`, so a run trained again from its config.json
    into another folder writes the same bytes."""
    meta = config.to_dict()
    del meta["out"]
    return meta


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
    """A metrics.csv cell that `read_metrics` reads back: a NumPy float is written as the plain float it is (its own
    repr is ``np.float64(...)``, which an earlier writer let into files that could then not be resumed)."""
    if isinstance(value, float):
        return "nan" if math.isnan(value) else repr(round(float(value), 6))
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
        with write_errors(self.metrics_path):
            self.metrics = self.metrics_path.open("a", newline="")
        with write_errors(self.timing_path):
            self.timing = self.timing_path.open("a", newline="")
        self.tb = None
        self.tb_path = out / "tb"
        if tensorboard:
            from torch.utils.tensorboard import SummaryWriter  # imported here: it costs ~1 s and tests skip it

            # a resumed run purges the killed run's events from its checkpoint on, also from episode 0 (a kill
            # before the first checkpoint): `keep_episodes or None` would keep them, so the curves ran twice
            purge_step = keep_episodes if self.tb_path.exists() else None
            with write_errors(self.tb_path):
                self.tb = SummaryWriter(str(self.tb_path), purge_step=purge_step)

    def write(self, row: dict[str, Any], wall_s: float, steps_per_s: float) -> None:
        with write_errors(self.metrics_path):
            self.metrics.write(",".join(_fmt(row[k]) for k in METRIC_FIELDS) + "\n")
            self.metrics.flush()  # per episode: after a kill the CSV agrees with the MCAP log (flushed per episode)
        with write_errors(self.timing_path):
            self.timing.write(f"{row['episode']},{wall_s:.3f},{steps_per_s:.1f}\n")
            self.timing.flush()
        if self.tb is not None:
            with write_errors(self.tb_path):
                for key in ("return", "steps", "success", "completion_rate", "epsilon", "tau", "mean_loss"):
                    if not math.isnan(row[key]):  # tau of an epsilon-greedy run, loss before learning starts
                        self.tb.add_scalar(f"train/{key}", row[key], row["episode"])
                self.tb.add_scalar("train/steps_per_s", steps_per_s, row["episode"])

    def flush(self) -> None:
        for path, fh in ((self.metrics_path, self.metrics), (self.timing_path, self.timing)):
            with write_errors(path):
                fh.flush()
        if self.tb is not None:
            with write_errors(self.tb_path):
                self.tb.flush()

    def close(self) -> None:
        """Close every file, each even when another fails (a full disk fails them all: the first error is raised)."""
        with contextlib.ExitStack() as closing:
            for path, fh in ((self.metrics_path, self.metrics), (self.timing_path, self.timing)):
                closing.callback(_close_file, path, fh)
            if self.tb is not None:
                closing.callback(_close_file, self.tb_path, self.tb)


def _close_file(path: Path, fh: Any) -> None:
    with write_errors(path):
        fh.close()


def read_metrics(path: str | Path) -> list[dict[str, Any]]:
    """metrics.csv back as typed rows."""
    with Path(path).open(newline="") as fh:
        rows = list(csv.DictReader(fh))
    return [_parse_row(row) for row in rows]


_INT_FIELDS = frozenset({"episode", "steps", "success", "updates"})


def _parse_row(row: dict[str, str]) -> dict[str, Any]:
    return {k: (int(v) if k in _INT_FIELDS else float(v)) for k, v in row.items()}


def make_env(config: TrainConfig, world_options: dict | None = None) -> AGVEnv:
    """The training env under the run's MDP, and for the physical world its `physics` settings."""
    options = {"config": config.physics, **(world_options or {})} if config.world == "mujoco" else world_options
    return AGVEnv(config.map, world=config.world, mdp_config=config.mdp, task=config.task,
                  world_options=options)


def make_vector_env(config: TrainConfig) -> gym.vector.VectorEnv:
    """`config.envs` training envs as one vector env that resets an ended sub-env in the same step (its last
    observation stays in ``info["final_obs"]``, which the replay buffer needs); sub-env i is seeded seed + i."""
    if config.world == "grid" and split_dynamic(config.map)[1] is None:  # moving obstacles live in AGVEnv only
        return GridVectorEnv(config.envs, config.map, config.mdp, config.task, AutoresetMode.SAME_STEP)
    return gym.vector.SyncVectorEnv([partial(make_env, config)] * config.envs, autoreset_mode=AutoresetMode.SAME_STEP)


def _sub_env_rngs(envs: gym.vector.VectorEnv) -> list[np.random.Generator]:
    """The task generators of a vector env's sub-envs (what a checkpoint saves and a resume restores)."""
    if isinstance(envs, GridVectorEnv):
        return envs.sub_env_rngs
    return [env.unwrapped.np_random for env in envs.envs]


def train(config: TrainConfig, observers: Sequence[RunObserver] = (), resume: bool = False, progress: bool = True,
          tensorboard: bool = True) -> TrainResult:
    """Run Algorithm 1 for `config.episodes` episodes and write the run directory (see the module doc).

    With `resume`, the run continues from ``out/state.pt`` under the configuration saved in config.json (its
    `episodes` replaced by this call's, so a run can also be extended) and the files continue where the state was
    saved; the result is the same as an uninterrupted run.  Raises `RunLocked` if another process trains in the
    same folder and `TrainingDiverged` on a NaN or infinite loss.
    """
    return train_many([config], observers, resume, progress, tensorboard)[0]


def train_many(configs: Sequence[TrainConfig], observers: Sequence[RunObserver] = (),
               resume: bool | Sequence[bool] = False, progress: bool = True,
               tensorboard: bool = True) -> list[TrainResult]:
    """Train every config as one member of a batched learner (they must share the network shape and update
    schedule, `agv_mujoco.agents.dqn.BATCH_FIELDS`); results in the order given.  `resume` is one flag for all or
    one per config; `observers` need a single run.  Each run folder is locked while it trains (`run_lock`).

    Resumed runs whose checkpoints are at different points of the update schedule cannot share Adam's step count;
    they continue in separate batches, one after another (`DQNLearner.sync_key`), so each still ends exactly as an
    uninterrupted run would.
    """
    if observers and (len(configs) != 1 or configs[0].envs != 1):
        raise ValueError("observers (recording) watch a single run on one env; train without them")
    if len({c.envs for c in configs}) > 1:
        raise ValueError(f"runs of one batch must feed their learners from as many envs, got "
                         f"{sorted({c.envs for c in configs})}")
    outs = [str(Path(c.out).resolve()) for c in configs]
    for out in set(outs):
        if outs.count(out) > 1:
            raise ValueError(f"two runs write to one directory: {out}")
    resumes = [resume] * len(configs) if isinstance(resume, bool) else list(resume)
    with signals.interruptible(), ExitStack() as locks:
        for config in configs:
            locks.enter_context(run_lock(config.out))
        return _train_locked(configs, resumes, observers, progress, tensorboard)


def _train_locked(configs: Sequence[TrainConfig], resumes: Sequence[bool], observers: Sequence[RunObserver],
                  progress: bool, tensorboard: bool) -> list[TrainResult]:
    runs = [_Run(c, r) for c, r in zip(configs, resumes, strict=True)]
    groups: dict[tuple, list[_Run]] = {}
    for run in runs:
        groups.setdefault(run.sync_key(), []).append(run)
    bar = None
    if progress:
        from tqdm import tqdm

        what = {f"{r.config.algo} {r.config.map}" for r in runs}
        bar = tqdm(total=sum(r.config.episodes for r in runs), initial=sum(r.start_episode for r in runs), unit="ep",
                   dynamic_ncols=True, desc=f"train {', '.join(sorted(what))}" + (f" x{len(runs)}" if len(runs) > 1
                                                                                   else ""))
    try:
        with signals.deferred():  # a signal stops each run at the end of its episode in flight, checkpointed
            for group in groups.values():
                _train_batch(group, observers, tensorboard, bar)
                if signals.pending() is not None:
                    break
            _stop_if_interrupted(runs)
    finally:
        if bar is not None:
            bar.close()
        for observer in observers:
            observer.close()
    failed = [r for r in runs if r.failure is not None]
    if len(failed) == 1 and len(runs) == 1:
        raise TrainingDiverged(str(failed[0].failure), [None])
    if failed:
        raise TrainingDiverged(f"training diverged in {len(failed)} of {len(runs)} runs, which stopped and kept "
                               f"their last good checkpoints ({'; '.join(str(r.failure) for r in failed)}); the "
                               f"other runs finished", [r.result for r in runs])
    return [r.result for r in runs]


def _stop_if_interrupted(runs: Sequence[_Run]) -> None:
    """Raise the signal that arrived during training as `Interrupted`, saying where each unfinished run stopped; a
    signal that came as the last runs finished changes nothing (their work is done)."""
    unfinished = [r for r in runs if r.result is None and r.failure is None]
    if signals.pending() is None:
        return
    if not unfinished:
        with contextlib.suppress(signals.Interrupted):
            signals.raise_pending()
        return
    try:
        signals.raise_pending()
    except signals.Interrupted as exc:
        if len(unfinished) == 1:
            run = unfinished[0]
            exc.kept = (f"{run.state_path} holds episode {run.checkpoint} of {run.config.episodes}: "
                        f"agv train --out {run.out} --resume continues it")
        else:
            exc.kept = (f"the state.pt of each of {len(unfinished)} runs holds its last finished episode: --resume "
                        "continues them")
        raise


class _Run:
    """One run of a batch: its config, env, files, counters, and the episode in flight."""

    def __init__(self, config: TrainConfig, resume: bool) -> None:
        out = Path(config.out)
        self.saved: dict | None = None
        if resume:
            saved_config, self.saved = check_resumable(out)  # every file it continues, before any is touched
            config = replace(saved_config, episodes=config.episodes, out=config.out)
        self.config, self.out = config, out
        self.learner_config: DQNConfig = config.learner
        self.env = make_env(config) if config.envs == 1 else make_vector_env(config)
        self.mdp_config: MDPConfig = config.mdp
        self.state_path = out / "state.pt"
        self.start_episode, self.successes, self.env_steps, self.wall_offset = 0, 0, 0, 0.0
        if resume:
            if config.episodes < int(self.saved["episode"]):
                raise ValueError(f"--episodes {config.episodes} is fewer than the {self.saved['episode']} episodes "
                                 f"{self.state_path} has trained already")
            self.start_episode, self.successes = int(self.saved["episode"]), int(self.saved["successes"])
            self.env_steps, self.wall_offset = int(self.saved["env_steps"]), float(self.saved["wall_s"])
        else:
            out.mkdir(parents=True, exist_ok=True)
        self.env.reset(seed=config.seed)  # seeds the env's rng once; every episode below draws from it
        if resume:
            for rng, state in zip(self._rngs(), self.saved["env_rng"] if config.envs > 1 else
                                  [self.saved["env_rng"]], strict=True):
                rng.bit_generator.state = state
        self.result: TrainResult | None = None
        self.failure: TrainingDiverged | None = None

    def _rngs(self) -> list[np.random.Generator]:
        return [self.env.np_random] if self.config.envs == 1 else _sub_env_rngs(self.env)

    def sync_key(self) -> tuple:
        """`DQNLearner.sync_key` of the saved state (a fresh run: nothing learned yet)."""
        if self.saved is None:
            return (0, 0, 0)
        s, c = self.saved["learner"], self.learner_config
        return int(s["updates"]), int(s["ticks"]) % c.train_freq, min(int(s["buffer"]["size"]), c.learning_starts + 1)

    def open(self, tensorboard: bool) -> None:
        atomic_write_json(self.out / "config.json", self.config.to_dict(), indent=2)
        self.files = _RunFiles(self.out, self.start_episode, tensorboard)
        self.metrics = read_metrics(self.files.metrics_path)
        self.episode = self.checkpoint = self.start_episode

    def begin_episode(self, learner: DQNLearner, k: int, observers: Sequence[RunObserver],
                      slot: int | None = None, shared: bool = False) -> None:
        """Start the next episode in one env slot, or in every slot (`slot` None: the run's first tick).  A
        vector env has already reset an ended slot itself (SAME_STEP autoreset); a single env is reset here, unless
        the batch steps it as a sub-env of `SharedGridEnvs` (`shared`), which restarts it after the tick."""
        if not shared and self.config.envs == 1:
            obs, info = self.env.reset()
            self.obs, self.masks = obs[None], info["action_mask"][None]
            for observer in observers:
                observer.on_episode_start(self.episode, self.env)
        elif not shared and slot is None:
            self.obs, info = self.env.reset()
            self.masks = info["action_mask"]
        n = self.config.envs
        if slot is None:  # per env slot: the episode in flight's return, losses, length, and epsilon / tau at its start
            self.returns, self.losses, self.steps = [0.0] * n, [[] for _ in range(n)], [0] * n
            self.epsilons: list[float] = [0.0] * n
            self.taus: list[float | None] = [None] * n
        member = learner.members[k]
        for i in range(n) if slot is None else (slot,):
            self.returns[i], self.losses[i], self.steps[i] = 0.0, [], 0
            self.epsilons[i], self.taus[i] = member.epsilon.value, member.tau

    def step(self, actions: np.ndarray, q: np.ndarray, observers: Sequence[RunObserver]) -> tuple:
        """Step the run's envs with `actions` [N]: (the transitions' next observations [N, D] (an ended episode's
        last one), rewards [N], terminated [N], per ended slot its final info, the next states' action masks
        [N, A]); `self.obs` and `self.masks` become what the learner acts on next."""
        if self.config.envs == 1:
            next_obs, reward, terminated, truncated, info = observed_step(
                self.env, int(actions[0]), self.obs[0], self.episode, observers, q[0], self.epsilons[0],
                self.taus[0])
            self.obs, self.masks = next_obs[None], info["action_mask"][None]
            return (self.obs, np.array([reward]), np.array([terminated]), {0: info} if terminated or truncated else {},
                    self.masks)
        next_obs, rewards, terminated, truncated, info = self.env.step(actions)
        ended = np.flatnonzero(terminated | truncated)
        stored, stored_masks = next_obs.copy(), info["action_mask"].copy()
        finals: dict[int, dict] = {}
        for i in ended:
            stored[i], stored_masks[i] = info["final_obs"][i], info["final_info"]["action_mask"][i]
            finals[int(i)] = {key: info["final_info"][key][i] for key in ("success", "optimal_length", "collisions")}
        self.obs, self.masks = next_obs, info["action_mask"]
        return stored, rewards, terminated, finals, stored_masks

    def end_episode(self, learner: DQNLearner, k: int, info: dict, observers: Sequence[RunObserver],
                    t0: float, slot: int = 0) -> dict[str, Any]:
        """Algorithm 1, lines 12-13 and the bookkeeping: metrics row, files, periodic state.pt."""
        success, episode_return, steps = bool(info["success"]), self.returns[slot], self.steps[slot]
        epsilon, tau, losses = self.epsilons[slot], self.taus[slot], self.losses[slot]
        learner.end_episode(k, episode_return)
        summary = EpisodeSummary(self.episode, episode_return, steps, success, int(info["optimal_length"]),
                                 int(info["collisions"]), {"epsilon": epsilon, "tau": tau})
        for observer in observers:
            observer.on_episode_end(summary)
        self.env_steps += steps
        self.successes += success
        row = {"episode": self.episode, "return": episode_return, "steps": steps, "success": int(success),
               "completion_rate": self.successes / (self.episode + 1), "epsilon": epsilon,
               "tau": float("nan") if tau is None else tau,
               "mean_loss": float(np.mean(losses)) if losses else float("nan"),
               "updates": learner.members[k].updates}
        self.metrics.append(row)
        wall = self.wall(t0)
        self.files.write(row, wall, self.env_steps / max(wall, 1e-9))
        self.episode += 1
        if self.episode % self.config.checkpoint_every == 0 or self.episode == self.config.episodes:
            self.save_state(learner, k, t0)
        return row

    def wall(self, t0: float) -> float:
        return time.perf_counter() - t0 + self.wall_offset

    def save_state(self, learner: DQNLearner, k: int, t0: float) -> None:
        rngs = [rng.bit_generator.state for rng in self._rngs()]
        state = {"learner": learner.member_state(k), "env_rng": rngs[0] if self.config.envs == 1 else rngs,
                 "episode": self.episode, "successes": self.successes, "env_steps": self.env_steps,
                 "wall_s": self.wall(t0)}
        save_checkpoint(self.state_path, learner.online.member_state_dict(k), learner.spec, self.learner_config,
                        self.mdp_config.to_dict(), learner.members[k].temperature.value,
                        {"train": _file_meta(self.config)}, learner_state=state,
                        actions=action_names(learner.spec.n_actions))
        self.files.flush()
        self.checkpoint = self.episode

    def stop(self, learner: DQNLearner, k: int, t0: float) -> None:
        """A signal arrived: checkpoint the episodes done (unless state.pt holds them already) and leave the batch."""
        if self.checkpoint != self.episode:
            self.save_state(learner, k, t0)
        learner.members[k].active = False

    def diverged(self, loss: float, learner: DQNLearner, k: int) -> TrainingDiverged:
        kept = (f"the last good checkpoint {self.state_path} (episode {self.checkpoint}) is kept" if self.checkpoint
                else "no checkpoint had been written yet")
        return TrainingDiverged(f"training diverged: the loss is {loss} at episode {self.episode}, update "
                                f"{learner.members[k].updates} of {self.out}; stopped, {kept}. A smaller "
                                "--set learner.lr usually helps")

    def finish(self, learner: DQNLearner, k: int, t0: float) -> None:
        """Write policy.pt and the result; the member stops acting and learning."""
        learner.members[k].active = False
        policy_path = self.out / "policy.pt"
        rate = self.metrics[-1]["completion_rate"] if self.metrics else 0.0
        save_checkpoint(policy_path, learner.online.member_state_dict(k), learner.spec, self.learner_config,
                        self.mdp_config.to_dict(), learner.members[k].temperature.value,
                        {"train": _file_meta(self.config), "episodes": len(self.metrics), "env_steps": self.env_steps,
                         "completion_rate": rate}, actions=action_names(learner.spec.n_actions))
        self.result = TrainResult(self.out, self.metrics, policy_path, self.env_steps, self.wall(t0))

    def close(self) -> None:
        self.files.close()
        self.env.close()


def start_from_policy(learner: DQNLearner, k: int, path: str | Path) -> None:
    """Member k's online and target networks from the weights of the policy at `path` (`TrainConfig.init_weights`);
    a ValueError naming the file when its network is not this one's shape."""
    weights = read_checkpoint(path)["state_dict"]
    try:
        learner.online.load_member_state_dict(k, weights)
        learner.target.load_member_state_dict(k, weights)
    except ValueError as exc:
        raise ValueError(f"init_weights {path}: its network does not fit this run's ({exc})") from None


def _train_batch(runs: list[_Run], observers: Sequence[RunObserver], tensorboard: bool, bar: Any) -> None:
    """Algorithm 1 for runs whose members update in lockstep: every run takes one env step per tick, one batched
    forward picks all actions, one batched update learns for all.  A run that finishes leaves the batch (the
    learner is rebuilt from the others' states, so nobody pays for its slice any more)."""
    env = runs[0].env
    obs_space, action_space = ((env.observation_space, env.action_space) if runs[0].config.envs == 1 else
                               (env.single_observation_space, env.single_action_space))
    learner = DQNLearner([r.learner_config for r in runs], obs_space.shape[0], int(action_space.n),
                         [r.config.seed for r in runs])
    t0 = time.perf_counter()
    for k, run in enumerate(runs):
        if run.saved is not None:
            learner.load_member_state(k, run.saved["learner"])
        elif run.config.init_weights is not None:
            start_from_policy(learner, k, run.config.init_weights)
        run.open(tensorboard)
        if run.saved is None:
            run.save_state(learner, k, t0)  # episode 0: a run stopped in its first episode can be resumed
    batch = list(runs)
    shared = _shared_envs(runs, observers)
    slot_of = {id(run): k for k, run in enumerate(runs)}
    try:
        for k, run in enumerate(batch):
            if run.episode >= run.config.episodes:
                run.finish(learner, k, t0)
            elif signals.pending() is not None:
                run.stop(learner, k, t0)
            else:
                run.begin_episode(learner, k, observers, shared=shared is not None)
        learner, batch = _active_only(learner, batch)
        while batch:
            if shared is None:
                obs = np.stack([run.obs for run in batch])
                actions, q = learner.act(obs, np.stack([run.masks for run in batch]) if learner.needs_masks else None)
                steps = [run.step(actions[k], q[k], observers) for k, run in enumerate(batch)]
                next_obs, rewards, terminated = (np.stack([s[j] for s in steps]) for j in range(3))
                finals = [s[3] for s in steps]
                next_masks = np.stack([s[4] for s in steps]) if learner.needs_masks else None
            else:
                slots = np.array([slot_of[id(run)] for run in batch])
                obs = shared.obs[slots, None]
                actions, q = learner.act(obs, shared.masks[slots, None])
                next_obs, rewards, terminated, finals, next_masks = shared.step(slots, actions[:, 0])
            losses = learner.observe(obs, actions, rewards, next_obs, terminated, next_masks)
            finished = False
            for k, run in enumerate(batch):
                for i in range(run.config.envs):
                    run.returns[i] += float(rewards[k, i])
                    run.steps[i] += 1
                if losses is not None:
                    if not math.isfinite(losses[k]):
                        run.failure = run.diverged(float(losses[k]), learner, k)
                        learner.members[k].active = False  # its episode in flight is not written
                        finished = True
                        continue
                    for slot_losses in run.losses:
                        slot_losses.append(float(losses[k]))
                for i, info in finals[k].items():
                    row = run.end_episode(learner, k, info, observers, t0, i)
                    if bar is not None:
                        bar.update(1)
                        bar.set_postfix(SR=f"{row['completion_rate']:.3f}")
                    if run.episode >= run.config.episodes:
                        run.finish(learner, k, t0)
                        finished = True
                        break
                    if signals.pending() is not None:
                        run.stop(learner, k, t0)
                        finished = True
                        break
                    run.begin_episode(learner, k, observers, i, shared=shared is not None)
            if shared is not None:
                shared.restart()
            if finished:
                learner, batch = _active_only(learner, batch)
    finally:
        for run in runs:
            run.close()


def _shared_envs(runs: Sequence[_Run], observers: Sequence[RunObserver]) -> SharedGridEnvs | None:
    """The runs' envs as one `SharedGridEnvs` when they can be: several single-env grid runs of one map, task mode and
    MDP, nobody observing their steps; else None (each run steps its own env)."""
    first = runs[0]
    if len(runs) < 2 or observers or any(
            r.config.envs != 1 or r.config.world != "grid" or r.config.map != first.config.map
            or r.config.task != first.config.task or r.mdp_config != first.mdp_config for r in runs) or split_dynamic(
            first.config.map)[1] is not None:
        return None
    return SharedGridEnvs(first.config.map, first.mdp_config, first.config.task, [r.env.np_random for r in runs])


def _active_only(learner: DQNLearner, batch: list[_Run]) -> tuple[DQNLearner, list[_Run]]:
    """The learner and runs without the members that finished; each kept member's state moves over unchanged."""
    keep = [k for k, m in enumerate(learner.members) if m.active]
    if len(keep) == learner.k:
        return learner, batch
    if not keep:
        return learner, []
    smaller = DQNLearner([learner.members[k].config for k in keep], learner.spec.obs_dim, learner.spec.n_actions,
                         [learner.members[k].seed for k in keep])
    for i, k in enumerate(keep):
        smaller.load_member_state(i, learner.member_state(k))
    return smaller, [batch[k] for k in keep]
