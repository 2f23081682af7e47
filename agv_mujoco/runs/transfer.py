"""Sim-to-grid transfer: one policy, the same tasks in `GridWorld` and in `MujocoWorld`, compared episode by episode.

A task is (layout, start, goal, policy seed), drawn from ``(seed, task index)`` alone, so every task is
reproducible on its own and the tasks can run in any order or in parallel with the same result.  Both episodes of
a task go through `evaluation.evaluate` with the task's seed, which seeds the env (and so the physical world's
reset) and the acting rng: in greedy mode the policy is deterministic anyway, and in softmax mode both worlds draw
the same numbers.  Any difference between the two episodes is therefore the physical world's doing, and
`transfer_trace.first_divergence` names it.

Physical episodes are the slow part (~20 ms of wall time per move on one core), so `transfer` spreads tasks over
worker processes; `mujoco.batch` is not in MuJoCo 4.0.1, and the wheel controller is per-world Python anyway.

Report format (``agv transfer --json``; also docs/explanation/transfer.md)::

    {"settings": {...}, "summary": {"tasks", "success_grid", "success_mujoco", "success_difference",
     "identical_paths", "divergent", "causes": {...}, "contacts", "episodes_with_contacts", "timeouts",
     "pose_error_mean_m", "pose_error_max_m", "heading_error_mean_deg", "heading_error_max_deg",
     "estimate_error_mean_m", "estimate_error_max_m", "belief_off_map", "belief_in_shelf", "failed_tasks",
     "sim_time_per_move_s", "wall_time_per_move_s", "wall_s", "workers"},
     "episodes": [{"task", "map", "layout", "start", "goal", "seed", "optimal_length", "identical_path",
                   "grid": {success, steps, blocked, path}, "mujoco": {... + physics figures},
                   "divergence": null | {"step", "cause", "cause_step", "grid": {...}, "mujoco": {...}}}
                  | {"task", "map", "layout", "start", "goal", "seed", "error"}]}

Never a lost report: a task whose episode raises is recorded with its error (``"error"``: the exception's type and
message) and the other tasks finish; the summary counts it in ``failed_tasks`` and leaves it out of every other
figure.  Paths are the true cells; the physical AGV decides on its own pose estimate (`PhysicsConfig.localisation`),
whose error from the truth is ``estimate_error_*`` and whose cell off the map or inside a shelf is ``belief_*``.
"""

from __future__ import annotations

import time
from collections import Counter
from collections.abc import Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Any

import numpy as np

from agv_mujoco.agents.baselines import Baseline
from agv_mujoco.agents.policy import ActMode, Policy
from agv_mujoco.envs.agv_env import TaskMode
from agv_mujoco.envs.mdp import MDPConfig
from agv_mujoco.envs.observers import EpisodeSummary, RunObserver, StepEvent
from agv_mujoco.maps.dynamic import DynamicConfig
from agv_mujoco.maps.generators import random_task
from agv_mujoco.maps.layout import N_ACTIONS, Layout, action_names
from agv_mujoco.maps.planning import shortest_length
from agv_mujoco.maps.specs import LayoutSource, resolve
from agv_mujoco.runs.evaluation import cap_rule, dynamic_lines, dynamic_summary, evaluate, localisation
from agv_mujoco.runs.transfer_trace import CAUSES, Trace, TraceObserver, first_divergence

if TYPE_CHECKING:
    from agv_mujoco.envs.agv_env import AGVEnv

ACTION_LABELS = action_names(N_ACTIONS + 1)
"""Names of the actions a trace may hold: the four moves and, among moving obstacles, the wait."""


@dataclass(frozen=True)
class Acting:
    """How the policy acts, the same in both worlds (`evaluation.evaluate`'s options): `mode`, the softmax `tau`
    (None: the policy's final training tau), and greedy `loop_memory` (which needs only the reported cell)."""

    mode: ActMode = "greedy"
    tau: float | None = None
    loop_memory: bool = False
    max_steps: int | None = None
    """The cap of every episode (`evaluation.evaluation_cap`); None: the larger of the policy's and the map's."""


@dataclass(frozen=True)
class Task:
    """One comparison: the layout (with its start and goal) and the seed both worlds' episodes run with."""

    index: int
    layout: Layout
    seed: int
    dynamic: DynamicConfig | None = None
    """The moving obstacles of the map spec (both worlds draw the same ones from the task's seed)."""


