"""Moves/s of the MuJoCo world against its true bound and against an older version of itself, in one run.

    python scripts/bench/bench_physics.py                                  # paper-30 and a 50x50 warehouse
    python scripts/bench/bench_physics.py --map paper-10 --moves 500 --peer-ref none
    python scripts/bench/bench_physics.py --peer-ref 57ddd78               # the peer: main before issue 14

For each map, a random walk of `--moves` actions (seed `--seed`) runs in the world; its moves/s count the moves that
drove (a blocked move runs no physics) and time the whole `MujocoWorld.move`, sensing included.

The **bound** is the bare AGV doing the same primitives on an empty floor of the same size: the same AGV, cell
size and physics settings, the walk's executed actions replayed from the same start through
`MujocoWorld.drive_to_neighbour` (turn + drive, no sensing, no bookkeeping). It is what the world would reach if
shelves, sensing and everything but driving the AGV were free; the world's share of it is its overhead.

The **peer** is the same walk in a git revision of this project (`--peer-ref`, default `57ddd78`: main before issue
14), exported to a temporary folder and run in a subprocess on the same core: the speed-up is measured, not recalled.

With ``--dynamic-fleet people=8,forklifts=2`` a second table times a physical fleet (``--fleet-agvs`` AGVs executing
a PIBT plan of ``--fleet-steps`` steps on warehouse-20x30) with those people and forklifts against the same fleet and
plan without them, the two runs interleaved (A, B, A, B ...): simulated seconds per CPU second (the real-time
factor) of each, and their ratio.

Pinned to one core by default; every rate is per CPU second of the process that did the work, so other users of a
shared machine do not skew one figure against another.
"""

from __future__ import annotations

import json
import os
import time
from pathlib import Path

import numpy as np
from revision_peer import run_in_revision

from agv_mujoco.cli import run_script
from agv_mujoco.cli.common import OneLineParser, check_paths, positive_int, seed_value
from agv_mujoco.core.atomic import atomic_write_text
from agv_mujoco.maps.dynamic import DynamicConfig, parse_dynamic
from agv_mujoco.maps.layout import Layout
from agv_mujoco.maps.specs import resolve
from agv_mujoco.worlds.mujoco import MujocoWorld, PhysicsConfig
from agv_mujoco.worlds.mujoco.builder import build_spec

# isort: split
import mujoco  # after agv_mujoco.worlds.mujoco, which picks the headless GL backend

DEFAULT_PEER = "57ddd78"
TARGET_BOUND_SHARE = 0.8
TARGET_SPEEDUP = 3.0

# Runs in the peer's interpreter with the peer's package first on sys.path: only API both versions have.
PEER_WALK = """
import json, sys, time
import numpy as np
from agv_mujoco.maps.layout import Layout
from agv_mujoco.worlds.mujoco import MujocoWorld
text, cell_size, actions = json.loads(sys.stdin.read())
layout = Layout.from_text(text, cell_size)
world = MujocoWorld()
world.reset(layout, layout.start, np.random.default_rng(0))
executed, cpu = 0, 0.0
for action in actions:
    t = time.process_time()
    result = world.move(action)
    dt = time.process_time() - t
    if not result.blocked:
        executed, cpu = executed + 1, cpu + dt
print(json.dumps({"executed": executed, "cpu": cpu}))
"""


def walk(world: MujocoWorld, layout: Layout, actions: list[int]) -> dict:
    """The world's random walk: CPU time of the executed moves and their physical figures."""
    world.reset(layout, layout.start, np.random.default_rng(0))
    executed, cpu, steps, timeouts, worst_pos, worst_deg = [], 0.0, 0, 0, 0.0, 0.0
    for action in actions:
        t = time.process_time()
        result = world.move(action)
        dt = time.process_time() - t
        if result.blocked:
            continue
        executed.append(action)
        cpu += dt
        steps += result.details["physics_steps"]
        timeouts += result.details["timeout"]
        worst_pos = max(worst_pos, result.details["pose_error"][0])
        worst_deg = max(worst_deg, result.details["pose_error"][1])
    return {"executed": executed, "cpu": cpu, "steps": steps, "timeouts": timeouts, "worst_pos": worst_pos,
            "worst_deg": worst_deg, "contacts": world.controller.touches, "sim_time": float(world.data.time)}


