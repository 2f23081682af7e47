"""Cost of MCAP recording and of the live view, in one run: a physical evaluation and a grid training, each without
an observer, recorded to MCAP (the Foxglove profile, and the ROS 2 profile), streamed live with no client connected,
and both; and the recorder's own write rate.

Every figure is a ratio against its peer in the same run (the same work without the recorder, or without the live
server), measured as follows:

* timings are CPU seconds of this process (`time.process_time`), which other processes on a shared machine disturb
  far less than wall time, and which include every thread the writer or the server could use; the recorder is
  built inside the timed span (opening the file, starting the server);
* every variant runs once untimed first (imports, caches, MuJoCo's first compile);
* each round then runs all four variants, in an order rotated from round to round (no variant always runs right
  after another), each after a `gc.collect()` so that no run pays for garbage an earlier one left behind;
* an overhead is the median over rounds of variant / peer - 1 within each round, so that a change of the machine's
  load between rounds cancels out; the quartiles of those ratios are printed beside it, as the figure's noise.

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

import gc
import statistics
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from agv_mujoco.cli import run_script
from agv_mujoco.cli.common import CLIError, OneLineParser, positive_int
from agv_mujoco.envs.agv_env import AGVEnv
from agv_mujoco.envs.observers import EpisodeSummary, RunObserver, StepEvent
from agv_mujoco.maps.planning import ACTION_DELTAS, shortest_path
from agv_mujoco.recording import McapRecorder, open_recorder
from agv_mujoco.recording.inspection import tally
from agv_mujoco.recording.live import Address

LIMITS = {"physical evaluation": 0.10, "grid training": 0.15}
LIVE_LIMIT = 0.05
"""Live streaming with nobody connected, against the same run without it (live alone vs off, record+live vs record)."""
MIN_RATE = 50_000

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


def observers_for(variant: str, log: Path) -> list[RunObserver]:
    if variant == "off":
        return []
    if variant == "ros2":
        return [open_recorder(log.with_name(f"{log.stem}-ros2.mcap"), command="bench_mcap", profile="ros2")]
    live = Address("127.0.0.1", 0) if "live" in variant else None  # port 0: any free port, nobody connects
    return [open_recorder(log if "record" in variant else None, command="bench_mcap", live=live)]


PEERS = {"record": "off", "live": "off", "record+live": "record", "ros2": "off"}
"""What each variant is compared with: the same run without what the variant adds."""


def round_times(run: Callable[[list[RunObserver]], None], log: Path, repeats: int) -> dict[str, list[float]]:
    """CPU seconds of each variant in each of `repeats` rounds (see the module docstring for the order)."""
    for variant in VARIANTS:
        run(observers_for(variant, log))
    times: dict[str, list[float]] = {v: [] for v in VARIANTS}
    for r in range(repeats):
        for variant in VARIANTS[r % len(VARIANTS):] + VARIANTS[:r % len(VARIANTS)]:
            gc.collect()
            start = time.process_time()
            run(observers_for(variant, log))
            times[variant].append(time.process_time() - start)
    return times


def overhead(times: dict[str, list[float]], variant: str) -> tuple[float, float, float]:
    """Median and quartiles over rounds of variant / peer - 1, each round's variant against that round's peer."""
    ratios = [t / peer - 1 for t, peer in zip(times[variant], times[PEERS[variant]], strict=True)]
    low, median, high = statistics.quantiles(ratios, n=4, method="inclusive")
    return median, low, high


def write_rate(log: Path, steps: int) -> tuple[int, float]:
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
    start = time.process_time()
    for event in events:
        recorder.on_step(event)
    recorder.close()
    elapsed = time.process_time() - start
    return tally(log).messages, elapsed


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


def main() -> None:
    parser = OneLineParser(description=__doc__.splitlines()[0])
    parser.add_argument("--physical-episodes", type=positive_int, default=8)
    parser.add_argument("--train-episodes", type=positive_int, default=15)
    parser.add_argument("--repeats", type=positive_int, default=9,
                        help="rounds of the four training variants (at least 2)")
    parser.add_argument("--physical-repeats", type=positive_int, default=25,
                        help="rounds of the four physical variants (at least 2): a physical run is ~20x shorter than "
                             "a training run and its figure is the closest to its limit, so it gets more rounds")
    parser.add_argument("--steps", type=positive_int, default=20_000, help="grid steps for the write rate")
    parser.add_argument("--physical-only", action="store_true",
                        help="only the physical evaluation (the ROS 2 profile's figure), not the training rounds")
    args = parser.parse_args()
    for name in ("repeats", "physical_repeats"):
        if getattr(args, name) < 2:
            raise CLIError(f"--{name.replace('_', '-')}: at least 2 rounds give a median and quartiles, got "
                           f"{getattr(args, name)}")
    import torch

    torch.set_num_threads(1)
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        timings = {"physical evaluation": round_times(
            lambda obs: shortest_path_episodes(obs, args.physical_episodes), folder / "physical.mcap",
            args.physical_repeats)}
        if not args.physical_only:
            timings["grid training"] = round_times(lambda obs: grid_training(obs, args.train_episodes, folder / "run"),
                                                   folder / "train.mcap", args.repeats)
        files = {"physical evaluation": "physical", "grid training": "train"}
        sizes = {name: (folder / f"{files[name]}.mcap").stat().st_size for name in timings}
        messages = {name: tally(folder / f"{files[name]}.mcap").messages for name in timings}
        ros2_messages = {name: tally(folder / f"{files[name]}-ros2.mcap").messages for name in timings}
        written, elapsed = write_rate(folder / "rate.mcap", args.steps)
        resend = None if args.physical_only else scene_resend_cost(folder / "train.mcap")
    print(f"median CPU seconds of {args.physical_repeats} physical and {args.repeats} training rounds; overheads: "
          "median [quartiles] of the per-round ratios\n")
    print(f"{'run':20} {'off':>6} {'record':>6} {'live':>6} {'rec+live':>8}  {'record vs off':>20} {'limit':>5}  "
          f"{'live vs off':>20} {'rec+live vs record':>20} {'limit':>5}  {'messages':>8} {'MB':>5}  "
          f"{'ros2':>6} {'ros2 vs off':>20} {'limit':>5} {'messages':>8}")
    ok = True
    for name, t in timings.items():
        figures = {variant: overhead(t, variant) for variant in PEERS}
        ok &= figures["record"][0] <= LIMITS[name] and max(figures["live"][0], figures["record+live"][0]) <= LIVE_LIMIT
        ok &= figures["ros2"][0] <= LIMITS[name]
        cells = {v: f"{100 * m:5.1f}% [{100 * lo:5.1f},{100 * hi:5.1f}]" for v, (m, lo, hi) in figures.items()}
        off, record, live, both, ros2 = (statistics.median(t[v]) for v in VARIANTS)
        print(f"{name:20} {off:6.3f} {record:6.3f} {live:6.3f} {both:8.3f}  {cells['record']:>20} "
              f"{100 * LIMITS[name]:4.0f}%  {cells['live']:>20} {cells['record+live']:>20} {100 * LIVE_LIMIT:4.0f}%  "
              f"{messages[name]:8d} {sizes[name] / 1e6:5.2f}  {ros2:6.3f} {cells['ros2']:>20} "
              f"{100 * LIMITS[name]:4.0f}% {ros2_messages[name]:8d}")
    rate = written / elapsed
    ok &= rate >= MIN_RATE
    print(f"\nrecorder write rate: {written} messages in {elapsed:.3f} s = {rate:,.0f} messages/s "
          f"(target >= {MIN_RATE:,})")
    if resend is not None:
        print(f"scene re-sends (map + whole scene, per episode and every 10 s): {resend['messages']} messages, "
              f"{100 * resend['share']:.1f} % of the training log's message bytes; one paper-30 re-send "
              f"{resend['us']:.0f} µs to build and encode")
    print("all targets met" if ok else "TARGET MISSED")


if __name__ == "__main__":
    raise SystemExit(run_script(main))
