"""End-to-end video frame rate of `agv render` (physics + frames + marks + overlay + H.264), overlay on against the
same video without it (the peer), in one run.

    python scripts/bench_video.py                       # paper-10, optimal planner, 320x240, chase / top / split
    python scripts/bench_video.py --map paper-30 --size 640x480

Frames per CPU second of the whole `render_episode` call, this process plus its ffmpeg encoder child (`os.times`),
so that other users of a shared machine do not count; frames per wall second beside it.  Best of `--repeats`.
Target: >= 30 frames/s at 320x240 with the overlay on.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

from agv_mujoco.maps import resolve
from agv_mujoco.rendering import render_episode

TARGET_FPS = 30.0


def rate(layout, camera: str, overlay: bool, width: int, height: int, repeats: int) -> tuple[float, float, int]:
    """Best frames per CPU second and per wall second over `repeats` videos, and the frames of one."""
    best_cpu = best_wall = 0.0
    frames = 0
    with tempfile.TemporaryDirectory() as tmp:
        for _ in range(repeats):
            before, wall = os.times(), time.perf_counter()
            video = render_episode("optimal", layout, Path(tmp) / "v.mp4", camera, 30.0, width=width, height=height,
                                   progress=False, overlay=overlay)
            after, wall = os.times(), time.perf_counter() - wall
            cpu = sum(after[:4]) - sum(before[:4])  # user + system, this process and its waited-for ffmpeg
            frames = video.frames
            best_cpu, best_wall = max(best_cpu, frames / cpu), max(best_wall, frames / wall)
    return best_cpu, best_wall, frames


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--map", default="paper-10")
    parser.add_argument("--size", default="320x240")
    parser.add_argument("--repeats", type=int, default=2)
    parser.add_argument("--camera", action="append", choices=("chase", "top", "split"),
                        help="camera, repeatable (default: all three)")
    args = parser.parse_args(argv)
    width, height = (int(v) for v in args.size.split("x"))
    layout = resolve(args.map).sample(None)
    print(f"bench_video ({args.map}, optimal planner, {args.size}, 30 fps of simulated time, frames per CPU "
          f"second (per wall second), best of {args.repeats})")
    print("| camera | frames | overlay + marks (frames/s) | marks, no overlay: peer (frames/s) | ratio |")
    print("| --- | --- | --- | --- | --- |")
    ok = True
    for camera in args.camera or ["chase", "top", "split"]:
        on, on_wall, frames = rate(layout, camera, True, width, height, args.repeats)
        off, off_wall, _ = rate(layout, camera, False, width, height, args.repeats)
        print(f"| {camera} | {frames} | {on:.0f} ({on_wall:.0f}) | {off:.0f} ({off_wall:.0f}) | {on / off:.2f} |",
              flush=True)
        ok &= on >= TARGET_FPS
    print(f"target (>= {TARGET_FPS:g} frames/s with the overlay):", "met" if ok else "NOT met")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
