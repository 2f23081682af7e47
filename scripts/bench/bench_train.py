"""Training speed: our B-PER DQN (torch, one learner: K = 1, N = 1) against Stable-Baselines3's DQN on the same env,
in paired rounds.

Both learners get the same network (6 -> 128 -> 128 -> 128 -> 4), batch 32, one gradient update per env step after
256 warm-up transitions, target sync every 100, one thread.  Ours runs `agv_mujoco.runs.training.train` for --episodes
episodes (no TensorBoard, no progress bar, its run folder included in the time); SB3 runs `DQN.learn` for the same
number of env steps (building the model included).  Each round runs both once, in a rotated order, after a short
untimed warm-up of each (scripts/bench/paired.py); the figure is ours env steps/s over SB3's within a round.

    python scripts/bench/bench_train.py --episodes 60 --repeats 3
"""

from __future__ import annotations

import importlib.util
import sys
import tempfile

import paired
import torch

from agv_mujoco.cli import run_script
from agv_mujoco.cli.common import OneLineParser, positive_int, seed_value

TARGET = paired.Target(2.0)


def ours(map_spec: str, episodes: int, seed: int) -> int:
    """Env steps of one training run."""
    from agv_mujoco.runs.training import TrainConfig, train

    with tempfile.TemporaryDirectory() as out:
        return train(TrainConfig(algo="bper", map=map_spec, episodes=episodes, seed=seed, out=out),
                     progress=False, tensorboard=False).env_steps


def require_sb3() -> None:
    """Stop before any work when the peer is missing: one line, exit 2 (the benchmark is a ratio against it)."""
    if importlib.util.find_spec("stable_baselines3") is None:
        print("the peer Stable-Baselines3 is not installed: pip install -e '.[bench]'", file=sys.stderr)
        raise SystemExit(2)


def sb3(map_spec: str, steps: int, seed: int) -> int:
    """SB3's DQN with the paper's settings, built and trained for `steps` env steps."""
    from stable_baselines3 import DQN

    from agv_mujoco.envs.agv_env import AGVEnv

    model = DQN("MlpPolicy", AGVEnv(map_spec), learning_rate=1e-3, buffer_size=2000, learning_starts=256,
                batch_size=32, gamma=0.99, train_freq=1, gradient_steps=1, target_update_interval=100,
                policy_kwargs={"net_arch": [128, 128, 128]}, seed=seed, device="cpu", verbose=0)
    model.learn(total_timesteps=steps)
    return steps


SB3_VERSIONS = ("stable-baselines3", "torch", "gymnasium", "numpy")


def main(argv: list[str] | None = None) -> int:
    parser = OneLineParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--map", default="paper-10")
    parser.add_argument("--episodes", type=positive_int, default=60)
    parser.add_argument("--seed", type=seed_value, default=0)
    paired.add_arguments(parser, repeats=3)
    args = paired.parse_args(parser, argv)
    require_sb3()
    started = paired.machine()
    torch.set_num_threads(1)
    ours(args.map, 2, args.seed)  # warm-ups: imports, torch's first kernels
    sb3(args.map, 300, args.seed)
    steps = ours(args.map, args.episodes, args.seed)  # the same run every time: SB3 gets its step count
    mine = paired.Side("agv-mujoco B-PER DQN", lambda: paired.timed(lambda: ours(args.map, args.episodes, args.seed)),
                       paired.versions())
    theirs = paired.Side("stable-baselines3 DQN", lambda: paired.timed(lambda: sb3(args.map, steps, args.seed)),
                         paired.package_versions(SB3_VERSIONS))
    samples = paired.rounds([mine, theirs], args.repeats, warmup=0)
    print(f"bench_train: {args.map}, {args.episodes} episodes = {steps} env steps per run, one update per step, "
          "batch 32, 1 thread")
    figure = paired.ratio(samples, mine, theirs, "learner: B-PER DQN (K = 1) env steps/s / SB3 DQN's", TARGET)
    return paired.report("bench_train", [figure], args.json, started)


if __name__ == "__main__":
    raise SystemExit(run_script(main))
