"""`agv demo`: the whole product in one short run, on defaults.

It shows a map and its optimal path, trains B-PER DQN briefly on the fast grid (with the goal-offset state extension
and per-step epsilon decay, the settings that reach the paper's completion rates in docs/results/paper-maps.md; the
paper's plain 6-D state aliases and a greedy policy loops on it), evaluates the policy greedily and
stochastically with the paper's metrics, then lets the physical MuJoCo AGV drive it and writes the video and an MCAP
log of that drive.  Each step calls the same library functions as the dedicated commands (`agv map show`,
`agv train`, `agv eval`, `agv render --record`), which are printed so a user can go on from there.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from agv_mujoco.cli.common import (
    CLIError,
    add_cell_size_argument,
    add_progress_argument,
    add_seed_argument,
    check_output_dir,
    examples,
    load_map,
    positive_int,
    require_rendering,
    show_progress,
    sized_map,
    user_errors,
)
from agv_mujoco.maps.drawing import ascii_map
from agv_mujoco.maps.planning import shortest_path
from agv_mujoco.recording.cli_support import add_profile_argument

DEMO_SETTINGS = {"learner": {"eps_decay_unit": "step"}, "mdp": {"observation_extension": "offset"}}
"""What the demo's run sets over the bper preset (its printed command says it as --set)."""
VIDEO_MOVES_PER_OPTIMAL = 3
"""The demo video stops after this many times the optimal number of moves, so a looping policy cannot make it long."""


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser(
        "demo", help="train briefly, evaluate, and film the physical AGV (video + MCAP log)",
        description="The whole product in one short run: a map and its optimal path, brief B-PER DQN training, "
                    "evaluation with the paper's metrics, and the physical AGV filmed and logged driving the policy.",
        epilog=examples("agv demo", "agv demo --map paper-30 --episodes 300 --out runs/demo30",
                        "agv demo --episodes 20 --tasks 10 --camera top --no-progress"))
    parser.add_argument("--map", default="paper-10", help="a single map: shipped name or file")
    parser.add_argument("--episodes", type=positive_int, default=150, help="training episodes")
    parser.add_argument("--tasks", type=positive_int, default=100, help="evaluation tasks per mode")
    add_seed_argument(parser, "training, evaluation and the drive")
    parser.add_argument("--out", type=Path, default=Path("runs/demo"),
                        help="output folder: train/ (the run), demo.mp4, demo.mcap")
    parser.add_argument("--camera", choices=("chase", "top"), default="chase", help="chase camera or top view")
    parser.add_argument("--force", action="store_true", help="replace the demo run already in --out")
    add_profile_argument(parser)
    add_cell_size_argument(parser)
    add_progress_argument(parser)
    parser.set_defaults(func=demo)


@user_errors
def demo(args: argparse.Namespace) -> int:
    from agv_mujoco.agents import load_policy
    from agv_mujoco.core.typed_config import build_config
    from agv_mujoco.recording import open_recorder
    from agv_mujoco.runs.evaluation import evaluate, summary_lines
    from agv_mujoco.runs.training import TrainConfig, clear_run, holds_run, train

    args.map = sized_map(args)
    check_output_dir(args.out, "--out")
    if holds_run(args.out / "train") and not args.force:
        raise CLIError(f"--out {args.out} already holds a demo run; --force replaces it")
    require_rendering()  # the demo ends with a video: refuse now, not after training
    source = load_map(args.map, physical=True)  # the demo ends on the physical AGV
    if not source.fixed or len(source.layouts) != 1:
        raise ValueError(f"--map {args.map!r} must be a single map for the demo")
    layout = source.layouts[0]
    path = shortest_path(layout.obstacles, layout.start, layout.goal)
    optimal = len(path) - 1
    print(f"== 1. map {args.map} ({layout.rows}x{layout.cols}), optimal path {optimal} moves   [agv map show]")
    print(ascii_map(layout, path=path), end="")

    run_dir = args.out / "train"
    print(f"\n== 2. training B-PER DQN on the grid, {args.episodes} episodes   "
          f"[agv train --algo bper --map {args.map} --episodes {args.episodes} --seed {args.seed} --out {run_dir} "
          "--set learner.eps_decay_unit=step mdp.observation_extension=offset]")
    clear_run(run_dir)
    config = build_config(TrainConfig, {"algo": "bper", "map": args.map, "episodes": args.episodes, "seed": args.seed,
                                        "out": str(run_dir), **DEMO_SETTINGS}, "agv demo")
    result = train(config, progress=show_progress(args))
    print(f"completion rate (Eq. 13) {result.completion_rate:.3f} over {args.episodes} episodes, "
          f"{result.env_steps} env steps in {result.wall_s:.1f} s")

    policy = load_policy(result.policy_path)
    reports = {}
    for mode in ("greedy", "softmax"):
        print(f"\n== 3. evaluation, {mode}   [agv eval --policy {result.policy_path} --map {args.map} "
              f"--tasks {args.tasks} --mode {mode}]")
        reports[mode] = evaluate(policy, args.map, tasks=args.tasks, seed=args.seed, mode=mode)
        print("\n".join(summary_lines(reports[mode])))

    from agv_mujoco.runs.rendering import render_episode  # imports MuJoCo (headless EGL unless MUJOCO_GL is set)

    mode = max(("greedy", "softmax"), key=lambda m: reports[m]["success_rate"])  # greedy wins ties
    video_path, log_path = args.out / "demo.mp4", args.out / "demo.mcap"
    print(f"\n== 4. the physical AGV drives the policy ({mode}), filmed and logged   "
          f"[agv render --policy {result.policy_path} --map {args.map} --mode {mode} --record {log_path}"
          f"{' --profile ros2' if args.profile == 'ros2' else ''}]")
    recorder = open_recorder(log_path, command="agv demo", arguments={k: str(v) for k, v in vars(args).items()
                                                                       if k != "func" and not k.startswith("_")},
                             config={"map": args.map, "mode": mode, "policy": str(result.policy_path)},
                             seeds={"train": args.seed, "render": args.seed}, profile=args.profile)
    try:
        video = render_episode(policy, layout, video_path, args.camera, 30.0, [recorder], mode=mode, seed=args.seed,
                               width=320, height=240, max_steps=VIDEO_MOVES_PER_OPTIMAL * optimal,
                               progress=show_progress(args))
    finally:
        recorder.close()
    outcome = "reached the goal" if video.success else "did not reach the goal"
    print(f"the AGV {outcome} in {video.steps} moves (optimal {optimal}); {video.contacts} contacts, "
          f"{video.timeouts} controller timeouts, {video.sim_time:.1f} s simulated in {video.wall_time:.1f} s")
    print(f"\nvideo  {video.path} ({video.frames} frames)\nlog    {log_path}   (open in Foxglove, or: agv inspect "
          f"{log_path})\npolicy {result.policy_path}")
    return 0
