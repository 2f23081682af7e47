"""Physics speed of the MuJoCo world in one run: bare step rates, steps per move, the bound they imply, the moves/s
the world really reaches, build time and rendering frame rates. Pinned to one core by default; every rate is per
CPU second of this process, so that the other users of a shared machine do not skew one figure against another.

    python scripts/bench_physics.py                 # paper-30, 300 random moves, seed 0
    python scripts/bench_physics.py --map paper-10 --moves 500 --all-cores

"Bare" rates step the compiled world in C with the AGV turning in place (its usual four tyre and caster contacts):
once with every sensor on at every step, once in the world's own pattern (sensors on only at the last step of a
control period). The bound is the pattern rate divided by the steps a move needs; what the world reaches below
that is Python's share (the controller, sensing, bookkeeping).
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np

from agv_mujoco.maps import resolve
from agv_mujoco.rendering import FrameRenderer
from agv_mujoco.worlds.mujoco import MujocoWorld, PhysicsConfig
from agv_mujoco.worlds.mujoco.builder import build_spec

# isort: split
import mujoco  # after agv_mujoco.worlds.mujoco, which picks the headless GL backend


def best_rate(run, repeats: int = 3) -> float:
    """Best of `repeats` runs of `run() -> units done`, in units per CPU second of this process: on a shared
    machine other processes' load then does not count, so rates measured minutes apart stay comparable."""
    rates = []
    for _ in range(repeats):
        t = time.process_time()
        units = run()
        rates.append(units / (time.process_time() - t))
    return max(rates)


def bare_rates(world: MujocoWorld, steps: int) -> tuple[float, float, float]:
    """Steps/s of plain mj_step with every sensor, with none, and in the world's stepping pattern."""
    m, d, cfg = world.model, world.data, world.config
    d.ctrl[m.actuator("wheel_left").id], d.ctrl[m.actuator("wheel_right").id] = -2.0, 2.0  # turn in place
    mujoco.mj_step(m, d, 200)

    def plain() -> int:
        mujoco.mj_step(m, d, steps)
        return steps

    n = cfg.steps_per_tick
    fast = int(m.opt.disableflags) | int(mujoco.mjtDisableBit.mjDSBL_SENSOR)
    normal = int(m.opt.disableflags)

    def no_sensors() -> int:
        m.opt.disableflags = fast
        mujoco.mj_step(m, d, steps)
        m.opt.disableflags = normal
        return steps

    def pattern() -> int:
        for _ in range(steps // n):
            m.opt.disableflags = fast
            mujoco.mj_step(m, d, n - 1)
            m.opt.disableflags = normal
            mujoco.mj_step(m, d)
        return steps // n * n

    return best_rate(plain), best_rate(no_sensors), best_rate(pattern)


def walk(world: MujocoWorld, layout, moves: int, seed: int) -> dict:
    """A random walk; wall time and physics steps of the executed moves, blocked moves counted apart."""
    rng = np.random.default_rng(seed)
    world.reset(layout, layout.start, rng)
    executed = blocked = steps = timeouts = 0
    wall = 0.0
    worst_pos = worst_deg = 0.0
    for _ in range(moves):
        action = int(rng.integers(4))
        t = time.process_time()
        result = world.move(action)
        dt = time.process_time() - t
        if result.blocked:
            blocked += 1
            continue
        executed += 1
        wall += dt
        steps += result.details["physics_steps"]
        timeouts += result.details["timeout"]
        worst_pos = max(worst_pos, result.details["pose_error"][0])
        worst_deg = max(worst_deg, result.details["pose_error"][1])
    return {"executed": executed, "blocked": blocked, "steps": steps, "wall": wall, "timeouts": timeouts,
            "contacts": world.controller.touches, "worst_pos": worst_pos, "worst_deg": worst_deg,
            "sim_time": world.data.time}


def render_rates(world: MujocoWorld, frames: int) -> dict[str, float]:
    renderer = FrameRenderer(world.model, 320, 240)
    out = {}
    for camera in ("chase", "top"):
        renderer.render(world.data, camera)

        def run(camera=camera) -> int:
            for _ in range(frames):
                renderer.render(world.data, camera)
            return frames

        out[camera] = best_rate(run, repeats=2)
    renderer.close()
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--map", default="paper-30")
    parser.add_argument("--moves", type=int, default=300)
    parser.add_argument("--steps", type=int, default=20000, help="steps per bare-rate sample")
    parser.add_argument("--frames", type=int, default=60, help="frames per rendering sample")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--control-hz", type=float, default=PhysicsConfig.control_hz,
                        help="controller rate (default %(default)s Hz)")
    parser.add_argument("--all-cores", action="store_true", help="do not pin the process to one core")
    args = parser.parse_args(argv)
    if not args.all_cores and hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})
    layout = resolve(args.map).sample(np.random.default_rng(args.seed))
    config = PhysicsConfig(control_hz=args.control_hz)

    build_ms = 1000 / best_rate(lambda: (build_spec(layout, config.timestep).compile(), 1)[1], repeats=5)
    world = MujocoWorld(config)
    world.reset(layout, layout.start, np.random.default_rng(args.seed))
    plain, bare, pattern = bare_rates(world, args.steps)
    w = walk(world, layout, args.moves, args.seed)
    steps_per_move = w["steps"] / w["executed"]
    bound = pattern / steps_per_move
    reached = w["executed"] / w["wall"]
    physics_share = w["steps"] / pattern / w["wall"]
    fps = render_rates(world, args.frames)

    cores = "all cores" if args.all_cores else "one core"
    rows = [
        ("map", f"{args.map} ({layout.rows}x{layout.cols}, {int(layout.obstacles.sum())} shelf cells)"),
        ("build + compile", f"{build_ms:.1f} ms"),
        ("bare mj_step, every sensor every step", f"{plain:,.0f} steps/s"),
        ("bare mj_step, sensors off", f"{bare:,.0f} steps/s"),
        ("bare mj_step, world pattern", f"{pattern:,.0f} steps/s (sensors on 1 step in "
                                        f"{config.steps_per_tick})"),
        ("moves", f"{w['executed']} executed, {w['blocked']} blocked (no physics), {w['timeouts']} timeouts"),
        ("physics steps per executed move", f"{steps_per_move:.0f} ({steps_per_move * config.timestep:.2f} s "
                                            "simulated)"),
        ("bound: pattern rate / steps per move", f"{bound:.1f} moves/s"),
        ("world reaches", f"{reached:.1f} moves/s = {reached / bound:.2f} x bound "
                          f"(Python and other overhead {100 * (1 - physics_share):.0f} %)"),
        ("worst pose error at a move's end", f"{100 * w['worst_pos']:.2f} cm, {w['worst_deg']:.2f} deg"),
        ("contacts with shelves or walls", f"{w['contacts']} in {w['sim_time']:.0f} s simulated"),
        ("render 320x240 chase / top", f"{fps['chase']:.0f} / {fps['top']:.0f} frames/s"),
    ]
    width = max(len(k) for k, _ in rows)
    print(f"bench_physics ({cores}, rates per CPU second, MuJoCo {mujoco.__version__}, dt {config.timestep} s, control "
          f"{config.control_hz:g} Hz)")
    for key, value in rows:
        print(f"  {key:<{width}}  {value}")
    ok = reached >= 0.8 * bound and reached >= 40 and min(fps.values()) >= 30
    print("targets (>= 0.8 x bound, >= 40 moves/s, >= 30 frames/s):", "met" if ok else "NOT met")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
