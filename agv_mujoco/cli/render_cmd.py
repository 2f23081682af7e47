"""`agv render`: a video of the physical AGV driving a policy (or the optimal planner) on a map, headless."""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from agv_mujoco.cli.common import (
    CLIError,
    add_cell_size_argument,
    add_dynamic_argument,
    add_progress_argument,
    add_seed_argument,
    check_paths,
    check_policy_fits,
    examples,
    load_map,
    load_policy_file,
    map_file,
    positive_float,
    positive_int,
    require_rendering,
    show_progress,
    sized_map,
    user_errors,
)
from agv_mujoco.maps.specs import LayoutSource
from agv_mujoco.recording.cli_support import add_record_argument, check_profile, recording

MAX_FRAME = (1920, 1080)
"""The offscreen framebuffer of the warehouse model (width, height in pixels)."""


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser(
        "render", help="write an mp4 of the MuJoCo AGV driving a policy on a map",
        description="Drive episodes on the physical MuJoCo AGV and film them headless (H.264 mp4): trail, planned "
                    "path, start and goal, heading arrow, rangefinder rays, and a text panel with the step, action, "
                    "sensed values, reward and successes so far.",
        epilog=examples("agv render --policy optimal --map paper-10 --out optimal.mp4",
                        "agv render --policy runs/p10/policy.pt --max-steps 60 --record drive.mcap",
                        "agv render --policy policies/bper-paper10.pt --task random --loop-memory --episodes 5 "
                        "--camera split --out five.mp4"))
    parser.add_argument("--policy", required=True,
                        help="a policy.pt from `agv train`, or 'optimal' for the shortest-path planner")
    parser.add_argument("--map", default="paper-10",
                        help="map spec: shipped name, file or generator; a generator draws one map with --seed")
    parser.add_argument("--out", type=Path, default=Path("run.mp4"), metavar="FILE.mp4", help="mp4 file to write")
    parser.add_argument("--camera", choices=("chase", "top", "split"), default="chase",
                        help="chase camera (from above, never hidden by a rack), top view, or split: both side by side")
    parser.add_argument("--episodes", type=positive_int, default=1, help="episodes filmed one after another")
    parser.add_argument("--task", choices=("fixed", "random"), default="fixed",
                        help="fixed: the map's start and goal; random: each episode draws both among free cells")
    parser.add_argument("--loop-memory", action="store_true",
                        help="greedy mode: in a cell seen before, take the least-tried action (ties by Q); uses the "
                             "AGV's own cell (its localisation), which the observation lacks")
    parser.add_argument("--no-overlay", action="store_true", help="no text panel (the marks stay)")
    parser.add_argument("--fps", type=positive_float, default=30.0, help="video frames per simulated second")
    parser.add_argument("--size", default="640x480", help="frame WIDTHxHEIGHT in pixels, at most 1920x1080")
    parser.add_argument("--mode", choices=("greedy", "softmax"), default="greedy", help="how a trained policy acts")
    add_seed_argument(parser, "the map generator, the start heading and softmax acting")
    parser.add_argument("--max-steps", type=positive_int,
                        help="cap on moves (default: the MDP's cap for the map size)")
    add_cell_size_argument(parser)
    add_dynamic_argument(parser)
    add_progress_argument(parser)
    add_record_argument(parser)
    parser.set_defaults(func=render)


def _frame_size(text: str) -> tuple[int, int]:
    parts = text.lower().split("x")
    if len(parts) != 2 or not all(p.isdigit() and int(p) > 0 for p in parts):
        raise CLIError(f"--size must look like WIDTHxHEIGHT (e.g. 640x480), got {text!r}")
    width, height = int(parts[0]), int(parts[1])
    if width > MAX_FRAME[0] or height > MAX_FRAME[1]:
        raise CLIError(f"--size {text} exceeds the {MAX_FRAME[0]}x{MAX_FRAME[1]} offscreen buffer")
    return width, height


@user_errors
def render(args: argparse.Namespace) -> int:
    width, height = _frame_size(args.size)
    args.map = sized_map(args)
    policy_file = None if args.policy == "optimal" else Path(args.policy)
    check_paths(inputs={"--policy": policy_file, "--map": map_file(args.map)},
                outputs={"--out": args.out, "--record": args.record})
    check_profile(args)
    if args.loop_memory and (args.policy == "optimal" or args.mode != "greedy"):
        raise CLIError("--loop-memory is an option of a trained policy acting greedily; drop it or use --mode greedy")
    if args.out.suffix.lower() != ".mp4":
        raise CLIError(f"--out {args.out}: the video is an H.264 mp4, give a name ending in .mp4")
    source = load_map(args.map, physical=True)
    layout = source.sample(np.random.default_rng(args.seed))
    drawn = layout if source.dynamic is None else LayoutSource(layout.name or "map", (layout,), dynamic=source.dynamic)
    policy = "optimal" if policy_file is None else load_policy_file(policy_file)
    if policy_file is not None:
        check_policy_fits(policy, args.map, policy_file)
    require_rendering()
    from agv_mujoco.runs.rendering import render_episode  # imports MuJoCo (headless EGL unless MUJOCO_GL is set)

    with recording(args, config={"policy": str(args.policy), "map": args.map}, seeds={"render": args.seed}) as obs:
        video = render_episode(policy, drawn, args.out, args.camera, args.fps, obs, mode=args.mode, seed=args.seed,
                               width=width, height=height, max_steps=args.max_steps, progress=show_progress(args),
                               overlay=not args.no_overlay, episodes=args.episodes, task=args.task,
                               loop_memory=args.loop_memory)
    print(f"wrote {video.path}: {video.frames} frames at {video.fps:g} fps, {width}x{height}, camera {args.camera}")
    if video.episodes == 1:
        outcome = "reached the goal" if video.success else "did not reach the goal"
        print(f"{layout.name or args.map}: {outcome} in {video.steps} moves (optimal {video.optimal_length}), "
              f"{video.blocked} blocked, {video.contacts} contacts, {video.timeouts} timeouts, "
              f"{video.sim_time:.1f} s simulated in {video.wall_time:.1f} s")
    else:
        print(f"{layout.name or args.map}: {video.successes}/{video.episodes} episodes reached the goal in "
              f"{video.steps} moves, {video.blocked} blocked, {video.contacts} contacts, {video.timeouts} timeouts, "
              f"{video.sim_time:.1f} s simulated in {video.wall_time:.1f} s")
    return 0
