"""The fleet's public benchmark suites (``agv bench fleet --suite NAME``): runs, POGEMA's replay, report and plot.

- ``pogema-warehouse``: POGEMA's lifelong warehouse (``wfi_warehouse``, 33×46), its starts and goal generator and
  its counting (`agv_mujoco.fleet.benchmarks.pogema`), 32–192 agents, 256 steps, seeds 0–127; every run's action
  log is replayed in POGEMA 1.4 itself and the throughput reported is POGEMA's.  Rules ``pogema`` (default: closed
  rotations executed, as POGEMA's ``soft`` collisions) or ``agv`` (this project's, rotations refused).
- ``movingai-warehouse``: lifelong on MovingAI's ``warehouse-10-20-10-2-1`` (``--map`` takes any
  ``warehouse-B-R-L-D-C``), 100–1,000 agents, 1,000 steps, the League of Robot Runners 2023 round-robin tasks
  (`agv_mujoco.fleet.benchmarks.lorr`), this project's rules.

Every run is one job (planner, agents, seed); jobs run here one after the other or as Ray tasks on a cluster
(``--ray ADDRESS``).  `write_results` writes ``runs.csv`` (the figures a seed determines: the same suite gives the
same bytes), ``timing.csv`` (planning time per step, which the machine determines), ``report.md`` (the tables,
with the published figures and their sources beside ours, and the rules that still differ) and
``throughput.png``.
"""

from __future__ import annotations

import csv
import io
import logging
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from agv_mujoco.core.atomic import atomic_write, atomic_write_text
from agv_mujoco.fleet.benchmarks.lorr import lorr_tasks
from agv_mujoco.fleet.benchmarks.pogema import pogema_tasks, replay, replay_spec
from agv_mujoco.fleet.planners import DEFAULT_EXECUTION, Planner, make_planner, policy_planner
from agv_mujoco.fleet.runner import run_grid
from agv_mujoco.fleet.tasks import GoalSequences
from agv_mujoco.maps.benchmark_maps import benchmark_layout, wfi_warehouse
from agv_mujoco.maps.layout import Layout

RULES = ("pogema", "agv")


@dataclass(frozen=True)
class Published:
    """A published mean per agent count, with where it was published."""

    method: str
    means: dict[int, float]
    source: str


POGEMA_SOURCE = ("POGEMA benchmark (Skrynnik et al., 'POGEMA: A Benchmark Platform for Cooperative Multi-Agent "
                 "Pathfinding', ICLR 2025), per-seed results in the pogema-benchmark repository, "
                 "raw_data_LMAPF/03-warehouse/{method}.json, mean avg_throughput over seeds 0-127")
POGEMA_PUBLISHED = (
    Published("RHCR", {32: 1.2248, 64: 2.2675, 96: 3.1033, 128: 3.4932, 160: 2.4562, 192: 1.5680},
              POGEMA_SOURCE.format(method="RHCR")),
    Published("Follower (learned)", {32: 1.1270, 64: 1.9567, 96: 2.6133, 128: 3.1510, 160: 3.5986, 192: 3.9372},
              POGEMA_SOURCE.format(method="Follower")),
    Published("QPLEX (learned)", {32: 1.0509, 64: 1.7376, 96: 2.2057, 128: 2.4218, 160: 2.4305, 192: 2.2570},
              POGEMA_SOURCE.format(method="QPLEX")),
)
"""The POGEMA paper's lifelong warehouse table: its two best methods and its best MARL baseline."""


@dataclass(frozen=True)
class Suite:
    name: str
    map_name: str
    agents: tuple[int, ...]
    steps: int
    seeds: int
    rules: str
    published: tuple[Published, ...]
    differences: tuple[str, ...]
    """The rules of the benchmark that the fleet still does not follow, for the report."""

    def layout(self, map_name: str | None = None) -> Layout:
        layout = benchmark_layout(map_name or self.map_name)
        if layout is None:
            raise ValueError(f"{map_name!r} is not a benchmark map (warehouse-B-R-L-D-C or wfi_warehouse)")
        return layout

    def tasks(self, layout: Layout, agents: int, seed: int, steps: int) -> GoalSequences:
        if self.name == "pogema-warehouse":
            return pogema_tasks(wfi_warehouse(), agents, seed, steps)
        return lorr_tasks(layout, agents, seed, steps)


