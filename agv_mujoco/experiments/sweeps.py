"""The paper's experiments over seeds: which runs a sweep holds, running one, and dispatching many.

A sweep is a list of `RunSpec`s, each one training run followed by its evaluations (`runs.evaluation.evaluate`).
Every run lives in its own directory under the sweep root, and a re-run skips what is on disk already.  Locally,
runs of one map whose learners share a network shape and update schedule (every preset but `dueling`, over all
seeds) train as one batched learner in one process (`batches`, `agv_mujoco.runs.training.train_many`), which costs far
less than one process per run; a Ray task carries one run's chunk, so the runs spread over a cluster:

    ROOT/<map>/<algo>/seed<N>/{config.json, metrics.csv, timing.csv, policy.pt, eval-<map>-<mode>.json}

Two groups of runs:
- *paper*: trained and evaluated on one fixed map (``paper-10``, ``paper-30``), the same task every episode
  (Sections 4.2-4.3: Figures 6-10, Tables 2-4);
- *generalisation* (beyond the paper): trained on a new random layout per episode and evaluated on layouts it never
  saw, drawn from an evaluation seed stream disjoint from the training one (``random:10x10`` and
  ``warehouse:20x30``).
"""

from __future__ import annotations

import contextlib
import json
import logging
import os
import signal
import tempfile
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import asdict, dataclass
from multiprocessing import get_context
from pathlib import Path
from typing import Any

from agv_mujoco.agents import PRESETS, load_policy
from agv_mujoco.agents.dqn import BATCH_FIELDS
from agv_mujoco.core import signals
from agv_mujoco.core.atomic import atomic_write, atomic_write_json
from agv_mujoco.runs.evaluation import evaluate
from agv_mujoco.runs.training import TrainConfig, TrainingDiverged, read_metrics, read_run_config, train_many

ALGOS: tuple[str, ...] = ("bper", "dqn", "ddqn", "dueling", "per")
PAPER_MAPS: tuple[str, ...] = ("paper-10", "paper-30")
GENERAL_TRAIN_MAP = "random:10x10"
GENERAL_EVAL_MAPS: tuple[str, ...] = ("random:10x10", "warehouse:20x30")
MODES: tuple[str, ...] = ("greedy", "softmax")
EVAL_SEED_OFFSET = 10_000
"""Evaluation seeds are the run seed plus this, so evaluation layouts and tasks come from another stream than the
training ones (unseen layouts for generator maps)."""


def slug(map_spec: str) -> str:
    """A map spec as a directory/file name (``random:10x10`` -> ``random_10x10``)."""
    return map_spec.replace(":", "_").replace("/", "_")


@dataclass(frozen=True)
class RunSpec:
    """One training run and the evaluations that follow it.  `out` is relative to the sweep root, so the same spec
    runs on any machine (a Ray worker writes into its own scratch directory)."""

    algo: str
    map: str
    seed: int
    episodes: int
    eval_maps: tuple[str, ...]
    tasks: int

    @property
    def out(self) -> str:
        return f"{slug(self.map)}/{self.algo}/seed{self.seed}"

    def eval_path(self, run_dir: Path, eval_map: str, mode: str) -> Path:
        return run_dir / f"eval-{slug(eval_map)}-{mode}.json"


def plan(algos: Sequence[str] = ALGOS, maps: Sequence[str] = PAPER_MAPS, seeds: int = 5, episodes: int = 500,
         tasks: int = 500, general: bool = True, seeds_for: Mapping[str, int] | None = None) -> list[RunSpec]:
    """Every run of a sweep: algos x paper maps x seeds, plus (with `general`) algos x seeds on random layouts.
    `seeds_for` gives some training maps (``paper-30``, `GENERAL_TRAIN_MAP`) another seed count, to fit a budget."""
    unknown = sorted(set(algos) - set(PRESETS))
    if unknown:
        raise ValueError(f"unknown algorithms {', '.join(unknown)}; choose from {', '.join(PRESETS)}")
    seeds_for = seeds_for or {}
    groups = [(m, (m,)) for m in maps] + ([(GENERAL_TRAIN_MAP, GENERAL_EVAL_MAPS)] if general else [])
    return [RunSpec(a, m, s, episodes, eval_maps, tasks) for m, eval_maps in groups for a in algos
            for s in range(seeds_for.get(m, seeds))]