def bound(layout: Layout, executed: list[int], config: PhysicsConfig) -> float:
    """Moves/s of the bare primitives of `executed` on an empty floor of the layout's size, from its start."""
    empty = Layout(np.zeros(layout.shape, dtype=bool), layout.start, layout.goal, layout.cell_size)
    world = MujocoWorld(config)
    world.reset(empty, empty.start, np.random.default_rng(0))
    t = time.process_time()
    for action in executed:
        world.drive_to_neighbour(action)
    return len(executed) / (time.process_time() - t)


def peer_rate(ref: str, layout: Layout, actions: list[int]) -> float | None:
    """Moves/s of the same walk in git revision `ref` of this repository (None when it cannot be run)."""
    out = run_in_revision(ref, PEER_WALK, json.dumps([layout.to_text(), layout.cell_size, actions]))
    if out is None:
        return None
    result = json.loads(out)
    return result["executed"] / result["cpu"]


def bench_map(spec: str, moves: int, seed: int, config: PhysicsConfig, peer: str | None, repeats: int) -> dict:
    """One table row; world, bound and peer rates are each the best of `repeats` runs of the same walk."""
    layout = resolve(spec).sample(np.random.default_rng(seed))
    actions = [int(a) for a in np.random.default_rng(seed).integers(4, size=moves)]
    t = time.process_time()
    model = build_spec(layout, config.timestep).compile()
    build_ms = 1000 * (time.process_time() - t)
    world = MujocoWorld(config)
    walks = [walk(world, layout, actions) for _ in range(repeats)]
    w = walks[0]
    executed = len(w["executed"])
    row = {"map": spec, "size": f"{layout.rows}x{layout.cols}", "shelf_cells": int(layout.obstacles.sum()),
           "geoms": model.ngeom, "build_ms": build_ms, "executed": executed, "blocked": moves - executed,
           "world": max(executed / r["cpu"] for r in walks),
           "bound": max(bound(layout, w["executed"], config) for _ in range(repeats)),
           "steps_per_move": w["steps"] / executed, "timeouts": w["timeouts"], "contacts": w["contacts"],
           "sim_time": w["sim_time"], "worst_pos_cm": 100 * w["worst_pos"], "worst_deg": w["worst_deg"]}
    row["share"] = row["world"] / row["bound"]
    peers = [peer_rate(peer, layout, actions) for _ in range(repeats)] if peer else [None]
    row["peer"] = None if None in peers else max(peers)
    row["speedup"] = row["world"] / row["peer"] if row["peer"] else None
    return row


TARGET_REAL_TIME = 10.0


def bench_fleet(dynamic: DynamicConfig, agvs: int, steps: int, seed: int, config: PhysicsConfig,
                repeats: int) -> dict:
    """Real-time factor of a physical fleet executing one grid plan, with and without `dynamic`, interleaved."""
    from agv_mujoco.fleet import make_planner, run_grid
    from agv_mujoco.fleet.physical_run import execute_plan

    layout = resolve("warehouse-20x30").sample(np.random.default_rng(seed))
    plan = run_grid(layout, agvs, make_planner("pibt"), steps, seed=seed, keep_log=True)
    best: dict[str, float] = {"without": 0.0, "with": 0.0}
    reports: dict[str, dict] = {}
    for _ in range(repeats):
        for label, obstacles in (("without", None), ("with", dynamic)):
            t = time.process_time()
            report = execute_plan(layout, plan, config, seed=seed, dynamic=obstacles)
            cpu = time.process_time() - t
            best[label] = max(best[label], report["sim_seconds"] / cpu)
            reports[label] = report
    return {"agvs": agvs, "steps": steps, "dynamic": dynamic.to_text(), "without": best["without"],
            "with": best["with"], "ratio": best["with"] / best["without"],
            "sim_seconds": reports["with"]["sim_seconds"], "mover_contacts": reports["with"]["agv_mover_contacts"]}


