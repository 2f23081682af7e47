"""Fleet speed: the vectorised grid fleet against POGEMA on the same map, agent count and random moves.

    python scripts/bench/bench_fleet.py [--agvs 64,256] [--steps 1000] [--pogema-python .venv-pogema/bin/python]

Both sides start from the same cells with the same first goals, take uniformly random actions (wait or one of four
moves) and compute every agent's observation each step (ours: Eq. 2 with the neighbour values; POGEMA's: its
default 11x11 local window); tasks are lifelong on both (POGEMA's ``on_target="restart"``).  The figure is env
steps per second (one step = every agent acts once), and the ratio ours / POGEMA.

POGEMA 1.4 pins gymnasium 0.28 and numpy 1.x, which this project cannot use (it needs gymnasium >= 1.0), so POGEMA
runs in its own virtual environment as a subprocess of this script:

    python3 -m venv .venv-pogema && .venv-pogema/bin/pip install pogema==1.4.0

A second table times the planners themselves: PIBT and prioritised planning for 200 AGVs on a generated 60x60
warehouse (the target is PIBT <= 10 ms per step), prioritised planning being the peer in the same run.
"""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

from agv_mujoco.cli import run_script
from agv_mujoco.cli.common import OneLineParser, load_map, non_negative_int, positive_int, positive_ints, seed_value

ROOT = Path(__file__).resolve().parents[2]
GOALS_PER_AGENT = 32
"""More goals per agent than random moves finish in a run of this script."""


def pogema_worker(spec: dict) -> dict:
    """Runs under the POGEMA interpreter: imports nothing from this project."""
    from pogema import GridConfig, pogema_v0

    config = GridConfig(map=spec["map"], num_agents=len(spec["starts"]), agents_xy=spec["starts"],
                        targets_xy=spec["targets"], on_target="restart", max_episode_steps=spec["steps"] + 1,
                        obs_radius=5, seed=spec["seed"], collision_system="priority")
    env = pogema_v0(grid_config=config)
    env.reset(seed=spec["seed"])
    import numpy as np

    rng = np.random.default_rng(spec["seed"])
    actions = rng.integers(5, size=(spec["steps"], len(spec["starts"]))).tolist()
    began = time.perf_counter()
    for step in actions:
        env.step(step)
    elapsed = time.perf_counter() - began
    return {"steps_per_s": spec["steps"] / elapsed, "version": __import__("pogema").__version__}


def ours(layout, n: int, steps: int, seed: int) -> float:
    import numpy as np

    from agv_mujoco.fleet import FleetGrid

    fleet = FleetGrid(layout, n, tasks="uniform", seed=seed)
    actions = np.random.default_rng(seed).integers(5, size=(steps, n))
    began = time.perf_counter()
    for step in actions:
        fleet.step(step)
        fleet.observations()
    return steps / (time.perf_counter() - began)


def pogema_rate(python: str, layout, n: int, steps: int, seed: int) -> dict:
    from agv_mujoco.fleet import TaskStreams

    streams = TaskStreams(layout, n, kind="uniform", seed=seed)
    cols = layout.cols
    # POGEMA's lifelong mode takes each agent's goal sequence up front: hand it the first goals of ours.
    goals = [[list(divmod(int(streams.goals[i]), cols))] + [list(divmod(streams.advance(i), cols))
                                                           for _ in range(GOALS_PER_AGENT - 1)] for i in range(n)]
    spec = {
        "map": "\n".join("".join("#" if v else "." for v in row) for row in layout.obstacles),
        "starts": [list(divmod(int(c), cols)) for c in streams.starts],
        "targets": goals,
        "steps": steps, "seed": seed,
    }
    out = subprocess.run([python, __file__, "--pogema-worker"], input=json.dumps(spec), capture_output=True,
                         text=True, check=False)
    if out.returncode != 0:
        raise SystemExit(f"POGEMA worker failed:\n{out.stderr.strip()}")
    return json.loads(out.stdout.strip().splitlines()[-1])


def planner_table(steps: int) -> None:
    from agv_mujoco.fleet import make_planner, run_grid
    from agv_mujoco.maps.generators import warehouse_layout

    layout = warehouse_layout(60, 60, seed=0)
    print(f"\nplanner time, 200 AGVs on warehouse:60x60 (generated, seed 0), {steps} steps")
    print("| planner | ms / step | tasks / 100 steps | collisions |")
    print("| --- | --- | --- | --- |")
    times = {}
    for name in ("pibt", "prioritised"):
        report = run_grid(layout, 200, make_planner(name), steps, seed=0).report
        times[name] = report["planner_ms_per_step"]
        print(f"| {name} | {times[name]:.2f} | {report['throughput_per_100_steps']:.1f} | "
              f"{report['collisions']['total']} |", flush=True)
    print(f"PIBT / prioritised time: {times['pibt'] / times['prioritised']:.3f}; target PIBT <= 10 ms: "
          f"{'met' if times['pibt'] <= 10 else 'not met'}")


def main() -> None:
    if "--pogema-worker" in sys.argv:
        print(json.dumps(pogema_worker(json.loads(sys.stdin.read()))))
        return
    parser = OneLineParser(description=__doc__.splitlines()[0])
    parser.add_argument("--map", default="warehouse:60x60", help="map spec, one layout drawn with the seed")
    parser.add_argument("--agvs", type=positive_ints, default="64,256", help="fleet sizes, comma-separated")
    parser.add_argument("--steps", type=positive_int, default=1000)
    parser.add_argument("--seed", type=seed_value, default=0)
    parser.add_argument("--pogema-python", default=str(ROOT / ".venv-pogema" / "bin" / "python"))
    parser.add_argument("--planner-steps", type=non_negative_int, default=100,
                        help="steps of the planner table (0: skip it)")
    args = parser.parse_args()
    import numpy as np


    layout = load_map(args.map).sample(np.random.default_rng(args.seed))
    print(f"random moves on {args.map} ({layout.rows}x{layout.cols}), {args.steps} steps, seed {args.seed}")
    print("| AGVs | ours (steps/s) | POGEMA (steps/s) | ours / POGEMA |")
    print("| --- | --- | --- | --- |")
    for n in args.agvs:
        mine = ours(layout, n, args.steps, args.seed)
        theirs = pogema_rate(args.pogema_python, layout, n, args.steps, args.seed)
        print(f"| {n} | {mine:.0f} | {theirs['steps_per_s']:.0f} (pogema {theirs['version']}) | "
              f"{mine / theirs['steps_per_s']:.2f} |", flush=True)
    if args.planner_steps > 0:
        planner_table(args.planner_steps)


if __name__ == "__main__":
    raise SystemExit(run_script(main))