def _trained(run_dir: Path, episodes: int) -> bool:
    """Finished with exactly `episodes`; a run with more is another experiment, which this sweep must not report."""
    if not (run_dir / "policy.pt").exists():
        return False
    done = len(read_metrics(run_dir / "metrics.csv"))
    if done > episodes:
        raise ValueError(f"{run_dir} holds a run of {done} episodes, more than the {episodes} asked; "
                         "give this sweep another root (--out)")
    return done == episodes


def _evaluated(path: Path, tasks: int) -> bool:
    return path.exists() and json.loads(path.read_text())["tasks"] == tasks


def is_done(spec: RunSpec, root: Path) -> bool:
    """Trained for `spec.episodes` and every evaluation on disk with `spec.tasks` tasks: nothing left to do."""
    run_dir = root / spec.out
    return _trained(run_dir, spec.episodes) and all(
        _evaluated(spec.eval_path(run_dir, m, mode), spec.tasks) for m in spec.eval_maps for mode in MODES)


def execute(spec: RunSpec, root: str | Path, until: int | None = None) -> dict[str, Any]:
    """Train (or resume: an interrupted run continues from its state.pt, a shorter one is extended) and evaluate
    what is missing; returns the spec and the wall seconds this call spent.  `until` stops training at that many
    episodes, before the evaluations (a chunk of the run: `run_ray` sends runs as chains of chunks)."""
    return execute_batch([spec], root, until)[0]


def batches(specs: Iterable[RunSpec], max_members: int = 25) -> list[list[RunSpec]]:
    """Runs that can train as one batched learner: one training map, one `BATCH_FIELDS` signature of the preset
    (network shape, optimizer, update schedule), at most `max_members` per batch."""
    groups: dict[tuple, list[RunSpec]] = {}
    for spec in specs:
        preset = PRESETS[spec.algo]
        groups.setdefault((spec.map, *(repr(getattr(preset, f)) for f in BATCH_FIELDS)), []).append(spec)
    return [group[i:i + max_members] for group in groups.values() for i in range(0, len(group), max_members)]


def execute_batch(specs: Sequence[RunSpec], root: str | Path, until: int | None = None) -> list[dict[str, Any]]:
    """`execute` for runs of one batch (`batches`): the untrained ones train together as one batched learner,
    each then evaluated; returns one summary per spec (the wall seconds are the whole batch's)."""
    start = time.perf_counter()
    run_dirs = [Path(root) / spec.out for spec in specs]
    configs = [TrainConfig(algo=s.algo, map=s.map, episodes=s.episodes if until is None else min(until, s.episodes),
                           seed=s.seed, out=str(d)) for s, d in zip(specs, run_dirs, strict=True)]
    todo = [c for c in configs if not _trained(Path(c.out), c.episodes)]
    diverged: TrainingDiverged | None = None
    stopped: set[str] = set()
    if todo:
        resume = [(Path(c.out) / "state.pt").exists() and _same_run(Path(c.out), c) for c in todo]
        try:
            train_many(todo, resume=resume, progress=False, tensorboard=False)
        except TrainingDiverged as exc:  # the batch's other runs finished: evaluate them before saying so
            diverged = exc
            stopped = {c.out for c, result in zip(todo, exc.results, strict=True) if result is None}
    for spec, config, run_dir in zip(specs, configs, run_dirs, strict=True):
        if config.episodes == spec.episodes and config.out not in stopped:
            _evaluate_missing(spec, run_dir)
    if diverged is not None:
        raise diverged
    return [{"spec": asdict(spec), "wall_s": time.perf_counter() - start} for spec in specs]


