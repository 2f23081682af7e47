"""Many seeds in one process: K B-PER DQN learners batched (`train_many`) against Stable-Baselines3's DQN and
against the same K runs one after another, in paired rounds.

Four sides, each on `--map` (default paper-10) with the paper's settings (6 -> 128^3 -> 4, batch 32, one update per
env step after 256 warm-up transitions, target sync 100, one thread):
1. K seeds (default 16) as one batched learner for `--episodes` episodes each: summed env steps;
2. the same K seeds as K single runs (K = 1) one after another (`--no-sequential` skips it);
3. SB3 DQN on the same env and network for `--sb3-steps` env steps;
4. the ceiling of side 1: the same K-member learner's update (forward, backward, fused Adam, on one fixed
   mini-batch per member) and its acting forward pass alone, over `--ceiling-ticks` ticks; K per tick is the rate
   the batched learner would reach if env steps, replay, action draws and the loop cost nothing.
Each round runs every side once in a rotated order (scripts/bench/paired.py); the figures are ratios of env steps/s
within a round (batched vs SB3, target >= 10x; batched vs sequential; ceiling vs SB3).  Checked on the way: every
batched seed's metrics.csv and final weights equal its K = 1 run's, and the batched run's files (metrics.csv,
config.json, policy.pt, state.pt without its wall clock) are identical in every round.

    python scripts/bench/bench_sweep.py                      # K = 16, 30 episodes per seed, 3 rounds
    python scripts/bench/bench_sweep.py --seeds 16 --episodes 8 --sb3-steps 3000 --no-sequential
"""

from __future__ import annotations

import tempfile
from dataclasses import replace
from pathlib import Path

import numpy as np
import paired
import torch
from bench_train import SB3_VERSIONS, require_sb3, sb3

from agv_mujoco.agents import load_policy
from agv_mujoco.agents.dqn import DQNLearner
from agv_mujoco.agents.policy import read_checkpoint
from agv_mujoco.agents.presets import preset
from agv_mujoco.agents.runtime import configure_cpu
from agv_mujoco.cli import run_script
from agv_mujoco.cli.common import OneLineParser, positive_int
from agv_mujoco.runs.training import TrainConfig, clear_run, make_env, train, train_many

TARGET = paired.Target(10.0)
COMPARED = ("metrics.csv", "config.json", "policy.pt")
"""The files a run must reproduce byte for byte.  timing.csv and TensorBoard hold wall-clock times, and so does
state.pt (its ``wall_s``, from which a resumed run's timing.csv continues): state.pt is compared without it."""


def batched(configs: list[TrainConfig]) -> int:
    for config in configs:
        clear_run(config.out)
    return sum(r.env_steps for r in train_many(configs, progress=False, tensorboard=False))


def sequential(configs: list[TrainConfig]) -> int:
    steps = 0
    for config in configs:
        clear_run(config.out)
        steps += train(config, progress=False, tensorboard=False).env_steps
    return steps


def arithmetic_ceiling(config: TrainConfig, k: int, ticks: int) -> paired.Sample:
    """Member env steps of a K-member learner doing nothing but one update and one acting forward per tick (the
    update on a fixed mini-batch: no sampling, no priority update), timed after warm-up updates so Adam's moments
    and the weights are a trained learner's, not zeros."""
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

    def run() -> int:
        for _ in range(ticks):
            learner.update(batch)
            learner.q_values(acting)
        return k * ticks

    return paired.timed(run)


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


def main(argv: list[str] | None = None) -> int:
    parser = OneLineParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--map", default="paper-10")
    parser.add_argument("--algo", default="bper")
    parser.add_argument("--seeds", type=positive_int, default=16, help="K, the number of seeds batched")
    parser.add_argument("--episodes", type=positive_int, default=30, help="episodes per seed")
    parser.add_argument("--sb3-steps", type=positive_int, default=6000, help="env steps of the SB3 run")
    parser.add_argument("--ceiling-ticks", type=positive_int, default=2000, help="ticks timed for side 4, the ceiling")
    parser.add_argument("--no-sequential", action="store_true", help="skip side 2, the K runs one after another")
    paired.add_arguments(parser, repeats=3)
    args = paired.parse_args(parser, argv)
    require_sb3()
    started = paired.machine()
    configure_cpu()
    here = paired.versions()
    with tempfile.TemporaryDirectory() as root:
        configs = [TrainConfig(algo=args.algo, map=args.map, episodes=args.episodes, seed=s,
                               out=f"{root}/batched/seed-{s}") for s in range(args.seeds)]
        alone = [replace(c, out=f"{root}/sequential/seed-{c.seed}") for c in configs]
        batched([replace(c, episodes=2, out=f"{root}/warm-up/seed-{c.seed}") for c in configs[:2]])  # warm-ups
        sb3(args.map, 300, 0)
        snapshots: list[dict[str, object]] = []

        def batched_run() -> paired.Sample:
            sample = paired.timed(lambda: batched(configs))
            snapshots.append(snapshot(configs))
            return sample

        sides = [paired.Side(f"K = {args.seeds} batched", batched_run, here)]
        if not args.no_sequential:
            sides.append(paired.Side(f"{args.seeds} runs of K = 1 in turn",
                                     lambda: paired.timed(lambda: sequential(alone)), here))
        sides += [paired.Side("stable-baselines3 DQN", lambda: paired.timed(lambda: sb3(args.map, args.sb3_steps, 0)),
                              paired.package_versions(SB3_VERSIONS)),
                  paired.Side(f"K = {args.seeds} update + acting forward only",
                              lambda: arithmetic_ceiling(configs[0], args.seeds, args.ceiling_ticks), here)]
        samples = paired.rounds(sides, args.repeats, warmup=0)
        not_alike = [] if args.no_sequential else [
            c.seed for c, a in zip(configs, alone, strict=True) if not same_as_alone(c, a)]
    differing = sorted({path for later in snapshots[1:] for path, data in later.items()
                        if not same(snapshots[0][path], data)})
    named = {side.name: side for side in sides}
    k_side, sb3_side, ceiling = sides[0], named["stable-baselines3 DQN"], sides[-1]
    figures = [paired.ratio(samples, k_side, sb3_side, f"learner: K = {args.seeds} batched env steps/s / SB3 DQN's",
                            TARGET)]
    if not args.no_sequential:
        figures.append(paired.ratio(samples, k_side, sides[1], f"learner: K = {args.seeds} batched / the runs in turn"))
    figures.append(paired.ratio(samples, ceiling, sb3_side, f"learner: K = {args.seeds} ceiling / SB3 DQN's"))
    print(f"bench_sweep: {args.map}, {args.algo}, {args.episodes} episodes per seed, SB3 {args.sb3_steps} steps; "
          f"env steps/s, median over {args.repeats} rounds (CPU time)")
    for side in sides:
        print(f"  {side.name:40} {paired.Spread.of([s[side.name].rate('cpu') for s in samples]).median:10,.0f}")
    if not args.no_sequential:
        print("batched seeds identical to their K = 1 runs (metrics.csv, final weights): "
              f"{f'no, seeds {not_alike}' if not_alike else 'yes'}")
    if len(snapshots) > 1:
        print(f"determinism (the batched run in every round, {', '.join(COMPARED)}, state.pt without wall_s, every "
              f"seed): {'identical' if not differing else 'DIFFER: ' + ', '.join(differing)}")
    status = paired.report("bench_sweep", figures, args.json, started)
    return 1 if not_alike or differing else status


if __name__ == "__main__":
    raise SystemExit(run_script(main))
