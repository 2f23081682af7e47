"""Training speed: our B-PER DQN against Stable-Baselines3's DQN on the same env, side by side.

Both learners get the same network (6 -> 128 -> 128 -> 128 -> 4), batch 32, one gradient update per env step after
256 warm-up transitions, target sync every 100, one thread.  Ours runs `agv_mujoco.training.train` for --episodes
episodes (no TensorBoard, no progress bar); SB3 then runs `DQN.learn` for the same number of env steps.  Prints the
env steps/s of both and the ratio.

    python scripts/bench_train.py --episodes 60
"""

from __future__ import annotations

import argparse
import tempfile
import time

import torch


def bench_ours(map_spec: str, episodes: int, seed: int) -> tuple[int, float]:
    from agv_mujoco.training import TrainConfig, train

    with tempfile.TemporaryDirectory() as out:
        result = train(TrainConfig(algo="bper", map=map_spec, episodes=episodes, seed=seed, out=out),
                       progress=False, tensorboard=False)
    return result.env_steps, result.wall_s


def bench_sb3(map_spec: str, steps: int, seed: int) -> float:
    from stable_baselines3 import DQN

    from agv_mujoco.env import AGVEnv

    model = DQN("MlpPolicy", AGVEnv(map_spec), learning_rate=1e-3, buffer_size=2000, learning_starts=256,
                batch_size=32, gamma=0.99, train_freq=1, gradient_steps=1, target_update_interval=100,
                policy_kwargs={"net_arch": [128, 128, 128]}, seed=seed, device="cpu", verbose=0)
    start = time.perf_counter()
    model.learn(total_timesteps=steps)
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--map", default="paper-10")
    parser.add_argument("--episodes", type=int, default=60)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    torch.set_num_threads(1)
    steps, ours = bench_ours(args.map, args.episodes, args.seed)
    sb3 = bench_sb3(args.map, steps, args.seed)
    ours_rate, sb3_rate = steps / ours, steps / sb3
    print(f"{'learner':<28}{'env steps':>10}{'seconds':>10}{'steps/s':>10}")
    print(f"{'agv-mujoco B-PER DQN':<28}{steps:>10}{ours:>10.1f}{ours_rate:>10.0f}")
    print(f"{'stable-baselines3 DQN':<28}{steps:>10}{sb3:>10.1f}{sb3_rate:>10.0f}")
    print(f"ratio {ours_rate / sb3_rate:.2f}x ({args.map}, one update per step, batch 32, 1 thread)")


if __name__ == "__main__":
    main()
