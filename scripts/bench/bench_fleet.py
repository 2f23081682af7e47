"""Fleet speed: the vectorised grid fleet against POGEMA on the same map, agent count and random moves, in paired
rounds.

    python scripts/bench/bench_fleet.py [--agvs 64,256] [--steps 1000] [--pogema-python .venv-pogema/bin/python]

Both sides start from the same cells with the same first goals, take uniformly random actions (wait or one of four
moves) and compute every agent's observation each step (ours: Eq. 2 with the neighbour values; POGEMA's: its
default 11x11 local window); tasks are lifelong on both (POGEMA's ``on_target="restart"``).  The figure is env
steps per second (one step = every agent acts once), ours over POGEMA's within a round (target >= 1x).

POGEMA 1.4 pins gymnasium 0.28 and numpy 1.x, which this project cannot use (it needs gymnasium >= 1.0), so POGEMA
runs in its own virtual environment, as a process of its own that this script starts once and asks for one timed
run per round (scripts/bench/paired.py `Worker`):

    python3 -m venv .venv-pogema && .venv-pogema/bin/pip install pogema==1.4.0

A second table times the planners themselves: PIBT and prioritised planning for 200 AGVs on a generated 60x60
warehouse (the target is PIBT <= 10 ms per step, the planner's own time), prioritised planning being the peer in the
same rounds.
"""

from __future__ import annotations

import sys
import time
from dataclasses import asdict
from pathlib import Path

import paired

ROOT = Path(__file__).resolve().parents[2]
GOALS_PER_AGENT = 32
"""More goals per agent than random moves finish in a run of this script."""
TARGET_RATIO = paired.Target(1.0)
TARGET_PIBT_MS = paired.Target(10.0, at_least=False)
POGEMA_PACKAGES = ("pogema", "gymnasium", "numpy", "pydantic")


def pogema_steps(spec: dict) -> dict:
    """Runs under the POGEMA interpreter (imports nothing from this project): one timed run of `spec`."""
    import numpy as np
    from pogema import GridConfig, pogema_v0

    config = GridConfig(map=spec["map"], num_agents=len(spec["starts"]), agents_xy=spec["starts"],
                        targets_xy=spec["targets"], on_target="restart", max_episode_steps=spec["steps"] + 1,
                        obs_radius=5, seed=spec["seed"], collision_system="priority")
    env = pogema_v0(grid_config=config)
    env.reset(seed=spec["seed"])
    actions = np.random.default_rng(spec["seed"]).integers(5, size=(spec["steps"], len(spec["starts"]))).tolist()

    def run() -> int:
        for step in actions:
            env.step(step)
        return len(actions)

    return asdict(paired.timed(run))


def ours(layout, n: int, steps: int, seed: int) -> paired.Sample:
    import numpy as np

    from agv_mujoco.fleet import FleetGrid

    fleet = FleetGrid(layout, n, tasks="uniform", seed=seed)
    actions = np.random.default_rng(seed).integers(5, size=(steps, n))

    def run() -> int:
        for step in actions:
            fleet.step(step)
            fleet.observations()
        return steps

    return paired.timed(run)


def pogema_spec(layout, n: int, steps: int, seed: int) -> dict:
    """The same task for POGEMA: our starts and each agent's first `GOALS_PER_AGENT` goals, the same seed."""
    from agv_mujoco.fleet import TaskStreams

    streams = TaskStreams(layout, n, kind="uniform", seed=seed)
    cols = layout.cols
    # POGEMA's lifelong mode takes each agent's goal sequence up front: hand it the first goals of ours.
    goals = [[list(divmod(int(streams.goals[i]), cols))] + [list(divmod(streams.advance(i), cols))
                                                           for _ in range(GOALS_PER_AGENT - 1)] for i in range(n)]
    return {"map": "\n".join("".join("#" if v else "." for v in row) for row in layout.obstacles),
            "starts": [list(divmod(int(c), cols)) for c in streams.starts], "targets": goals, "steps": steps,
            "seed": seed}


