"""Fleet planners at the League of Robot Runners' scale: thousands of AGVs on MovingAI's largest warehouse.

    python scripts/bench/bench_fleet_scale.py [--map warehouse-20-40-10-2-2] [--agvs 1000,10000]
        [--planner pibt,windowed-lns] [--steps 100] [--seed 0] [--budget-ms 1000]

Every run is lifelong with the League of Robot Runners 2023 round-robin tasks (as ``agv bench fleet --suite
movingai-warehouse``), on this project's conflict rules.  Each step is timed in two parts: the planner's ``plan``
and the fleet's ``step``, which hands the next goal to every AGV that arrived and computes the distance fields of
goals not seen before (`agv_mujoco.fleet.distances`); the table's *step* is their sum, wall time and, beside it, the
CPU time of this process (the machine may be shared: wall time then counts other processes' turns too).  The League
gives a planner 1 s per step (``--budget-ms``).

Two peers in the same run: the distance field the fleet now computes (SciPy's breadth-first search on the free
cells) against the NumPy wavefront it replaces (`agv_mujoco.maps.planning.distance_field`), on the same goals, in
paired rounds (scripts/bench/paired.py: median and quartiles of the per-round speed-up, both sides' versions); and
the memory of the fields a run kept against the N x cells int32 goal matrix the fleet used to keep.
"""

from __future__ import annotations

import os
import statistics
import time

import numpy as np
import paired

from agv_mujoco.cli import run_script
from agv_mujoco.cli.common import CLIError, OneLineParser, positive_int, positive_ints, seed_value

FIELD_PEER_GOALS = 20


def field_peer(layout, seed: int, repeats: int) -> tuple[list[paired.Figure], float, float]:
    """Breadth-first on the free cells against the wavefront on the same goals, in paired rounds: the speed-up
    figure and the median CPU ms per field of each."""
    from agv_mujoco.maps.planning import FreeCellGraph, distance_field

    graph = FreeCellGraph(layout.obstacles)
    goals = np.random.default_rng(seed).choice(graph.cells, FIELD_PEER_GOALS, replace=False).tolist()

    def breadth_first() -> int:
        for goal in goals:
            graph.distances_from(goal)
        return len(goals)

    def wavefront() -> int:
        for goal in goals:
            distance_field(layout.obstacles, divmod(goal, layout.cols))
        return len(goals)

    here = paired.versions("scipy")
    sides = [paired.Side("breadth-first on free cells", lambda: paired.timed(breadth_first), here),
             paired.Side("NumPy wavefront", lambda: paired.timed(wavefront), here)]
    samples = paired.rounds(sides, repeats)
    ms = [paired.Spread.of([1000 / s[side.name].rate("cpu") for s in samples]).median for side in sides]
    return [paired.ratio(samples, *sides, "fleet scale: distance fields, breadth-first / wavefront")], *ms


def run(layout, planner_name: str, n: int, steps: int, seed: int) -> dict:
    from agv_mujoco.fleet import FleetGrid, make_planner
    from agv_mujoco.fleet.benchmarks.lorr import lorr_tasks

    wall, cpu = time.perf_counter(), time.process_time()
    fleet = FleetGrid(layout, n, lorr_tasks(layout, n, seed, steps), seed)
    planner = make_planner(planner_name)
    planner.reset(fleet, seed)
    setup = time.perf_counter() - wall, time.process_time() - cpu
    plan_ms, step_ms, cpu_ms = [], [], []
    for _ in range(steps):
        wall, cpu = time.perf_counter(), time.process_time()
        actions = planner.plan(fleet)
        planned = time.perf_counter()
        fleet.step(actions)
        done = time.perf_counter()
        plan_ms.append(1000 * (planned - wall))
        step_ms.append(1000 * (done - wall))
        cpu_ms.append(1000 * (time.process_time() - cpu))
    report = fleet.report()
    table = fleet.distances
    return {"planner": planner_name, "agents": n, "steps": steps, "setup_s": setup[0], "setup_cpu_s": setup[1],
            "plan_median": statistics.median(plan_ms), "plan_max": max(plan_ms),
            "step_median": statistics.median(step_ms), "step_max": max(step_ms),
            "cpu_median": statistics.median(cpu_ms), "cpu_max": max(cpu_ms),
            "throughput": report["tasks_completed"] / steps, "collisions": report["collisions"]["total"],
            "deadlocks": report["deadlocks"], "fields": table.computed, "field_mb": table.resident_bytes / 2**20,
            "matrix_mb": n * layout.rows * layout.cols * 4 / 2**20}


