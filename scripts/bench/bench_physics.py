"""Moves/s of the MuJoCo world against its true bound and against an older version of itself, in paired rounds.

    python scripts/bench/bench_physics.py                                  # paper-30 and a 50x50 warehouse
    python scripts/bench/bench_physics.py --map paper-10 --moves 500 --peer-ref none
    python scripts/bench/bench_physics.py --peer-ref 57ddd78 --repeats 9   # the peer: main before issue 14

For each map, a random walk of `--moves` actions (seed `--seed`) runs in the world; its moves/s count the moves that
drove (a blocked move runs no physics) and time the whole `MujocoWorld.move`, sensing included.

The **bound** is the bare AGV doing the same primitives on an empty floor of the same size: the same AGV, cell
size and physics settings, the walk's executed actions replayed from the same start through
`MujocoWorld.drive_to_neighbour` (turn + drive, no sensing, no bookkeeping). It is what the world would reach if
shelves, sensing and everything but driving the AGV were free; the world's share of it is its overhead.

The **peer** is the same walk in a git revision of this project (`--peer-ref`, default `57ddd78`: main before issue
14), exported to a temporary folder and run in a process of its own on the same core, on the same interpreter and
packages (scripts/bench/revision_peer.py): the speed-up is measured, not recalled.

Each round runs the world, the bound and the peer once, in a rotated order (scripts/bench/paired.py); the ratios are
taken within a round and reported as the median and quartiles over rounds, with a verdict only when the quartiles
agree.  Pinned to one core by default (the peer process inherits the pinning); rates are per CPU second of the
process that did the work, with wall seconds beside them.

With ``--dynamic-fleet people=8,forklifts=2`` a second table times a physical fleet (``--fleet-agvs`` AGVs executing
a PIBT plan of ``--fleet-steps`` steps on warehouse-20x30) with those people and forklifts against the same fleet and
plan without them, in the same kind of rounds: simulated seconds per CPU second (the real-time factor) of each, and
their ratio.

With `--instructions` the same walks (world and bound, no peer) are counted by callgrind instead of timed
(scripts/bench/instructions.py): deterministic, so a change of a per cent in the per-move code shows on a loaded
machine; use `--moves 60` (valgrind runs ~50x slower).
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np
import paired
from instructions import count, mark
from revision_peer import RevisionWorker

from agv_mujoco.cli import run_script
from agv_mujoco.cli.common import (
    CLIError,
    OneLineParser,
    add_physics_arguments,
    physics_overrides,
    positive_int,
    seed_value,
)
from agv_mujoco.maps.dynamic import DynamicConfig, parse_dynamic
from agv_mujoco.maps.layout import Layout
from agv_mujoco.maps.specs import resolve
from agv_mujoco.worlds.mujoco import MujocoWorld, PhysicsConfig
from agv_mujoco.worlds.mujoco.builder import build_spec

DEFAULT_PEER = "57ddd78"
PEER_NAMES = {DEFAULT_PEER: "the code before the physics speed-up"}
"""What a peer revision is, in the figures' names (docs name no commit)."""


def peer_name(ref: str) -> str:
    return PEER_NAMES.get(ref, f"revision {ref}")


TARGET_BOUND_SHARE = paired.Target(0.8)
TARGET_SPEEDUP = paired.Target(3.0)
TARGET_REAL_TIME = paired.Target(10.0)
"""The physical fleet among people and forklifts: at least ten simulated seconds per CPU second."""

# Runs in the peer's interpreter with the peer's package first on sys.path: only API both versions have (`Layout`
# moved from the package root into `maps` after the peer).
PEER_WALK = """
import time
import numpy as np
from paired import serve
try:
    from agv_mujoco.maps.layout import Layout
except ImportError:
    from agv_mujoco.layout import Layout
from agv_mujoco.worlds.mujoco import MujocoWorld
worlds = {}
def walk(request):
    text, cell_size, actions = request
    layout = Layout.from_text(text, cell_size)
    world = worlds.setdefault((text, cell_size), MujocoWorld())
    world.reset(layout, layout.start, np.random.default_rng(0))
    executed, cpu, wall = 0, 0.0, 0.0
    for action in actions:
        t, w = time.process_time(), time.perf_counter()
        result = world.move(action)
        dt, dw = time.process_time() - t, time.perf_counter() - w
        if not result.blocked:
            executed, cpu, wall = executed + 1, cpu + dt, wall + dw
    return {"work": executed, "cpu": cpu, "wall": wall}
serve(walk)
"""


