"""Cost of MCAP recording and of the live view, in paired rounds: a physical evaluation and a grid training, each
without an observer, recorded to MCAP (the Foxglove profile, and the ROS 2 profile), streamed live with no client
connected, and both; and the recorder's own write rate.

Every figure is a ratio against its peer in the same round (the same work without the recorder, or without the live
server), measured as follows (scripts/bench/paired.py):

* timings are CPU seconds of this process (`time.process_time`), which other processes on a shared machine disturb
  far less than wall time, and which include every thread the writer or the server could use; the recorder is
  built inside the timed span (opening the file, starting the server); wall seconds beside them;
* every variant runs once untimed first (imports, caches, MuJoCo's first compile);
* each round then runs all five variants, in an order rotated from round to round (no variant always runs right
  after another), each after a `gc.collect()` so that no run pays for garbage an earlier one left behind;
* an overhead is the median over rounds of variant / peer - 1 within each round, so that a change of the machine's
  load between rounds cancels out; the quartiles of those ratios are printed beside it, as the figure's noise, and
  the verdict reads them.

* physical evaluation: the shortest-path policy on the MuJoCo AGV, random tasks on paper-10 (the recorder samples
  the AGV at 10 Hz of simulated time and attaches the MJCF);
* grid training: B-PER DQN (`agv_mujoco.runs.training.train`) on paper-10, the recorder as a training observer;
* live: the same runs with a Foxglove WebSocket server on a free loopback port that no client connects to;
* ros2: the same runs recorded in the ROS 2 profile (``--profile ros2``), against the same run without a recorder;
* write rate: grid steps fed straight to `McapRecorder.on_step` (4 messages each), messages per CPU second.

    python scripts/bench/bench_mcap.py [--physical-episodes 8] [--train-episodes 15] [--repeats 9]
        [--physical-repeats 25] [--physical-only]
"""

from __future__ import annotations

import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import paired

from agv_mujoco.cli import run_script
from agv_mujoco.cli.common import OneLineParser, positive_int
from agv_mujoco.envs.agv_env import AGVEnv
from agv_mujoco.envs.observers import EpisodeSummary, RunObserver, StepEvent
from agv_mujoco.maps.planning import ACTION_DELTAS, shortest_path
from agv_mujoco.recording import McapRecorder, open_recorder
from agv_mujoco.recording.inspection import tally
from agv_mujoco.recording.live import Address

LIMITS = {"physical evaluation": paired.Target(10.0, at_least=False),
          "grid training": paired.Target(15.0, at_least=False)}
"""Recording's overhead (per cent) on each kind of run."""
LIVE_LIMIT = paired.Target(5.0, at_least=False)
"""Live streaming with nobody connected, against the same run without it (live alone vs off, record+live vs record)."""
MIN_RATE = paired.Target(50_000)

VARIANTS = ("off", "record", "live", "record+live", "ros2")


def shortest_path_episodes(observers: list[RunObserver], episodes: int) -> None:
    env = AGVEnv("paper-10", world="mujoco", task="random")
    env.reset(seed=0)
    for episode in range(episodes):
        obs, info = env.reset()
        for o in observers:
            o.on_episode_start(episode, env)
        path = shortest_path(env.layout.obstacles, env.layout.start, env.layout.goal)
        total, done = 0.0, False
        for here, there in zip(path, path[1:], strict=False):
            action = ACTION_DELTAS.index((there[0] - here[0], there[1] - here[1]))
            next_obs, reward, terminated, truncated, info = env.step(action)
            total += reward
            event = StepEvent(episode, info["step"], obs, action, reward, info["reward_terms"], terminated,
                              truncated, next_obs, info)
            for o in observers:
                o.on_step(event)
            obs, done = next_obs, terminated or truncated
            if done:
                break
        for o in observers:
            o.on_episode_end(EpisodeSummary(episode, total, info["step"], info["success"], info["optimal_length"],
                                            info["collisions"]))
    for o in observers:
        o.close()
    env.close()


def grid_training(observers: list[RunObserver], episodes: int, out: Path) -> None:
    from agv_mujoco.runs.training import TrainConfig, train

    train(TrainConfig(episodes=episodes, out=str(out), checkpoint_every=episodes), observers, progress=False,
          tensorboard=False)


def ros2_log_path(log: Path) -> Path:
    """Where the ``ros2`` variant of a run asked to record to `log` writes: beside the Foxglove profile's log."""
    return log.with_name(f"{log.stem}-ros2.mcap")


def observers_for(variant: str, log: Path) -> list[RunObserver]:
    if variant == "off":
        return []
    if variant == "ros2":
        return [open_recorder(ros2_log_path(log), command="bench_mcap", profile="ros2")]
    live = Address("127.0.0.1", 0) if "live" in variant else None  # port 0: any free port, nobody connects
    return [open_recorder(log if "record" in variant else None, command="bench_mcap", live=live)]


PEERS = {"record": "off", "live": "off", "record+live": "record", "ros2": "off"}
"""What each variant is compared with: the same run without what the variant adds."""