def _evaluate_missing(spec: RunSpec, run_dir: Path) -> None:
    policy = load_policy(run_dir / "policy.pt")
    for eval_map in spec.eval_maps:
        for mode in MODES:
            path = spec.eval_path(run_dir, eval_map, mode)
            if not _evaluated(path, spec.tasks):
                result = evaluate(policy, eval_map, tasks=spec.tasks, seed=EVAL_SEED_OFFSET + spec.seed, mode=mode)
                for episode in result["episodes"]:
                    del episode["path"]  # up to 1200 cells per task: the figures need lengths only
                atomic_write_json(path, result)  # a killed sweep never leaves a half report that looks done


def _same_run(run_dir: Path, config: TrainConfig) -> bool:
    saved = read_run_config(run_dir)
    return all(getattr(saved, k) == getattr(config, k) for k in ("algo", "map", "seed", "task", "world"))


def _execute_packed(spec: RunSpec, files: dict[str, bytes], until: int | None = None
                    ) -> tuple[dict[str, Any], dict[str, bytes]]:
    """`execute` (up to `until` episodes) in a scratch directory seeded with the run's files so far; returns them
    all, for executors whose workers share no filesystem with the driver (Ray)."""
    with tempfile.TemporaryDirectory() as scratch:
        run_dir = Path(scratch) / spec.out
        unpack(files, run_dir)
        summary = execute(spec, scratch, until)
        return summary, pack(run_dir)


def pack(run_dir: Path) -> dict[str, bytes]:
    """A run's files by name; hidden ones (the run lock, a write in progress) stay where they are."""
    if not run_dir.exists():
        return {}
    return {p.name: p.read_bytes() for p in run_dir.glob("*") if p.is_file() and not p.name.startswith(".")}


def unpack(files: dict[str, bytes], run_dir: Path) -> None:
    """Write a run's files, each whole or not at all, so a driver stopped here resumes from a consistent run."""
    for name, data in files.items():
        with atomic_write(run_dir / name, "wb") as fh:
            fh.write(data)


def _cost(spec: RunSpec) -> tuple[int, int]:
    """Sort key for longest first (a 30x30 run takes several times a 10x10 one; more evaluation maps cost more), so
    the last worker does not finish alone."""
    sides = (int(n) for n in spec.map.replace("-", "x").replace(":", "x").split("x") if n.isdigit())
    return max(sides, default=0), len(spec.eval_maps)


def run_local(specs: Iterable[RunSpec], root: Path, workers: int,
              report: Callable[[dict[str, Any]], None] = print, max_members: int = 25) -> None:
    """Run specs as batches (`batches`) in `workers` processes (spawned: a fresh interpreter per worker, no
    inherited BLAS threads), the costliest batch first.

    SIGINT or SIGTERM to this process stops the workers the way one training run stops (`core.signals`): each
    gets SIGTERM, checkpoints its runs at the end of their episodes in flight and leaves, and the sweep raises
    `Interrupted` once they have; the next call resumes every run from there.  The workers ignore SIGINT
    themselves, so a Ctrl-C, which the terminal sends to all of them, is handled once, here."""
    groups = sorted(batches(specs, max_members), key=lambda g: (max(_cost(s) for s in g), len(g)), reverse=True)
    if workers <= 1:
        for group in groups:
            for summary in execute_batch(group, root):
                report(summary)
        return
    with ProcessPoolExecutor(max_workers=workers, mp_context=get_context("spawn"), initializer=_worker_start) as pool:
        try:
            for future in as_completed([pool.submit(_worker_batch, group, root) for group in groups]):
                for summary in future.result():
                    report(summary)
        except KeyboardInterrupt:  # signals.Interrupted (SIGINT, SIGTERM) among them
            for process in list(pool._processes.values()):  # noqa: SLF001 - the workers, stopped as one run is
                with contextlib.suppress(ProcessLookupError):
                    os.kill(process.pid, signal.SIGTERM)
            pool.shutdown(wait=True, cancel_futures=True)
            raise