SUITES = {
    "pogema-warehouse": Suite(
        "pogema-warehouse", "wfi_warehouse", (32, 64, 96, 128, 160, 192), 256, 128, "pogema", POGEMA_PUBLISHED,
        ("Planners see the whole map and every AGV (centralised, like RHCR); POGEMA's learned methods act on an "
         "11x11 window of it.",
         "Planning time is not limited: RHCR had 10 s per planning call in the published runs, ours are bounded by "
         "search iterations, and their time per step is printed.",
         "Published methods could read each agent's future goals from the benchmark's wrapper; ours see only the "
         "current goal.",
         "With rules 'agv' closed rotations are refused, which POGEMA executes; the default rules 'pogema' execute "
         "them, and every run is replayed in POGEMA 1.4 with equal positions.")),
    "movingai-warehouse": Suite(
        "movingai-warehouse", "warehouse-10-20-10-2-1", (100, 200, 400, 600, 800, 1000), 1000, 8, "agv", (),
        ("The League of Robot Runners 2023 agents turn in place (a 90-degree turn costs a step, moves are forward "
         "only); ours move in any of the four directions in one step.",
         "LoRR gives a planner 1 s per step and lets agents wait when it runs out; ours are bounded by search "
         "iterations, and their time per step is printed.",
         "LoRR draws with Python's random module, we with numpy's seeded generator (same distributions, other "
         "numbers).",
         "LoRR 2023 evaluated on its own maps (warehouse_large and others), not MovingAI's warehouses: no "
         "published figure exists for this protocol on these maps, so the report has none.")),
}


@dataclass(frozen=True)
class Job:
    suite: str
    planner: str
    """The planner's name, or for a policy file its planner's name and the file's stem (``guided-pibt:NAME``)."""
    agents: int
    seed: int
    steps: int
    rules: str
    map_name: str
    policy: str | None = None
    """A policy file whose planner runs (`agv_mujoco.fleet.planners.policy_planner`) instead of a named one."""
    execution: str = DEFAULT_EXECUTION
    """How a fleet policy's moves are executed (`agv_mujoco.fleet.planners.EXECUTIONS`)."""


def policy_runners(path: str | Path, executions: Iterable[str]) -> list[tuple[str, str]]:
    """(label, execution) for every way a policy file runs: a fleet policy once per execution, any other policy
    once.  The label is its planner's name and the file's stem, with ``-network`` for the network alone (its planner
    is named ``learned`` like the rules' one)."""
    from agv_mujoco.agents import load_policy

    policy = load_policy(path)
    if "fleet_observation" not in policy.meta or "guidance" in policy.meta:
        executions = [DEFAULT_EXECUTION]
    return [(f"{policy_planner(policy, e).name}{'-network' if e == 'network' else ''}:{Path(path).stem}", e)
            for e in executions]


def jobs(suite: Suite, planners: Iterable[str], agents: Iterable[int], seeds: Iterable[int], steps: int | None = None,
         rules: str | None = None, map_name: str | None = None, policies: Iterable[str] = (),
         executions: Iterable[str] = (DEFAULT_EXECUTION,)) -> list[Job]:
    executions = list(executions)
    runners = [(p, None, DEFAULT_EXECUTION) for p in planners] + [
        (label, str(f), e) for f in policies for label, e in policy_runners(f, executions)]
    return [Job(suite.name, label, n, s, steps or suite.steps, rules or suite.rules, map_name or suite.map_name, file,
                execution) for label, file, execution in runners for n in agents for s in seeds]


def job_planner(job: Job) -> Planner:
    if job.policy is None:
        return make_planner(job.planner)
    from agv_mujoco.agents import load_policy

    return policy_planner(load_policy(job.policy), job.execution)


def run_job(job: Job, keep_log: bool = False) -> dict:
    """One run: the fleet's own figures, its planning time, and (with `keep_log`) the cells for POGEMA's replay."""
    suite = SUITES[job.suite]
    layout = suite.layout(job.map_name)
    tasks = suite.tasks(layout, job.agents, job.seed, job.steps)
    began = time.perf_counter()
    run = run_grid(layout, job.agents, job_planner(job), job.steps, seed=job.seed, tasks=tasks,
                   keep_log=keep_log, allow_rotations=job.rules == "pogema")
    report = run.report
    row = {"planner": job.planner, "map": job.map_name, "rules": job.rules, "agents": job.agents, "seed": job.seed,
           "steps": job.steps, "goals": report["tasks_completed"], "throughput": report["tasks_completed"] / job.steps,
           "collisions": report["collisions"]["total"], "deadlocks": report["deadlocks"],
           "planner_ms_per_step": report["planner_ms_per_step"], "wall_s": time.perf_counter() - began}
    if keep_log:
        row["replay"] = replay_spec(wfi_warehouse(), job.seed, run.cells, layout.cols)
    return row