def make_tasks(map_spec: str, count: int, seed: int, task: TaskMode = "random") -> list[Task]:
    """`count` tasks on `map_spec`; task i depends only on (seed, i).  "random" draws start and goal among the free
    cells (on a fixed map such as paper-10 the only way to get more than one task); "fixed" keeps the layout's."""
    source = resolve(map_spec)
    tasks = []
    for index in range(count):
        rng = np.random.default_rng([seed, index])
        layout = source.sample(rng)
        if task == "random":
            layout = random_task(layout, rng)
        tasks.append(Task(index, layout, int(rng.integers(2 ** 31)), source.dynamic))
    return tasks


class _Renumbered:
    """Passes events on to a caller's observer under the transfer's episode number (2 i grid, 2 i + 1 physics), with
    the world and task in the episode summary's `extra`, and keeps `evaluate` from closing it after each
    single-episode call: the transfer closes it once, at the end."""

    def __init__(self, observer: RunObserver, episode: int, world: str, task: int) -> None:
        self.observer, self.episode, self.world, self.task = observer, episode, world, task

    def on_episode_start(self, episode: int, env: AGVEnv) -> None:
        self.observer.on_episode_start(self.episode, env)

    def on_step(self, event: StepEvent) -> None:
        self.observer.on_step(replace(event, episode=self.episode))

    def on_episode_end(self, summary: EpisodeSummary) -> None:
        extra = {**summary.extra, "world": self.world, "task": self.task}
        self.observer.on_episode_end(replace(summary, episode=self.episode, extra=extra))

    def close(self) -> None:
        """Left to the transfer."""


def run_episode(policy: Policy | Baseline, task: Task, world: str, acting: Acting = Acting(),
                physics: dict[str, Any] | None = None, observers: Sequence[RunObserver] = (),
                episode: int = 0) -> Trace:
    """One episode of `task` in `world` through the evaluation loop, as a trace, to the evaluation's cap
    (`evaluation.evaluation_cap`: `acting.max_steps`, or the larger of the policy's and the map's default)."""
    tracer = TraceObserver()
    source = LayoutSource(task.layout.name or "layout", layouts=(task.layout,), dynamic=task.dynamic)
    evaluate(policy, source, tasks=1, seed=task.seed, mode=acting.mode, world=world, task="fixed",
             observers=[tracer, *(_Renumbered(o, episode, world, task.index) for o in observers)],
             world_options=physics if world == "mujoco" else None, tau=acting.tau, loop_memory=acting.loop_memory,
             max_steps=acting.max_steps)
    return tracer.trace


def compare_task(policy: Policy | Baseline, task: Task, acting: Acting = Acting(),
                 physics: dict[str, Any] | None = None, observers: Sequence[RunObserver] = ()) -> dict[str, Any]:
    """Run `task` in both worlds and return its episode record (see the module doc); a task that raises is
    recorded with its error instead, so that the other tasks and the report survive it."""
    layout = task.layout
    record = {"task": task.index, "map": layout.name, "layout": layout.to_text(), "start": list(layout.start),
              "goal": list(layout.goal), "seed": task.seed}
    try:
        grid = run_episode(policy, task, "grid", acting, None, observers, 2 * task.index)
        mujoco = run_episode(policy, task, "mujoco", acting, physics, observers, 2 * task.index + 1)
    except Exception as exc:  # noqa: BLE001 - any failure of one task is recorded, never lost with the others
        return {**record, "error": f"{type(exc).__name__}: {exc}"}
    divergence = first_divergence(grid, mujoco)
    return {
        **record,
        "optimal_length": shortest_length(layout.obstacles, layout.start, layout.goal),
        "identical_path": grid.path == mujoco.path,
        "grid": {**grid.figures(), "path": [list(c) for c in grid.path]},
        "mujoco": {**mujoco.figures(), "path": [list(c) for c in mujoco.path]},
        "divergence": None if divergence is None else divergence.to_dict(),
    }


_WORKER: dict[str, Any] = {}


def _init_worker(policy: Policy | Baseline, acting: Acting, physics: dict[str, Any] | None) -> None:
    _WORKER.update(policy=policy, acting=acting, physics=physics)


def _worker_compare(task: Task) -> dict[str, Any]:
    return compare_task(_WORKER["policy"], task, _WORKER["acting"], _WORKER["physics"])


def compare_tasks(policy: Policy | Baseline, tasks: Sequence[Task], acting: Acting = Acting(),
                  physics: dict[str, Any] | None = None, workers: int = 1,
                  observers: Sequence[RunObserver] = ()) -> Iterator[dict[str, Any]]:
    """The episode records of `tasks`, in task order, one process or `workers` processes.  Observers need the
    live env, so they only run in-process (`workers` 1)."""
    if workers < 1:
        raise ValueError(f"workers must be at least 1, got {workers}")
    if observers and workers > 1:
        raise ValueError("observers (--record) watch the live env, so they need workers 1")
    if workers == 1:
        for task in tasks:
            yield compare_task(policy, task, acting, physics, observers)
        return
    with ProcessPoolExecutor(workers, initializer=_init_worker, initargs=(policy, acting, physics)) as pool:
        yield from pool.map(_worker_compare, tasks)


