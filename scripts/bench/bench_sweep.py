"""Many seeds in one process: K B-PER DQN learners batched (`train_many`) against Stable-Baselines3's DQN and
against the same K runs one after another, side by side in one run.

Four measurements, each on `--map` (default paper-10) with the paper's settings (6 -> 128^3 -> 4, batch 32, one
update per env step after 256 warm-up transitions, target sync 100, one thread):
1. K seeds (default 16) as one batched learner for `--episodes` episodes each: summed env steps / wall seconds;
2. the same K seeds as K single runs (K = 1) one after another: summed env steps / summed wall seconds;
3. SB3 DQN on the same env and network for `--sb3-steps` env steps: env steps / wall seconds.
4. the ceiling of measurement 1: the same K-member learner's update (forward, backward, fused Adam, on one fixed
   mini-batch per member) and its acting forward pass alone, timed over `--ceiling-ticks` ticks; K over their summed
   time is the rate the batched learner would reach if env steps, replay, action draws and the loop cost nothing.
Prints the table and the ratios (batched vs SB3, batched vs sequential, ceiling vs SB3).  With `--determinism` the
batched run is repeated and its files compared byte for byte (metrics.csv, config.json, policy.pt, state.pt of
every seed).

    python scripts/bench/bench_sweep.py                      # K = 16, 30 episodes per seed
    python scripts/bench/bench_sweep.py --seeds 16 --episodes 30 --determinism
"""

from __future__ import annotations

import os
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import torch
from bench_train import bench_sb3, require_sb3

from agv_mujoco.agents import load_policy
from agv_mujoco.agents.dqn import DQNLearner
from agv_mujoco.agents.policy import read_checkpoint
from agv_mujoco.agents.presets import preset
from agv_mujoco.agents.runtime import configure_cpu
from agv_mujoco.cli import run_script
from agv_mujoco.cli.common import OneLineParser, positive_int
from agv_mujoco.runs.training import TrainConfig, clear_run, make_env, train, train_many

COMPARED = ("metrics.csv", "config.json", "policy.pt")
"""The files a run must reproduce byte for byte.  timing.csv and TensorBoard hold wall-clock times, and so does
state.pt (its ``wall_s``, from which a resumed run's timing.csv continues): state.pt is compared without it."""


def batched(configs: list[TrainConfig]) -> tuple[int, float]:
    start = time.perf_counter()
    results = train_many(configs, progress=False, tensorboard=False)
    return sum(r.env_steps for r in results), time.perf_counter() - start


def sequential(configs: list[TrainConfig]) -> tuple[int, float]:
    steps, wall = 0, 0.0
    for config in configs:
        start = time.perf_counter()
        steps += train(config, progress=False, tensorboard=False).env_steps
        wall += time.perf_counter() - start
    return steps, wall


def arithmetic_ceiling(config: TrainConfig, k: int, ticks: int) -> float:
    """Env steps per second of a K-member learner doing nothing but one update and one acting forward per tick (the
    update on a fixed mini-batch: no sampling, no priority update), after warm-up updates so Adam's moments and
    the weights are a trained learner's, not zeros."""
    env = make_env(config)
    obs_dim, n_actions = env.observation_space.shape[0], int(env.action_space.n)
    learner = DQNLearner([preset(config.algo)] * k, obs_dim, n_actions, list(range(k)))
    rng = np.random.default_rng(0)
    for _ in range(learner.config.learning_starts + 1):
        obs, nxt = rng.uniform(-1, 1, (2, k, 1, obs_dim)).astype(np.float32)
        learner.observe(obs, rng.integers(n_actions, size=(k, 1)), rng.standard_normal((k, 1)), nxt,
                        np.zeros((k, 1), bool))
    batch, _ = learner.sample()
    acting = rng.uniform(-1, 1, (k, 1, obs_dim)).astype(np.float32)
    for _ in range(50):
        learner.update(batch)
    start = time.perf_counter()
    for _ in range(ticks):
        learner.update(batch)
        learner.q_values(acting)
    return k * ticks / (time.perf_counter() - start)


def snapshot(configs: list[TrainConfig]) -> dict[str, object]:
    files: dict[str, object] = {f"{c.out}/{n}": (Path(c.out) / n).read_bytes() for c in configs for n in COMPARED}
    for c in configs:
        state = read_checkpoint(Path(c.out) / "state.pt")
        del state["learner_state"]["wall_s"]
        files[f"{c.out}/state.pt (without wall_s)"] = state
    return files


