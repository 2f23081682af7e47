"""End-to-end video frame rate of `agv render` (physics + frames + marks + overlay + H.264), overlay on against the
same video without it (the peer), in one run.

    python scripts/bench/bench_video.py                     # paper-10, optimal planner, 320x240, chase / top / split
    python scripts/bench/bench_video.py --map paper-30 --size 640x480
    python scripts/bench/bench_video.py --peer-ref 1affa30  # also the overlay video in main before the render speed-up

Frames per CPU second of the whole `render_episode` call, this process plus its ffmpeg encoder child (`os.times`),
so that other users of a shared machine do not count; frames per wall second beside it.  Best of `--repeats`.
With `--peer-ref`, the same overlay video is timed in that git revision (scripts/bench/revision_peer.py), in a
subprocess of the same run: the speed-up over the old code is measured, not recalled.
Target: >= 30 frames/s at 320x240 with the overlay on.
"""

from __future__ import annotations

import json
import os
import tempfile
import time
from pathlib import Path

from revision_peer import run_in_revision

from agv_mujoco.cli import run_script
from agv_mujoco.cli.common import OneLineParser, load_map, positive_int
from agv_mujoco.runs.rendering import render_episode

TARGET_FPS = 30.0

# Runs with the peer revision's package first on sys.path and scripts/bench/ after it: this script's `rate`, the old
# renderer.
PEER_RATE = """
import json, sys
from agv_mujoco.maps.specs import resolve
from bench_video import rate
spec, camera, width, height, repeats = json.loads(sys.stdin.read())
print(json.dumps(rate(resolve(spec).sample(None), camera, True, width, height, repeats)))
"""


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
    parser = OneLineParser(description=__doc__.split("\n")[0])
    parser.add_argument("--map", default="paper-10")
    parser.add_argument("--size", default="320x240")
    parser.add_argument("--repeats", type=positive_int, default=2)
    parser.add_argument("--camera", action="append", choices=("chase", "top", "split"),
                        help="camera, repeatable (default: all three)")
    parser.add_argument("--peer-ref", default="none",
                        help="git revision whose overlay video is timed too, e.g. 1affa30 (main before the render "
                             "speed-up); default: none")
    args = parser.parse_args(argv)
    peer = None if args.peer_ref == "none" else args.peer_ref
    width, height = (int(v) for v in args.size.split("x"))
    layout = load_map(args.map).sample(None)
    print(f"bench_video ({args.map}, optimal planner, {args.size}, 30 fps of simulated time, frames per CPU "
          f"second (per wall second), best of {args.repeats})")
    revision_columns = f" overlay in {peer} (frames/s) | speed-up |" if peer else ""
    print("| camera | frames | overlay + marks (frames/s) | marks, no overlay: peer (frames/s) | ratio |"
          + revision_columns)
    print("| --- " * (7 if peer else 5) + "|")
    ok = True
    for camera in args.camera or ["chase", "top", "split"]:
        on, on_wall, frames = rate(layout, camera, True, width, height, args.repeats)
        off, off_wall, _ = rate(layout, camera, False, width, height, args.repeats)
        row = f"| {camera} | {frames} | {on:.0f} ({on_wall:.0f}) | {off:.0f} ({off_wall:.0f}) | {on / off:.2f} |"
        if peer:
            out = run_in_revision(peer, PEER_RATE, json.dumps([args.map, camera, width, height, args.repeats]))
            old, old_wall, old_frames = json.loads(out) if out else (None, None, None)
            row += (f" {old:.0f} ({old_wall:.0f}), {old_frames} frames | {on / old:.2f}x |" if old else " - | - |")
        print(row, flush=True)
        ok &= on >= TARGET_FPS
    print(f"target (>= {TARGET_FPS:g} frames/s with the overlay):", "met" if ok else "NOT met")
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(run_script(main))