def main(argv: list[str] | None = None) -> int:
    parser = OneLineParser(description=__doc__.split("\n")[0])
    parser.add_argument("--map", action="append", help="map spec, repeatable (default: paper-30 and warehouse:50x50)")
    parser.add_argument("--moves", type=positive_int, default=300, help="random actions per map (default %(default)s)")
    parser.add_argument("--seed", type=seed_value, default=0, help="draws the map (for a generator) and the walk")
    parser.add_argument("--repeats", type=positive_int, default=3,
                        help="runs of each rate; the best counts (default 3)")
    parser.add_argument("--peer-ref", default=DEFAULT_PEER,
                        help="git revision timed on the same walk as the peer (default %(default)s, main before "
                             "issue 14); 'none' skips it")
    parser.add_argument("--physics", action="append", default=[], metavar="KEY=VALUE",
                        help="a PhysicsConfig setting for this world (not the peer's), e.g. timestep=0.004")
    parser.add_argument("--all-cores", action="store_true", help="do not pin the process to one core")
    parser.add_argument("--json", type=Path, help="also write the rows here")
    parser.add_argument("--dynamic-fleet", metavar="KEY=VALUE,...",
                        help="also time a physical fleet among these people and forklifts (e.g. people=8,forklifts=2)")
    parser.add_argument("--fleet-agvs", type=positive_int, default=16, help="AGVs of the --dynamic-fleet row")
    parser.add_argument("--fleet-steps", type=positive_int, default=60, help="plan steps of the --dynamic-fleet row")
    args = parser.parse_args(argv)
    check_paths(outputs={"--json": args.json})
    if not args.all_cores and hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})  # the peer subprocess inherits the pinning
    config = PhysicsConfig(**{k: float(v) for k, v in (item.split("=", 1) for item in args.physics)})
    peer = None if args.peer_ref == "none" else args.peer_ref
    rows = [bench_map(spec, args.moves, args.seed, config, peer, args.repeats) for spec in args.map or ["paper-30",
                                                                                          "warehouse:50x50"]]
    print(f"bench_physics ({'all cores' if args.all_cores else 'one core'}, rates per CPU second, MuJoCo "
          f"{mujoco.__version__}, dt {config.timestep} s, control {config.control_hz:g} Hz, {args.moves} random "
          f"actions, seed {args.seed}, best of {args.repeats})")
    print("| map | geoms | build (ms) | executed / blocked | steps per move | bound: bare primitives, empty floor "
          "(moves/s) | world (moves/s) | world / bound | peer " + (peer or "-") + " (moves/s) | speed-up | "
          "timeouts | contacts | worst end error |")
    print("| --- " * 13 + "|")
    ok = True
    for r in rows:
        peer_text = "-" if r["peer"] is None else f"{r['peer']:.1f}"
        speed_text = "-" if r["speedup"] is None else f"{r['speedup']:.2f}x"
        print(f"| {r['map']} ({r['size']}, {r['shelf_cells']} shelf cells) | {r['geoms']} | {r['build_ms']:.0f} | "
              f"{r['executed']} / {r['blocked']} | {r['steps_per_move']:.0f} | {r['bound']:.1f} | {r['world']:.1f} | "
              f"{r['share']:.2f} | {peer_text} | {speed_text} | {r['timeouts']} | {r['contacts']} in "
              f"{r['sim_time']:.0f} s | {r['worst_pos_cm']:.2f} cm, {r['worst_deg']:.2f} deg |")
        ok &= r["share"] >= TARGET_BOUND_SHARE and (r["speedup"] is None or r["speedup"] >= TARGET_SPEEDUP)
    print(f"targets (world >= {TARGET_BOUND_SHARE} x bound, >= {TARGET_SPEEDUP:g}x the peer):",
          "met" if ok else "NOT met")
    if args.dynamic_fleet is not None:
        fleet = bench_fleet(parse_dynamic(args.dynamic_fleet), args.fleet_agvs, args.fleet_steps, args.seed, config,
                            args.repeats)
        print(f"\n| fleet on warehouse-20x30 | without obstacles (sim s / CPU s) | with {fleet['dynamic']} | with / "
              "without | AGV-obstacle contacts |")
        print("| --- " * 5 + "|")
        print(f"| {fleet['agvs']} AGVs, {fleet['steps']}-step PIBT plan, {fleet['sim_seconds']:.0f} s simulated | "
              f"{fleet['without']:.1f} | {fleet['with']:.1f} | {fleet['ratio']:.2f} | {fleet['mover_contacts']} |")
        met = fleet["with"] >= TARGET_REAL_TIME
        print(f"target (>= {TARGET_REAL_TIME:g}x real time with them):", "met" if met else "NOT met")
        ok &= met
        rows.append({"fleet": fleet})
    if args.json is not None:
        atomic_write_text(args.json, json.dumps(rows, indent=1) + "\n")
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(run_script(main))