def same(a: object, b: object) -> bool:
    """Equality through dicts, lists, arrays and tensors (what a checkpoint holds)."""
    if isinstance(a, dict):
        return isinstance(b, dict) and a.keys() == b.keys() and all(same(a[k], b[k]) for k in a)
    if isinstance(a, list | tuple):
        return len(a) == len(b) and all(same(x, y) for x, y in zip(a, b, strict=True))
    if isinstance(a, torch.Tensor | np.ndarray):
        return bool(np.array_equal(np.asarray(a), np.asarray(b)))
    return a == b


def same_as_alone(batch: TrainConfig, alone: TrainConfig) -> bool:
    """metrics.csv byte for byte and the final weights exactly (the files themselves name their own folder)."""
    a, b = load_policy(Path(batch.out) / "policy.pt"), load_policy(Path(alone.out) / "policy.pt")
    return (Path(batch.out) / "metrics.csv").read_bytes() == (Path(alone.out) / "metrics.csv").read_bytes() and all(
        torch.equal(t, b.module.state_dict()[name]) for name, t in a.module.state_dict().items())


def main() -> None:
    parser = OneLineParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--map", default="paper-10")
    parser.add_argument("--algo", default="bper")
    parser.add_argument("--seeds", type=positive_int, default=16, help="K, the number of seeds batched")
    parser.add_argument("--episodes", type=positive_int, default=30, help="episodes per seed")
    parser.add_argument("--sb3-steps", type=positive_int, default=6000, help="env steps of the SB3 run")
    parser.add_argument("--determinism", action="store_true", help="repeat the batched run and compare its files")
    parser.add_argument("--ceiling-ticks", type=positive_int, default=2000,
                        help="ticks timed for measurement 4, the ceiling")
    args = parser.parse_args()
    require_sb3()
    configure_cpu()
    with tempfile.TemporaryDirectory() as root:
        configs = [TrainConfig(algo=args.algo, map=args.map, episodes=args.episodes, seed=s,
                               out=f"{root}/batched/seed-{s}") for s in range(args.seeds)]
        k_steps, k_wall = batched(configs)
        alone = [replace(c, out=f"{root}/sequential/seed-{c.seed}") for c in configs]
        seq_steps, seq_wall = sequential(alone)
        sb3_wall = bench_sb3(args.map, args.sb3_steps, 0)
        ceiling = arithmetic_ceiling(configs[0], args.seeds, args.ceiling_ticks)
        not_alike = [c.seed for c, a in zip(configs, alone, strict=True) if not same_as_alone(c, a)]
        differing = None
        if args.determinism:  # the same command again, into the same folders
            first = snapshot(configs)
            for config in configs:
                clear_run(config.out)
            batched(configs)
            differing = [path for path, data in snapshot(configs).items() if not same(first[path], data)]
    k_rate, seq_rate, sb3_rate = k_steps / k_wall, seq_steps / seq_wall, args.sb3_steps / sb3_wall
    print(f"{'learner':<44}{'env steps':>10}{'seconds':>10}{'steps/s':>10}")
    print(f"{f'agv-mujoco {args.algo}, K = {args.seeds} batched, 1 process':<44}{k_steps:>10}{k_wall:>10.1f}"
          f"{k_rate:>10.0f}")
    print(f"{f'agv-mujoco {args.algo}, {args.seeds} runs of K = 1 in turn':<44}{seq_steps:>10}{seq_wall:>10.1f}"
          f"{seq_rate:>10.0f}")
    print(f"{'stable-baselines3 DQN, 1 process':<44}{args.sb3_steps:>10}{sb3_wall:>10.1f}{sb3_rate:>10.0f}")
    print(f"{f'K = {args.seeds} update + acting forward only':<44}{'':>10}{'':>10}{ceiling:>10.0f}")
    print(f"batched vs SB3: {k_rate / sb3_rate:.1f}x (target >= 10x); batched vs sequential: {k_rate / seq_rate:.2f}x "
          f"({args.map}, {args.episodes} episodes per seed, load average {os.getloadavg()[0]:.1f})")
    print(f"ceiling (update + acting forward only) vs SB3: {ceiling / sb3_rate:.1f}x; the batched run reaches "
          f"{k_rate / ceiling:.0%} of it")
    print(f"batched seeds identical to their K = 1 runs (metrics.csv, final weights): "
          f"{f'no, seeds {not_alike}' if not_alike else 'yes'}")
    if differing is not None:
        print(f"determinism (batched run twice, {', '.join(COMPARED)}, state.pt without wall_s, every seed): "
              f"{'identical' if not differing else 'DIFFER: ' + ', '.join(differing)}")


if __name__ == "__main__":
    raise SystemExit(run_script(main))