def walk(world: MujocoWorld, layout: Layout, actions: list[int]) -> dict:
    """The world's random walk: the time of the executed moves and their physical figures."""
    world.reset(layout, layout.start, np.random.default_rng(0))
    executed, cpu, wall, steps, timeouts, worst_pos, worst_deg = [], 0.0, 0.0, 0, 0, 0.0, 0.0
    for action in actions:
        t, w = time.process_time(), time.perf_counter()
        result = world.move(action)
        dt, dw = time.process_time() - t, time.perf_counter() - w
        if result.blocked:
            continue
        executed.append(action)
        cpu, wall = cpu + dt, wall + dw
        steps += result.details["physics_steps"]
        timeouts += result.details["timeout"]
        worst_pos = max(worst_pos, result.details["pose_error"][0])
        worst_deg = max(worst_deg, result.details["pose_error"][1])
    return {"executed": executed, "sample": paired.Sample(len(executed), cpu, wall), "steps": steps,
            "timeouts": timeouts, "worst_pos": worst_pos, "worst_deg": worst_deg,
            "contacts": world.controller.touches, "sim_time": float(world.data.time)}


def bound(world: MujocoWorld, layout: Layout, executed: list[int]) -> paired.Sample:
    """The bare primitives of `executed` on `layout` from its start (the bound: on an empty floor of the map's size)."""
    world.reset(layout, layout.start, np.random.default_rng(0))
    t, w = time.process_time(), time.perf_counter()
    for action in executed:
        world.drive_to_neighbour(action)
    return paired.Sample(len(executed), time.process_time() - t, time.perf_counter() - w)


def bench_map(spec: str, moves: int, seed: int, config: PhysicsConfig, peer: RevisionWorker | None, ref: str,
              repeats: int) -> tuple[dict, list[paired.Figure]]:
    """One map: its detail row and its figures (world / bound, world / peer)."""
    layout = resolve(spec).sample(np.random.default_rng(seed))
    actions = [int(a) for a in np.random.default_rng(seed).integers(4, size=moves)]
    t = time.process_time()
    model = build_spec(layout, config.timestep).compile()
    build_ms = 1000 * (time.process_time() - t)
    world, bare = MujocoWorld(config), MujocoWorld(config)
    empty = Layout(np.zeros(layout.shape, dtype=bool), layout.start, layout.goal, layout.cell_size)
    first = walk(world, layout, actions)  # also the warm-up: compiles the world, fixes the bound's actions
    executed = first["executed"]
    here = paired.versions()
    sides = [paired.Side("world", lambda: walk(world, layout, actions)["sample"], here),
             paired.Side("bound", lambda: bound(bare, empty, executed), here)]
    if peer is not None:
        request = [layout.to_text(), layout.cell_size, actions]
        sides.append(paired.Side(f"peer: {peer_name(ref)}", lambda: paired.remote_sample(peer(request)),
                                 paired.versions(revision=ref)))
    samples = paired.rounds(sides, repeats)
    figures = [paired.ratio(samples, sides[0], sides[1], f"physics {spec}: world / bound", TARGET_BOUND_SHARE)]
    if peer is not None:
        figures.append(paired.ratio(samples, sides[0], sides[2], f"physics {spec}: world / {peer_name(ref)}",
                                    TARGET_SPEEDUP))
    rates = {side.name: paired.Spread.of([s[side.name].rate("cpu") for s in samples]).median for side in sides}
    row = {"map": spec, "size": f"{layout.rows}x{layout.cols}", "shelf_cells": int(layout.obstacles.sum()),
           "geoms": model.ngeom, "build_ms": build_ms, "executed": len(executed), "blocked": moves - len(executed),
           "rates": rates, "steps_per_move": first["steps"] / len(executed), "timeouts": first["timeouts"],
           "contacts": first["contacts"], "sim_time": first["sim_time"], "worst_pos_cm": 100 * first["worst_pos"],
           "worst_deg": first["worst_deg"]}
    return row, figures