REPLAY_CHUNK = 64
"""Runs sent to one POGEMA worker at a time, each replayed as soon as its chunk is full, so the logs waiting for
the replay stay bounded: one worker holding every run of a 128-seed suite over six agent counts (2,304 logs of up
to 192 agents x 256 steps) needed 8 GB and was killed for memory on a 23 GB machine."""


def run_jobs(all_jobs: list[Job], ray_address: str | None = None, pogema_python: str | None = None,
             progress: Callable[[dict], None] = lambda row: None) -> list[dict]:
    """Every job, here or on the Ray cluster at `ray_address`; pogema-warehouse runs are then replayed in POGEMA
    (`REPLAY_CHUNK` runs per worker process) unless `pogema_python` is None."""
    replayed = pogema_python is not None
    waiting: list[tuple[dict, dict]] = []

    def finished(row: dict) -> None:
        if "replay" in row:
            waiting.append((row, row.pop("replay")))
            if len(waiting) >= REPLAY_CHUNK:
                _replay(waiting, pogema_python)
        progress(row)

    if ray_address is None:
        rows = []
        for job in all_jobs:
            rows.append(run_job(job, keep_log=replayed and job.suite == "pogema-warehouse"))
            finished(rows[-1])
    else:
        rows = _run_on_ray(all_jobs, ray_address, replayed, finished)
    if waiting:
        _replay(waiting, pogema_python)
    return rows


def _replay(waiting: list[tuple[dict, dict]], pogema_python: str) -> None:
    """Replay the waiting runs in one POGEMA worker, put POGEMA's counts in their rows and forget their logs."""
    for (row, _), result in zip(waiting, replay([spec for _, spec in waiting], pogema_python), strict=True):
        row["pogema_goals"], row["pogema_same_positions"] = result.goals, result.same_positions
    waiting.clear()


def _run_on_ray(all_jobs: list[Job], address: str, replayed: bool, progress: Callable[[dict], None]) -> list[dict]:
    try:
        import ray
    except ImportError:
        raise SystemExit("--ray needs Ray, which is not installed: pip install 'agv-mujoco[ray]'") from None
    ray.init(address=address, log_to_driver=False, logging_level=logging.WARNING)  # no INFO lines on stderr
    try:
        remote = ray.remote(num_cpus=1, max_retries=3)(run_job)
        pending = {remote.remote(job, replayed and job.suite == "pogema-warehouse"): i
                   for i, job in enumerate(all_jobs)}
        rows: list[dict | None] = [None] * len(all_jobs)
        while pending:
            [ready], _ = ray.wait(list(pending))
            rows[pending.pop(ready)] = row = ray.get(ready)
            progress(row)
        return rows  # type: ignore[return-value]
    finally:
        ray.shutdown()


# -- results -----------------------------------------------------------------------------------------------------
RUN_FIELDS = ("planner", "map", "rules", "agents", "seed", "steps", "goals", "throughput", "collisions", "deadlocks",
              "pogema_goals", "pogema_same_positions")
TIMING_FIELDS = ("planner", "agents", "seed", "planner_ms_per_step", "wall_s")


def _csv(rows: list[dict], fields: tuple[str, ...]) -> str:
    out = io.StringIO()
    writer = csv.DictWriter(out, fields, extrasaction="ignore", lineterminator="\n")
    writer.writeheader()
    for row in sorted(rows, key=lambda r: (r["planner"], r["agents"], r["seed"])):
        writer.writerow({k: (f"{v:.6f}" if isinstance(v, float) else v) for k, v in row.items()})
    return out.getvalue()