class TimedPlanner:
    """A planner whose `plan` calls are timed on both clocks; everything else is the planner's own."""

    def __init__(self, planner) -> None:
        self._planner, self.cpu, self.wall = planner, 0.0, 0.0

    def __getattr__(self, name: str):
        return getattr(self._planner, name)

    def plan(self, fleet):
        cpu, wall = time.process_time(), time.perf_counter()
        actions = self._planner.plan(fleet)
        self.cpu, self.wall = self.cpu + time.process_time() - cpu, self.wall + time.perf_counter() - wall
        return actions


def planner_sample(layout, name: str, steps: int) -> paired.Sample:
    """The planner's own time over a run of `steps` steps for 200 AGVs."""
    from agv_mujoco.fleet import make_planner, run_grid

    planner = TimedPlanner(make_planner(name))
    run_grid(layout, 200, planner, steps, seed=0)
    return paired.Sample(steps, planner.cpu, planner.wall)


def planner_figures(steps: int, repeats: int) -> list[paired.Figure]:
    from agv_mujoco.maps.generators import warehouse_layout

    layout = warehouse_layout(60, 60, seed=0)
    here = paired.versions()
    sides = [paired.Side(name, lambda n=name: planner_sample(layout, n, steps), here)
             for name in ("pibt", "prioritised")]
    samples = paired.rounds(sides, repeats)
    return [paired.rate(samples, sides[0], "fleet: PIBT plans 200 AGVs (60x60 warehouse)", "ms/step",
                        TARGET_PIBT_MS, scale=1000, inverse=True),
            paired.ratio(samples, sides[0], sides[1], "fleet: PIBT planning speed / prioritised planning's")]


def main(argv: list[str] | None = None) -> int:
    import numpy as np

    from agv_mujoco.cli.common import (
        CLIError,
        OneLineParser,
        load_map,
        non_negative_int,
        positive_int,
        positive_ints,
        seed_value,
    )

    parser = OneLineParser(description=__doc__.splitlines()[0])
    parser.add_argument("--map", default="warehouse:60x60", help="map spec, one layout drawn with the seed")
    parser.add_argument("--agvs", type=positive_ints, default="64,256", help="fleet sizes, comma-separated")
    parser.add_argument("--steps", type=positive_int, default=1000)
    parser.add_argument("--seed", type=seed_value, default=0)
    parser.add_argument("--pogema-python", default=str(ROOT / ".venv-pogema" / "bin" / "python"))
    parser.add_argument("--planner-steps", type=non_negative_int, default=100,
                        help="steps of the planner table (0: skip it)")
    paired.add_arguments(parser, repeats=5)
    args = paired.parse_args(parser, argv)
    if not Path(args.pogema_python).exists():
        raise CLIError(f"--pogema-python: no POGEMA interpreter at {args.pogema_python}: python3 -m venv "
                       ".venv-pogema && .venv-pogema/bin/pip install pogema==1.4.0")
    started = paired.machine()
    layout = load_map(args.map).sample(np.random.default_rng(args.seed))
    here, theirs = paired.versions(), paired.foreign_versions(args.pogema_python, POGEMA_PACKAGES)
    figures = []
    with paired.Worker([args.pogema_python, __file__, "--pogema-worker"]) as pogema:
        for n in args.agvs:
            spec = pogema_spec(layout, n, args.steps, args.seed)
            mine = paired.Side("ours", lambda n=n: ours(layout, n, args.steps, args.seed), here)
            peer = paired.Side("POGEMA", lambda s=spec: paired.remote_sample(pogema(s)), theirs)
            samples = paired.rounds([mine, peer], args.repeats)
            figures.append(paired.ratio(samples, mine, peer, f"fleet: {n} AGVs, random moves, steps/s / POGEMA's",
                                        TARGET_RATIO))
    if args.planner_steps > 0:
        figures += planner_figures(args.planner_steps, args.repeats)
    print(f"bench_fleet: random moves on {args.map} ({layout.rows}x{layout.cols}), {args.steps} steps, seed "
          f"{args.seed}; planners: {args.planner_steps} steps")
    return paired.report("bench_fleet", figures, args.json, started)


if __name__ == "__main__":
    if "--pogema-worker" in sys.argv:  # under POGEMA's interpreter, where this project is not installed
        paired.serve(pogema_steps)
    else:
        from agv_mujoco.cli import run_script

        raise SystemExit(run_script(main))