def fleet_figures(dynamic: DynamicConfig, agvs: int, steps: int, seed: int, config: PhysicsConfig,
                  repeats: int) -> tuple[dict, list[paired.Figure]]:
    """Real-time factor of a physical fleet executing one grid plan, with and without `dynamic`, in paired rounds."""
    from agv_mujoco.fleet import make_planner, run_grid
    from agv_mujoco.fleet.physical_run import execute_plan

    layout = resolve("warehouse-20x30").sample(np.random.default_rng(seed))
    plan = run_grid(layout, agvs, make_planner("pibt"), steps, seed=seed, keep_log=True)
    reports: dict[str, dict] = {}

    def run(label: str, obstacles: DynamicConfig | None) -> paired.Sample:
        def execute() -> float:
            reports[label] = execute_plan(layout, plan, config, seed=seed, dynamic=obstacles)
            return reports[label]["sim_seconds"]

        return paired.timed(execute)

    here, among = paired.versions(), f"{dynamic.people} people and {dynamic.forklifts} forklifts"
    sides = [paired.Side("fleet without obstacles", lambda: run("without", None), here),
             paired.Side(f"fleet among {among}", lambda: run("with", dynamic), here)]
    samples = paired.rounds(sides, repeats)
    name = f"physics: {agvs} AGVs among {among}"
    figures = [paired.rate(samples, sides[1], f"{name}, simulated s per second", "× real time", TARGET_REAL_TIME),
               paired.ratio(samples, sides[1], sides[0], f"{name} / the same fleet without them")]
    return {"sim_seconds": reports["with"]["sim_seconds"], "mover_contacts": reports["with"]["agv_mover_contacts"]}, \
        figures


def instruction_child(specs: list[str], moves: int, seed: int, config: PhysicsConfig) -> None:
    """Under callgrind: per map, warm-ups, then the world's walk, the same primitives bare on the same map, and the
    bound, each marked."""
    for spec in specs:
        layout = resolve(spec).sample(np.random.default_rng(seed))
        actions = [int(a) for a in np.random.default_rng(seed).integers(4, size=moves)]
        world, primitives, bare = MujocoWorld(config), MujocoWorld(config), MujocoWorld(config)
        empty = Layout(np.zeros(layout.shape, dtype=bool), layout.start, layout.goal, layout.cell_size)
        executed = walk(world, layout, actions)["executed"]
        bound(primitives, layout, executed)
        bound(bare, empty, executed)
        mark()
        walk(world, layout, actions)
        mark()
        bound(primitives, layout, executed)
        mark()
        bound(bare, empty, executed)
        mark()