def main(argv: list[str] | None = None) -> int:
    parser = OneLineParser(description=__doc__.splitlines()[0])
    parser.add_argument("--map", default="warehouse-20-40-10-2-2", help="a MovingAI warehouse-B-R-L-D-C")
    parser.add_argument("--agvs", type=positive_ints, default="1000,10000", help="fleet sizes, comma-separated")
    parser.add_argument("--planner", default="pibt,windowed-lns", help="comma-separated planner names")
    parser.add_argument("--steps", type=positive_int, default=100)
    parser.add_argument("--seed", type=seed_value, default=0)
    parser.add_argument("--budget-ms", type=positive_int, default=1000, help="the planning budget per step")
    paired.add_arguments(parser, repeats=3)
    args = paired.parse_args(parser, argv)
    from agv_mujoco.fleet.planners import planner_name
    from agv_mujoco.maps.benchmark_maps import benchmark_layout

    layout = benchmark_layout(args.map) if args.map.startswith("warehouse-") else None
    if layout is None:
        raise CLIError(f"--map {args.map}: expected a MovingAI warehouse such as warehouse-20-40-10-2-2")
    try:
        planners = [planner_name(p) for p in args.planner.split(",")]
    except ValueError as exc:
        raise CLIError(f"--planner {args.planner}: {exc}") from None
    free = int((~layout.obstacles).sum())
    if max(args.agvs) > free - 1:
        raise CLIError(f"--agvs {max(args.agvs)}: {args.map} has {free} free cells")
    started = paired.machine()
    print(f"{args.map}: {layout.rows}x{layout.cols}, {free} free cells; League of Robot Runners round-robin tasks, "
          f"seed {args.seed}, {args.steps} steps; load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    figures, bfs, wavefront = field_peer(layout, args.seed, args.repeats)
    print(f"distance field, CPU ms (median of {args.repeats} paired rounds of {FIELD_PEER_GOALS} goals): "
          f"breadth-first on free cells {bfs:.2f}, NumPy wavefront {wavefront:.2f}\n")
    print("| planner | agents | setup s (CPU) | plan ms median / max | step ms median / max | step CPU ms median / "
          "max | goals / step | collisions | deadlocks | fields | field MB (N x cells int32 MB) | step <= "
          f"{args.budget_ms} ms |")
    print("| --- |" + " --- |" * 11)
    for n in args.agvs:
        for name in planners:
            r = run(layout, name, n, args.steps, args.seed)
            verdict = "met" if r["step_max"] <= args.budget_ms else (
                "median met" if r["step_median"] <= args.budget_ms else "not met")
            print(f"| {name} | {n} | {r['setup_s']:.1f} ({r['setup_cpu_s']:.1f}) | {r['plan_median']:.1f} / "
                  f"{r['plan_max']:.1f} | {r['step_median']:.1f} / {r['step_max']:.1f} | {r['cpu_median']:.1f} / "
                  f"{r['cpu_max']:.1f} | {r['throughput']:.2f} | {r['collisions']} | {r['deadlocks']} | "
                  f"{r['fields']} | {r['field_mb']:.0f} ({r['matrix_mb']:.0f}) | {verdict} |", flush=True)
    return paired.report("bench_fleet_scale", figures, args.json, started)


if __name__ == "__main__":
    raise SystemExit(run_script(main))