_STOPPED = False
"""In a sweep worker: a signal has stopped it, so the batches already queued for it do not start."""


def _worker_start() -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the sweep's own process hands a Ctrl-C on as SIGTERM


def _worker_batch(specs: Sequence[RunSpec], root: str | Path) -> list[dict[str, Any]]:
    """`execute_batch` in a worker, which stops for good once a signal has stopped one of its batches."""
    global _STOPPED
    if _STOPPED:
        raise signals.Interrupted(signal.SIGTERM)
    try:
        return execute_batch(specs, root)
    except signals.Interrupted:
        _STOPPED = True
        raise


RAY_CHUNK_EPISODES = 50
"""Training episodes per Ray task: a run travels as a chain of tasks, so a lost worker costs at most this much."""
RAY_TASK_RETRIES = 3
"""How often Ray re-runs a task whose worker died (killed, out of memory, node lost) before the sweep fails."""


def _episodes_on_disk(run_dir: Path) -> int:
    path = run_dir / "metrics.csv"
    return len(read_metrics(path)) if path.exists() else 0


class RayUnavailable(ValueError):
    """``--ray`` cannot be used: Ray is not installed, or no cluster answers at the address (one line)."""


def run_ray(specs: Iterable[RunSpec], root: Path, address: str,
            report: Callable[[dict[str, Any]], None] = print, chunk_episodes: int = RAY_CHUNK_EPISODES) -> None:
    """Run specs as Ray tasks (one CPU each) on the cluster at `address` ("auto", "HOST:PORT", "ray://HOST:PORT").

    Run files travel with the tasks, so the workers need no shared filesystem.  Each run is a chain of tasks of at
    most `chunk_episodes` training episodes (the last one also evaluates); every task starts from the files the
    previous one brought back to `root` (its state.pt), so a worker that dies mid-run loses only its chunk: Ray
    re-runs that task (`RAY_TASK_RETRIES`) from the last files, and training resumes bit for bit, giving the same
    files as an uninterrupted run.  A driver stopped mid-sweep resumes the same way on its next call.  Ray is the
    optional extra ``agv-mujoco[ray]``; see docs/how-to/sweeps.md for clusters.
    """
    try:
        import ray
    except ImportError:
        raise RayUnavailable("--ray needs Ray, which is not installed: pip install 'agv-mujoco[ray]'") from None
    if chunk_episodes < 1:
        raise ValueError(f"chunk_episodes must be at least 1, got {chunk_episodes}")
    specs = sorted(specs, key=_cost, reverse=True)
    if not specs:
        return  # nothing left to run: no need to join the cluster
    try:  # at WARNING: Ray's "Connecting to existing Ray cluster" line would be a second line before the error
        ray.init(address=address, log_to_driver=False, logging_level=logging.WARNING)
    except ConnectionError as exc:  # Ray's AuthenticationError among them: a missing or wrong token
        raise RayUnavailable(f"--ray {address}: {str(exc).splitlines()[0]} (see docs/how-to/sweeps.md)") from None
    try:
        remote = ray.remote(num_cpus=1, max_retries=RAY_TASK_RETRIES)(_execute_packed)
        pending: dict[Any, tuple[RunSpec, int]] = {}
        wall: dict[str, float] = {}

        def submit(spec: RunSpec) -> None:
            run_dir = root / spec.out
            until = min(spec.episodes, _episodes_on_disk(run_dir) + chunk_episodes)
            pending[remote.remote(spec, pack(run_dir), until)] = (spec, until)

        for spec in specs:
            submit(spec)
        while pending:
            [ready], _ = ray.wait(list(pending))
            spec, until = pending.pop(ready)
            summary, files = ray.get(ready)
            unpack(files, root / spec.out)
            wall[spec.out] = wall.get(spec.out, 0.0) + summary["wall_s"]
            if until < spec.episodes:
                submit(spec)
            else:
                report({**summary, "wall_s": wall.pop(spec.out)})
    finally:
        ray.shutdown()
