"""Training speed: our B-PER DQN (torch, one learner: K = 1, N = 1) against Stable-Baselines3's DQN on the same env,
side by side.

Both learners get the same network (6 -> 128 -> 128 -> 128 -> 4), batch 32, one gradient update per env step after
256 warm-up transitions, target sync every 100, one thread.  Ours runs `agv_mujoco.runs.training.train` for --episodes
episodes (no TensorBoard, no progress bar); SB3 then runs `DQN.learn` for the same number of env steps.  Prints the
env steps/s of both and the ratio.

    python scripts/bench/bench_train.py --episodes 60 --repeats 2

With --repeats R the two are run R times, alternating, so that a busy neighbour slows both alike; the table shows
each pair and the ratio of the summed rates.
"""

from __future__ import annotations

import importlib.util
import os
import sys
import tempfile
import time

import torch

from agv_mujoco.cli import run_script
from agv_mujoco.cli.common import OneLineParser, positive_int, seed_value


def bench_ours(map_spec: str, episodes: int, seed: int) -> tuple[int, float]:
    from agv_mujoco.runs.training import TrainConfig, train

    with tempfile.TemporaryDirectory() as out:
        result = train(TrainConfig(algo="bper", map=map_spec, episodes=episodes, seed=seed, out=out),
                       progress=False, tensorboard=False)
    return result.env_steps, result.wall_s


def require_sb3() -> None:
    """Stop before any work when the peer is missing: one line, exit 2 (the benchmark is a ratio against it)."""
    if importlib.util.find_spec("stable_baselines3") is None:
        print("the peer Stable-Baselines3 is not installed: pip install -e '.[bench]'", file=sys.stderr)
        raise SystemExit(2)


def bench_sb3(map_spec: str, steps: int, seed: int) -> float:
    from stable_baselines3 import DQN

    from agv_mujoco.envs.agv_env import AGVEnv

    model = DQN("MlpPolicy", AGVEnv(map_spec), learning_rate=1e-3, buffer_size=2000, learning_starts=256,
                batch_size=32, gamma=0.99, train_freq=1, gradient_steps=1, target_update_interval=100,
                policy_kwargs={"net_arch": [128, 128, 128]}, seed=seed, device="cpu", verbose=0)
    start = time.perf_counter()
    model.learn(total_timesteps=steps)
    return time.perf_counter() - start


def main() -> None:
    parser = OneLineParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--map", default="paper-10")
    parser.add_argument("--episodes", type=positive_int, default=60)
    parser.add_argument("--seed", type=seed_value, default=0)
    parser.add_argument("--repeats", type=positive_int, default=1)
    args = parser.parse_args()
    require_sb3()
    torch.set_num_threads(1)
    print(f"{'learner':<28}{'env steps':>10}{'seconds':>10}{'steps/s':>10}")
    totals = {"ours": [0, 0.0], "sb3": [0, 0.0]}
    for _ in range(args.repeats):
        steps, ours = bench_ours(args.map, args.episodes, args.seed)
        sb3 = bench_sb3(args.map, steps, args.seed)
        for key, wall in (("ours", ours), ("sb3", sb3)):
            totals[key][0] += steps
            totals[key][1] += wall
        print(f"{'agv-mujoco B-PER DQN':<28}{steps:>10}{ours:>10.1f}{steps / ours:>10.0f}")
        print(f"{'stable-baselines3 DQN':<28}{steps:>10}{sb3:>10.1f}{steps / sb3:>10.0f}")
    ours_rate, sb3_rate = (totals[k][0] / totals[k][1] for k in ("ours", "sb3"))
    print(f"ratio {ours_rate / sb3_rate:.2f}x ({args.map}, one update per step, batch 32, 1 thread, load average "
          f"{os.getloadavg()[0]:.1f})")


if __name__ == "__main__":
    raise SystemExit(run_script(main))