def transfer(policy: Policy | Baseline, map_spec: str, tasks: int = 200, seed: int = 0, mode: ActMode = "greedy",
             task: TaskMode = "random", physics: dict[str, Any] | None = None, workers: int = 1,
             observers: Sequence[RunObserver] = (), tau: float | None = None, loop_memory: bool = False,
             max_steps: int | None = None, progress: bool = False) -> dict[str, Any]:
    """Compare `policy` in both worlds on `tasks` tasks of `map_spec` and return the report (module doc).
    `physics` are `PhysicsConfig` overrides for the physical world (e.g. the disturbances, `localisation`).  Every
    episode runs to `evaluation.evaluation_cap`: `max_steps` when given (a greedy policy that loops costs the cap in
    physical moves), else the larger of the policy's cap and the map's default."""
    from tqdm import tqdm

    if loop_memory and mode != "greedy":
        raise ValueError("loop memory is a greedy-mode option")
    acting = Acting(mode, tau, loop_memory, max_steps)
    task_list = make_tasks(map_spec, tasks, seed, task)
    t0 = time.perf_counter()
    try:
        episodes = list(tqdm(compare_tasks(policy, task_list, acting, physics, workers, observers),
                             total=len(task_list), unit="task", disable=not progress, leave=False,
                             desc=f"transfer {map_spec} (grid + mujoco)"))
    finally:
        for observer in observers:
            observer.close()
    wall = time.perf_counter() - t0
    config = MDPConfig(**policy.mdp)
    settings = {"map": map_spec, "tasks": tasks, "seed": seed, "mode": mode, "task": task,
                "tau": (policy.tau if tau is None else tau) if mode == "softmax" else None,
                "loop_memory": loop_memory, "physics": dict(physics or {}), "max_steps": max_steps,
                "cap_rule": cap_rule(config, max_steps),
                "localisation": {"grid": localisation("grid", config), "mujoco": localisation("mujoco", config,
                                                                                               physics)},
                "workers": workers, "mdp": policy.mdp,
                "trained_world": (policy.meta.get("train", {}).get("world", "grid") if isinstance(policy, Policy)
                                  else None)}
    return {"settings": settings, "summary": summarize(episodes, wall, workers), "episodes": episodes}


def _weighted_mean(episodes: list[dict[str, Any]], key: str) -> float | None:
    """A per-move figure averaged over every executed move of every episode (not a mean of episode means)."""
    pairs = [(e["mujoco"][key], e["mujoco"]["steps"] - e["mujoco"]["blocked"]) for e in episodes
             if e["mujoco"][key] is not None]
    moves = sum(n for _, n in pairs)
    return sum(v * n for v, n in pairs) / moves if moves else None


def summarize(records: list[dict[str, Any]], wall_s: float, workers: int) -> dict[str, Any]:
    """The summary block of a report.  A task that failed with an error counts as a failure in both worlds and
    as a path that is not identical; its figures are missing from the rest."""
    n = len(records)
    episodes = [e for e in records if "error" not in e]
    grid = sum(e["grid"]["success"] for e in episodes) / n if n else 0.0
    mujoco = sum(e["mujoco"]["success"] for e in episodes) / n if n else 0.0
    causes = Counter(e["divergence"]["cause"] for e in episodes if e["divergence"])
    physical = [e["mujoco"] for e in episodes]
    maxima = {key: max((p[key] for p in physical if p[key] is not None), default=None)
              for key in ("pose_error_max_m", "heading_error_max_deg", "estimate_error_max_m")}
    return {
        "tasks": n,
        "failed_tasks": n - len(episodes),
        "success_grid": grid,
        "success_mujoco": mujoco,
        "success_difference": grid - mujoco,
        "identical_paths": sum(e["identical_path"] for e in episodes) / n if n else 0.0,
        "divergent": sum(causes.values()),
        "causes": {cause: causes.get(cause, 0) for cause in CAUSES},
        "contacts": sum(p["contacts"] for p in physical),
        "episodes_with_contacts": sum(p["contacts"] > 0 for p in physical),
        "timeouts": sum(p["timeouts"] for p in physical),
        "pose_error_mean_m": _weighted_mean(episodes, "pose_error_mean_m"),
        "heading_error_mean_deg": _weighted_mean(episodes, "heading_error_mean_deg"),
        "estimate_error_mean_m": _weighted_mean(episodes, "estimate_error_mean_m"),
        "belief_off_map": sum(p["belief_off_map"] for p in physical),
        "belief_in_shelf": sum(p["belief_in_shelf"] for p in physical),
        **maxima,
        "sim_time_per_move_s": _weighted_mean(episodes, "sim_time_per_move_s"),
        "wall_time_per_move_s": _weighted_mean(episodes, "wall_time_per_move_s"),
        "wall_s": wall_s,
        "workers": workers,
    } | ({"dynamic": {world: dynamic_summary([{**e[world], "optimal": e["optimal_length"]} for e in episodes])
                      for world in ("grid", "mujoco")}} if episodes and "dynamic" in episodes[0]["grid"] else {})