def instruction_table(specs: list[str], argv: list[str]) -> int:
    runs = count([__file__, "--instructions-child", *argv], 4 * len(specs) - 1)
    print("instructions of one walk (callgrind): the world's moves (sensing included), the same primitives bare on "
          "the same map (no sensing, no bookkeeping), and on an empty floor (the bound)")
    print("| map | world (M instructions) | primitives, same map (M) | bound (M) | bound / world | per-move code "
          "beyond the primitives | what the map's geometry adds to the primitives |")
    print("| --- | --- | --- | --- | --- | --- | --- |")
    for i, spec in enumerate(specs):
        world, same_map, bare = runs[4 * i:4 * i + 3]
        print(f"| {spec} | {world / 1e6:,.1f} | {same_map / 1e6:,.1f} | {bare / 1e6:,.1f} | {bare / world:.3f} | "
              f"{100 * (world - same_map) / world:.2f} % | {100 * (same_map - bare) / world:.2f} % |")
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = OneLineParser(description=__doc__.split("\n")[0])
    parser.add_argument("--map", action="append", help="map spec, repeatable (default: paper-30 and warehouse:50x50)")
    parser.add_argument("--moves", type=positive_int, default=300, help="random actions per map")
    parser.add_argument("--seed", type=seed_value, default=0, help="draws the map (for a generator) and the walk")
    parser.add_argument("--peer-ref", default=DEFAULT_PEER,
                        help="git revision timed on the same walk as the peer (default %(default)s, main before "
                             "issue 14); 'none' skips it")
    add_physics_arguments(parser, "physics.timestep=0.004 (this world's, not the peer's)")
    parser.add_argument("--all-cores", action="store_true", help="do not pin the process to one core")
    parser.add_argument("--dynamic-fleet", metavar="KEY=VALUE,...",
                        help="also time a physical fleet among these people and forklifts (e.g. people=8,forklifts=2)")
    parser.add_argument("--fleet-agvs", type=positive_int, default=16, help="AGVs of the --dynamic-fleet row")
    parser.add_argument("--fleet-steps", type=positive_int, default=60, help="plan steps of the --dynamic-fleet row")
    parser.add_argument("--instructions", action="store_true",
                        help="count the world's and the bound's instructions with callgrind instead of timing them")
    parser.add_argument("--instructions-child", action="store_true", help=argparse.SUPPRESS)
    paired.add_arguments(parser, repeats=5)
    args = paired.parse_args(parser, argv)
    dynamic = None if args.dynamic_fleet is None else parse_dynamic(args.dynamic_fleet)
    overrides, deprecated = physics_overrides(args)
    if deprecated is not None:
        print(f"bench_physics.py: {deprecated}", file=sys.stderr)
    config = PhysicsConfig(**overrides)
    specs = args.map or ["paper-30", "warehouse:50x50"]
    if args.instructions_child:
        instruction_child(specs, args.moves, args.seed, config)
        return 0
    if args.instructions:
        raw = sys.argv[1:] if argv is None else argv
        return instruction_table(specs, [a for a in raw if a != "--instructions"])
    started = paired.machine()
    if not args.all_cores and hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})  # the peer process inherits the pinning
    ref = args.peer_ref
    try:
        peer = None if ref == "none" else RevisionWorker(ref, PEER_WALK)
    except ValueError as error:
        raise CLIError(f"--peer-ref: {error}") from None
    rows, figures = [], []
    try:
        for spec in specs:
            row, found = bench_map(spec, args.moves, args.seed, config, peer, ref, args.repeats)
            rows.append(row)
            figures += found
    finally:
        if peer is not None:
            peer.close()
    print(f"bench_physics ({'all cores' if args.all_cores else 'one core'}, dt {config.timestep} s, control "
          f"{config.control_hz:g} Hz, {args.moves} random actions, seed {args.seed}; moves per CPU second, median "
          f"over {args.repeats} rounds)")
    print("| map | geoms | build (ms) | executed / blocked | steps per move | bound: bare primitives, empty floor "
          f"(moves/s) | world (moves/s) | peer {ref} (moves/s) | timeouts | contacts | worst end error |")
    print("| --- " * 11 + "|")
    for r in rows:
        peer_rate = r["rates"].get(f"peer: {peer_name(ref)}")
        print(f"| {r['map']} ({r['size']}, {r['shelf_cells']} shelf cells) | {r['geoms']} | {r['build_ms']:.0f} | "
              f"{r['executed']} / {r['blocked']} | {r['steps_per_move']:.0f} | {r['rates']['bound']:.1f} | "
              f"{r['rates']['world']:.1f} | {'-' if peer_rate is None else f'{peer_rate:.1f}'} | {r['timeouts']} | "
              f"{r['contacts']} in {r['sim_time']:.0f} s | {r['worst_pos_cm']:.2f} cm, {r['worst_deg']:.2f} deg |")
    if dynamic is not None:
        fleet, found = fleet_figures(dynamic, args.fleet_agvs, args.fleet_steps, args.seed, config, args.repeats)
        figures += found
        print(f"fleet on warehouse-20x30: {args.fleet_agvs} AGVs, a {args.fleet_steps}-step PIBT plan, "
              f"{fleet['sim_seconds']:.0f} s simulated, {fleet['mover_contacts']} AGV-obstacle contacts")
    return paired.report("bench_physics", figures, args.json, started)


if __name__ == "__main__":
    raise SystemExit(run_script(main))
