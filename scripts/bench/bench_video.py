"""End-to-end video frame rate of `agv render` (physics + frames + marks + overlay + H.264), overlay on against the
same video without it (the peer), in paired rounds.

    python scripts/bench/bench_video.py                     # paper-10, optimal planner, 320x240, chase / top / split
    python scripts/bench/bench_video.py --map paper-30 --size 640x480
    python scripts/bench/bench_video.py --peer-ref 1affa30  # also the overlay video in main before the render speed-up

Frames per CPU second of the whole `render_episode` call, this process plus its ffmpeg encoder child, so that other
users of a shared machine do not count; frames per wall second beside it.  Each round renders every variant of a
camera once, in a rotated order (scripts/bench/paired.py).  With `--peer-ref`, the same overlay video is rendered
by that git revision in a process of its own (scripts/bench/revision_peer.py), in the same rounds: the speed-up
over the old code is measured, not recalled.
Target: >= 30 frames/s at 320x240 with the overlay on.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import paired
from revision_peer import RevisionWorker

from agv_mujoco.cli import run_script
from agv_mujoco.cli.common import CLIError, OneLineParser, load_map

TARGET_FPS = paired.Target(30.0)

# Runs with the peer revision's package first on sys.path and scripts/bench/ after it: this script's `video_sample`
# over the old renderer (which moved from the package root into `runs` after the peer).
PEER_VIDEO = """
from dataclasses import asdict
from paired import serve
from bench_video import video_sample
try:
    from agv_mujoco.runs.rendering import render_episode
except ImportError:
    from agv_mujoco.rendering import render_episode
serve(lambda request: asdict(video_sample(render_episode, *request)))
"""


def video_sample(render_episode, spec: str, camera: str, overlay: bool, width: int, height: int) -> paired.Sample:
    """One video of the optimal planner on map `spec`, timed: frames, CPU seconds with the encoder's, wall seconds.
    `render_episode` is passed in so that a peer revision can time its own renderer the same way."""
    with tempfile.TemporaryDirectory() as tmp:
        return paired.timed(lambda: render_episode("optimal", spec, Path(tmp) / "v.mp4", camera, 30.0, width=width,
                                                   height=height, progress=False, overlay=overlay).frames,
                            children=True)


def main(argv: list[str] | None = None) -> int:
    parser = OneLineParser(description=__doc__.split("\n")[0])
    parser.add_argument("--map", default="paper-10")
    parser.add_argument("--size", default="320x240")
    parser.add_argument("--camera", action="append", choices=("chase", "top", "split"),
                        help="camera, repeatable (default: all three)")
    parser.add_argument("--peer-ref", default="none",
                        help="git revision whose overlay video is timed too, e.g. 1affa30 (main before the render "
                             "speed-up); default: none")
    paired.add_arguments(parser, repeats=3)
    args = paired.parse_args(parser, argv)
    from agv_mujoco.runs.rendering import render_episode

    load_map(args.map)  # a bad map fails here, before any video
    started = paired.machine()
    width, height = (int(v) for v in args.size.split("x"))
    ref = None if args.peer_ref == "none" else args.peer_ref
    try:
        peer = RevisionWorker(ref, PEER_VIDEO) if ref else None
    except ValueError as error:
        raise CLIError(f"--peer-ref: {error}") from None
    here, figures = paired.versions(), []
    try:
        for camera in args.camera or ["chase", "top", "split"]:
            request = [args.map, camera, True, width, height]
            on = paired.Side(f"{camera}, overlay + marks", lambda r=request: video_sample(render_episode, *r), here)
            off = paired.Side(f"{camera}, marks, no overlay",
                              lambda r=request: video_sample(render_episode, *r[:2], False, *r[3:]), here)
            sides = [on, off]
            if peer is not None:
                sides.append(paired.Side(f"{camera}, overlay in {ref}", lambda r=request: paired.remote_sample(peer(r)),
                                         paired.versions(revision=ref)))
            samples = paired.rounds(sides, args.repeats)
            figures.append(paired.rate(samples, on, f"video {camera}: frames/s with the overlay", "frames/s",
                                       TARGET_FPS))
            figures.append(paired.ratio(samples, on, off, f"video {camera}: overlay / no overlay"))
            if peer is not None:
                figures.append(paired.ratio(samples, on, sides[2], f"video {camera}: overlay / {ref}"))
    finally:
        if peer is not None:
            peer.close()
    print(f"bench_video ({args.map}, optimal planner, {args.size}, 30 fps of simulated time)")
    return paired.report("bench_video", figures, args.json, started)


if __name__ == "__main__":
    raise SystemExit(run_script(main))