def summary_lines(report: dict[str, Any]) -> list[str]:
    """The summary of a report for the terminal."""
    s, cfg = report["summary"], report["settings"]

    def num(value: float | None, fmt: str) -> str:
        return "-" if value is None else format(value, fmt)

    causes = ", ".join(f"{k} {v}" for k, v in s["causes"].items() if v) or "none"
    disturbances = ", ".join(f"{k}={v}" for k, v in cfg["physics"].items()) or "none"
    memory = " with loop memory" if cfg["loop_memory"] else ""
    where = cfg["localisation"]
    lines = [
        f"{s['tasks']} tasks on {cfg['map']} ({cfg['task']} tasks, {cfg['mode']}{memory}, seed {cfg['seed']}; "
        f"physics overrides: {disturbances})",
        f"protocol      cap: {cfg['cap_rule']}; localisation {where['grid']}, mujoco: {where['mujoco']}",
    ]
    if s["failed_tasks"]:
        failed = [e for e in report["episodes"] if "error" in e]
        lines.append(f"FAILED        {s['failed_tasks']} tasks (counted as failures), first: task {failed[0]['task']}: "
                     f"{failed[0]['error']}")
    estimate = ""
    if s["estimate_error_mean_m"] is not None:
        estimate = (f"  estimate error mean {num(s['estimate_error_mean_m'], '.4f')} m max "
                    f"{num(s['estimate_error_max_m'], '.4f')} m; belief off the map {s['belief_off_map']} steps, "
                    f"in a shelf {s['belief_in_shelf']}")
    return lines + [
        f"success       grid {s['success_grid']:.3f}  mujoco {s['success_mujoco']:.3f}  "
        f"difference {s['success_difference']:+.3f}",
        f"paths         identical {s['identical_paths']:.3f}  divergent {s['divergent']} ({causes})",
        f"physics       contacts {s['contacts']} in {s['episodes_with_contacts']} episodes  timeouts {s['timeouts']}  "
        f"pose error mean {num(s['pose_error_mean_m'], '.4f')} m max {num(s['pose_error_max_m'], '.4f')} m  "
        f"heading mean {num(s['heading_error_mean_deg'], '.2f')} max {num(s['heading_error_max_deg'], '.2f')} deg"
        + estimate,
        f"time per move sim {num(s['sim_time_per_move_s'], '.3f')} s  wall {num(s['wall_time_per_move_s'], '.4f')} s"
        f"  ({s['wall_s']:.1f} s wall in all, {s['workers']} worker{'s' if s['workers'] > 1 else ''})",
    ] + [f"{world:<6} {line}" for world, d in s.get("dynamic", {}).items() for line in dynamic_lines(d)]




def divergence_lines(report: dict[str, Any], limit: int = 10) -> list[str]:
    """One line per divergent episode (the first `limit`): where the worlds parted and why."""
    lines = []
    divergent = [e for e in report["episodes"] if e.get("divergence")]
    for e in divergent[:limit]:
        d = e["divergence"]
        g, m = d["grid"], d["mujoco"]
        because = f"{d['cause']} at step {d['cause_step']}" if d["cause_step"] != d["step"] else d["cause"]
        lines.append(f"task {e['task']}: step {d['step']} at {tuple(g['cell'])}, {because}; sensed grid {g['sensed']} "
                     f"mujoco {m['sensed']}, action grid {ACTION_LABELS[g['action']]} mujoco "
                     f"{ACTION_LABELS[m['action']]}, to {tuple(g['cell_after'])} vs {tuple(m['cell_after'])}")
    if len(divergent) > limit:
        lines.append(f"... {len(divergent) - limit} more in the --json report")
    return lines

