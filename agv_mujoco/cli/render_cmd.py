"""`agv render`: a video of the physical AGV driving a policy (or the optimal planner) on a map, headless."""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from agv_mujoco.cli.common import CLIError, user_errors
from agv_mujoco.maps import resolve
from agv_mujoco.recording.cli_support import add_record_argument, recording


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser("render", help="write an mp4 of the MuJoCo AGV driving a policy on a map")
    parser.add_argument("--policy", required=True,
                        help="a policy.pt from `agv train`, or 'optimal' for the shortest-path planner")
    parser.add_argument("--map", default="paper-10", help="map spec: shipped name, file or generator (default "
                                                          "paper-10); a generator draws one map with --seed")
    parser.add_argument("--out", type=Path, default=Path("run.mp4"), help="mp4 file to write (default run.mp4)")
    parser.add_argument("--camera", choices=("chase", "top"), default="chase")
    parser.add_argument("--fps", type=float, default=30.0, help="frames per simulated second (default 30)")
    parser.add_argument("--size", default="640x480", help="frame WIDTHxHEIGHT in pixels (default 640x480)")
    parser.add_argument("--mode", choices=("greedy", "softmax"), default="greedy",
                        help="how a trained policy acts (default greedy)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--max-steps", type=int, help="cap on moves (default: the MDP's cap for the map size)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    add_record_argument(parser)
    parser.set_defaults(func=render)


def _frame_size(text: str) -> tuple[int, int]:
    parts = text.lower().split("x")
    if len(parts) != 2 or not all(p.isdigit() and int(p) > 0 for p in parts):
        raise CLIError(f"--size must look like WIDTHxHEIGHT (e.g. 640x480), got {text!r}")
    width, height = int(parts[0]), int(parts[1])
    if width > 1920 or height > 1080:
        raise CLIError(f"--size {text} exceeds the 1920x1080 offscreen buffer")
    return width, height


@user_errors
def render(args: argparse.Namespace) -> int:
    width, height = _frame_size(args.size)
    layout = resolve(args.map).sample(np.random.default_rng(args.seed))
    if args.policy == "optimal":
        policy = "optimal"
    else:
        from agv_mujoco.agents import load_policy

        policy = load_policy(args.policy)
    from agv_mujoco.rendering import render_episode  # imports MuJoCo (headless EGL unless MUJOCO_GL is set)

    with recording(args, config={"policy": str(args.policy), "map": args.map}, seeds={"render": args.seed}) as obs:
        video = render_episode(policy, layout, args.out, args.camera, args.fps, obs, mode=args.mode, seed=args.seed,
                               width=width, height=height, max_steps=args.max_steps, progress=not args.no_progress)
    outcome = "reached the goal" if video.success else "did not reach the goal"
    print(f"wrote {video.path}: {video.frames} frames at {video.fps:g} fps, {width}x{height}, camera {args.camera}")
    print(f"{layout.name or args.map}: {outcome} in {video.steps} moves (optimal {video.optimal_length}), "
          f"{video.blocked} blocked, {video.contacts} contacts, {video.timeouts} timeouts, "
          f"{video.sim_time:.1f} s simulated in {video.wall_time:.1f} s")
    return 0
