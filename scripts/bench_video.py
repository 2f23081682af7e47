"""End-to-end video frame rate of `agv render` (physics + frames + marks + overlay + H.264), overlay on against the
same video without it (the peer), in one run.

    python scripts/bench_video.py                       # paper-10, optimal planner, 320x240, chase / top / split
    python scripts/bench_video.py --map paper-30 --size 640x480

Frames per wall-clock second of the whole `render_episode` call (what a user waits for; the H.264 encoder runs in
its own ffmpeg process, so CPU time of this one would leave it out), best of `--repeats`.  Target: >= 30 frames/s
at 320x240 with the overlay on.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

from agv_mujoco.maps import resolve
from agv_mujoco.rendering import render_episode

TARGET_FPS = 30.0


def rate(layout, camera: str, overlay: bool, width: int, height: int, repeats: int) -> tuple[float, int]:
    """Best frames/s over `repeats` videos, and the frames of one."""
    best, frames = 0.0, 0
    with tempfile.TemporaryDirectory() as tmp:
        for _ in range(repeats):
            t = time.perf_counter()
            video = render_episode("optimal", layout, Path(tmp) / "v.mp4", camera, 30.0, width=width, height=height,
                                   progress=False, overlay=overlay)
            best, frames = max(best, video.frames / (time.perf_counter() - t)), video.frames
    return best, frames


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--map", default="paper-10")
    parser.add_argument("--size", default="320x240")
    parser.add_argument("--repeats", type=int, default=2)
    args = parser.parse_args(argv)
    width, height = (int(v) for v in args.size.split("x"))
    layout = resolve(args.map).sample(None)
    print(f"bench_video ({args.map}, optimal planner, {args.size}, 30 fps of simulated time, frames per wall "
          f"second, best of {args.repeats})")
    print("| camera | frames | overlay + marks (frames/s) | marks, no overlay: peer (frames/s) | ratio |")
    print("| --- | --- | --- | --- | --- |")
    ok = True
    for camera in ("chase", "top", "split"):
        on, frames = rate(layout, camera, True, width, height, args.repeats)
        off, _ = rate(layout, camera, False, width, height, args.repeats)
        print(f"| {camera} | {frames} | {on:.0f} | {off:.0f} | {on / off:.2f} |", flush=True)
        ok &= on >= TARGET_FPS
    print(f"target (>= {TARGET_FPS:g} frames/s with the overlay):", "met" if ok else "NOT met")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