def summary(rows: list[dict]) -> dict[tuple[str, int], dict]:
    """(planner, agents) -> mean and std of the throughput (POGEMA's count where there is one), totals of collisions
    and deadlock spells, mean planning time per step, and how many runs POGEMA counted equal."""
    table: dict[tuple[str, int], dict] = {}
    for key in sorted({(r["planner"], r["agents"]) for r in rows}):
        group = [r for r in rows if (r["planner"], r["agents"]) == key]
        counted = [r.get("pogema_goals", r["goals"]) / r["steps"] for r in group]
        table[key] = {"mean": float(np.mean(counted)), "std": float(np.std(counted)), "runs": len(group),
                      "collisions": sum(r["collisions"] for r in group),
                      "deadlocks": sum(r["deadlocks"] for r in group),
                      "ms": float(np.mean([r["planner_ms_per_step"] for r in group])),
                      "pogema_equal": sum(1 for r in group if r.get("pogema_goals") == r["goals"]
                                          and r.get("pogema_same_positions")),
                      "pogema_replayed": sum(1 for r in group if "pogema_goals" in r)}
    return table


def report_text(suite: Suite, rows: list[dict], command: str) -> str:
    table = summary(rows)
    agents = sorted({n for _, n in table})
    planners = sorted({p for p, _ in table})
    lines = [f"# {suite.name}", "", f"```\n{command}\n```", ""]
    lines.append("| planner | " + " | ".join(str(n) for n in agents) + " |")
    lines.append("| --- |" + " --- |" * len(agents))
    for planner in planners:
        cells = []
        for n in agents:
            s = table.get((planner, n))
            cells.append("–" if s is None else f"{s['mean']:.3f} ± {s['std']:.3f} ({s['runs']} seeds)")
        lines.append(f"| {planner} (goals / step) | " + " | ".join(cells) + " |")
        lines.append(f"| {planner}: planning ms / step | " + " | ".join(
            "–" if (planner, n) not in table else f"{table[(planner, n)]['ms']:.1f}" for n in agents) + " |")
        lines.append(f"| {planner}: collisions, deadlock spells | " + " | ".join(
            "–" if (planner, n) not in table else f"{table[(planner, n)]['collisions']}, "
            f"{table[(planner, n)]['deadlocks']}" for n in agents) + " |")
        if any(table[k]["pogema_replayed"] for k in table if k[0] == planner):
            lines.append(f"| {planner}: runs POGEMA counted equal | " + " | ".join(
                "–" if (planner, n) not in table else f"{table[(planner, n)]['pogema_equal']} of "
                f"{table[(planner, n)]['pogema_replayed']}" for n in agents) + " |")
    for pub in suite.published:
        lines.append(f"| published: {pub.method} | " + " | ".join(
            f"{pub.means[n]:.3f}" if n in pub.means else "–" for n in agents) + " |")
    if suite.published:
        best = {n: max(p.means[n] for p in suite.published if n in p.means) for n in agents
                if any(n in p.means for p in suite.published)}
        for planner in planners:
            verdict = [("met" if table[(planner, n)]["mean"] >= best[n] else "not met") if (planner, n) in table
                       and n in best else "–" for n in agents]
            lines.append(f"| {planner} ≥ best published | " + " | ".join(verdict) + " |")
        lines += ["", "Sources:", ""] + [f"- {p.method}: {p.source}" for p in suite.published]
    lines += ["", "Rules that still differ from the benchmark's:", ""] + [f"- {d}" for d in suite.differences]
    lines += ["", "Planning time is wall time of the planner alone on the machine that ran the job."]
    return "\n".join(lines) + "\n"


def write_results(folder: Path, suite: Suite, rows: list[dict], command: str) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    atomic_write_text(folder / "runs.csv", _csv(rows, RUN_FIELDS))
    atomic_write_text(folder / "timing.csv", _csv(rows, TIMING_FIELDS))
    atomic_write_text(folder / "report.md", report_text(suite, rows, command))
    _plot(folder / "throughput.png", suite, rows)


def _plot(path: Path, suite: Suite, rows: list[dict]) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    table = summary(rows)
    fig, ax = plt.subplots(figsize=(6, 4))
    for planner in sorted({p for p, _ in table}):
        xs = sorted(n for p, n in table if p == planner)
        ax.errorbar(xs, [table[(planner, n)]["mean"] for n in xs], [table[(planner, n)]["std"] for n in xs],
                    marker="o", capsize=3, label=f"ours: {planner}")
    for pub in suite.published:
        xs = sorted(pub.means)
        ax.plot(xs, [pub.means[n] for n in xs], linestyle="--", marker="s", label=f"published: {pub.method}")
    ax.set_xlabel("agents")
    ax.set_ylabel("goals reached per step")
    ax.set_title(suite.name)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    with atomic_write(path, "wb") as fh:
        fig.savefig(fh, format="png", dpi=120)
    plt.close(fig)