def variant_sides(run: Callable[[list[RunObserver]], None], log: Path) -> list[paired.Side]:
    """The five variants of one kind of run, each timed with its recorder built inside the timed span (one run is
    the unit of work)."""
    def once(variant: str) -> int:
        run(observers_for(variant, log))
        return 1

    here = paired.versions("mcap", "foxglove-sdk")
    return [paired.Side(variant, lambda v=variant: paired.timed(lambda: once(v)), here) for variant in VARIANTS]


def write_rate(log: Path, steps: int) -> paired.Sample:
    """Messages written per second by `McapRecorder.on_step` alone (the steps are taken before the timing)."""
    env = AGVEnv("paper-10")
    obs, info = env.reset(seed=0)
    rng = np.random.default_rng(0)
    events = []
    for _ in range(steps):
        action = int(rng.integers(4))
        next_obs, reward, terminated, truncated, info = env.step(action)
        events.append(StepEvent(0, info["step"], obs, action, reward, info["reward_terms"], terminated, truncated,
                                next_obs, info, rng.normal(size=4), 0.1, 1.0))
        obs = next_obs
    recorder = McapRecorder(log)
    recorder.on_episode_start(0, env)
    cpu, wall = time.process_time(), time.perf_counter()
    for event in events:
        recorder.on_step(event)
    recorder.close()
    cpu, wall = time.process_time() - cpu, time.perf_counter() - wall
    return paired.Sample(tally(log).messages, cpu, wall)


def scene_resend_cost(train_log: Path, repeats: int = 200) -> dict[str, float]:
    """What re-sending the world costs: its share of the training log, and the CPU time to build and encode one
    re-send (map + whole scene) of paper-30, the largest shipped map."""
    from agv_mujoco.maps.specs import resolve
    from agv_mujoco.recording import topics
    from agv_mujoco.recording.reader import LogScan
    from agv_mujoco.recording.scene import WorldScene

    world_bytes = total = world_messages = 0
    for channel, message in LogScan(train_log).messages():
        total += len(message.data)
        if channel.topic in (topics.MAP, topics.SCENE):
            world_bytes += len(message.data)
            world_messages += 1
    world = WorldScene(resolve("paper-30").layouts[0])
    start = time.process_time()
    for i in range(repeats):
        world.grid(i).encode()
        world.update([topics.ROOT], i).encode()
    return {"messages": world_messages, "share": world_bytes / total,
            "us": (time.process_time() - start) / repeats * 1e6}


def main(argv: list[str] | None = None) -> int:
    parser = OneLineParser(description=__doc__.splitlines()[0])
    parser.add_argument("--physical-episodes", type=positive_int, default=8)
    parser.add_argument("--train-episodes", type=positive_int, default=15)
    parser.add_argument("--physical-repeats", type=positive_int, default=25,
                        help="rounds of the physical variants: a physical run is ~20x shorter than a training run "
                             "and its figure is the closest to its limit, so it gets more rounds")
    parser.add_argument("--steps", type=positive_int, default=20_000, help="grid steps for the write rate")
    parser.add_argument("--physical-only", action="store_true",
                        help="only the physical evaluation (the ROS 2 profile's figure), not the training rounds")
    paired.add_arguments(parser, repeats=9)
    args = paired.parse_args(parser, argv)
    started = paired.machine()
    import torch

    torch.set_num_threads(1)
    figures = []
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        kinds = {"physical evaluation": (lambda obs: shortest_path_episodes(obs, args.physical_episodes),
                                         "physical.mcap", args.physical_repeats),
                 "grid training": (lambda obs: grid_training(obs, args.train_episodes, folder / "run"), "train.mcap",
                                   args.repeats)}
        if args.physical_only:
            del kinds["grid training"]
        print(f"bench_mcap: {args.physical_episodes} physical episodes, {args.train_episodes} training episodes per "
              "run; overheads in per cent of the same run without what the variant adds")
        print(f"{'run':20} {'messages':>8} {'MB':>5} {'ros2 messages':>14}")
        for name, (run, file, repeats) in kinds.items():
            sides = variant_sides(run, folder / file)
            samples = paired.rounds(sides, repeats)
            named = {side.name: side for side in sides}
            for variant, peer in PEERS.items():
                target = LIMITS[name] if variant in ("record", "ros2") else LIVE_LIMIT
                figures.append(paired.overhead(samples, named[variant], named[peer],
                                               f"recording, {name}: {variant} vs {peer}", target))
            ros2 = ros2_log_path(folder / file)
            print(f"{name:20} {tally(folder / file).messages:8d} {(folder / file).stat().st_size / 1e6:5.2f} "
                  f"{tally(ros2).messages:14d}")
        writer = paired.Side("McapRecorder.on_step", lambda: write_rate(folder / "rate.mcap", args.steps),
                             paired.versions("mcap", "foxglove-sdk"))
        figures.append(paired.rate(paired.rounds([writer], args.repeats, warmup=0), writer,
                                   "recording: messages written per second", "messages/s", MIN_RATE))
        resend = None if args.physical_only else scene_resend_cost(folder / "train.mcap")
    if resend is not None:
        print(f"scene re-sends (map + whole scene, per episode and every 10 s): {resend['messages']} messages, "
              f"{100 * resend['share']:.1f} % of the training log's message bytes; one paper-30 re-send "
              f"{resend['us']:.0f} µs to build and encode")
    return paired.report("bench_mcap", figures, args.json, started)


if __name__ == "__main__":
    raise SystemExit(run_script(main))
