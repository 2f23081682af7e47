"""Learning from the mapping planner: DAgger (Ross, Gordon and Bagnell 2011) on the generalist's network.

Why: the DQN generalist reaches the goal on unseen layouts but its paths are longer than the mapping planner's (A* on
what the LiDAR has shown, unknown as free, replanned every step): a few long detours where the planner, which keeps
every obstacle it has seen, goes the short way.  Reward shaping did not close that gap (docs/results/
generalisation.md); here the network is taught the planner's choices directly, from its own observation only.

The loop (`dagger`):

1. iteration 0: the planner drives `episodes` episodes of the training layouts and every state it meets is kept
   with its action;
2. iteration i >= 1: the network drives (greedy, blocked moves masked, as it acts when evaluated), except that at
   each step the planner's action is executed instead with probability `mix` ** i, and the planner labels every
   state the AGV meets with the move it would make there, its map drawn from the same observations (the planner
   watches the whole episode, so its map is the one it would have at that step);
3. after each iteration the network is fitted to every label so far: cross-entropy over its outputs as logits,
   blocked moves masked as the learner masks them, `epochs` passes of Adam over the aggregate.

The network starts from the given policy's weights (the DQN generalist), so it keeps what the Q-learning found and
is moved towards the planner.  The policy written is the project's `Policy`: acting greedily takes the largest
output, which is what a Q-network's greedy action is, so `agv eval`, `agv transfer` and the held-out suite run it
unchanged; its outputs are logits, not returns (``meta["outputs"]``), so softmax acting reads them as the
classifier's preferences.

The planner uses the AGV's own cell and the map's bounds, which the observation lacks: the network learns from it in
training and never reads them when it drives.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
import torch

from agv_mujoco.agents.baseline_registry import make_baseline
from agv_mujoco.agents.baselines import Baseline
from agv_mujoco.agents.plain import PlainQNetwork, plain_module
from agv_mujoco.agents.policy import Policy
from agv_mujoco.envs.agv_env import AGVEnv, TaskMode
from agv_mujoco.envs.mdp import MDPConfig, observation_dim
from agv_mujoco.maps.layout import WAIT, action_names

EXPERTS = ("mapping", "oracle", "oracle_seen")
"""The planners DAgger can imitate (`DaggerConfig.expert`)."""


@dataclass(frozen=True)
class DaggerConfig:
    """Settings of one `dagger` run."""

    map: str = "mix:10-30:traps:maze=0.4"
    task: TaskMode = "fixed"
    expert: str = "mapping"
    """The planner imitated: ``mapping`` (A* on what the LiDAR has shown) or, on a map with moving obstacles,
    ``oracle`` (space-time A* on their true future trajectories, `agents.dynamic_oracle`) or ``oracle_seen`` (the
    same around only the bodies the LiDAR has seen so far)."""
    iterations: int = 4
    """DAgger iterations after the planner's own one."""
    episodes: int = 200
    """Episodes per iteration."""
    mix: float = 0.5
    """The planner's action is executed with probability mix ** i in iteration i (1 in iteration 0)."""
    epochs: int = 4
    """Passes over the aggregated labels after each iteration."""
    batch_size: int = 256
    lr: float = 3e-4
    max_steps: int = 150
    """Episode cap of the rollouts: a network that loops stops here (its states up to then are labelled)."""
    memory_overview: int = -1
    """The observation's `MDPConfig.memory_overview` (-1: the start policy's).  Another one than the start's means
    another input, so the network starts from fresh weights of the start's shape."""
    wait_weight: float = 1.0
    """Weight of a label that waits against one that moves, in the fit: among moving obstacles the expert waits in
    a few per cent of the states, and those are the ones that avoid contacts."""
    memory_motion: bool = False
    """Add the memory's motion channel (`MDPConfig.memory_motion`) to the start policy's observation: another input,
    so fresh weights."""
    seed: int = 0


@dataclass
class Labels:
    """The aggregated training set: observations, the planner's actions, the env's action masks."""

    obs: list[np.ndarray] = field(default_factory=list)
    actions: list[int] = field(default_factory=list)
    masks: list[np.ndarray] = field(default_factory=list)

    def add(self, obs: np.ndarray, action: int, mask: np.ndarray) -> None:
        self.obs.append(np.asarray(obs, dtype=np.float32))
        self.actions.append(int(action))
        self.masks.append(np.asarray(mask, dtype=bool))

    def __len__(self) -> int:
        return len(self.actions)


def rollout(env: AGVEnv, expert: Baseline, policy: Policy | None, expert_share: float,
            rng: np.random.Generator, labels: Labels) -> dict[str, Any]:
    """One episode: the planner labels every state; the network drives (None: the planner drives), the planner's
    action executed instead with probability `expert_share`.  Returns the episode's figures."""
    obs, info = env.reset(seed=int(rng.integers(2 ** 31)))
    expert.start_episode(env)
    steps, done = 0, False
    while not done:
        mask = info["action_mask"]
        label = expert.act(obs, action_mask=mask)
        labels.add(obs, label, mask)
        action = label if policy is None or rng.random() < expert_share else policy.act(obs, action_mask=mask)
        obs, _, terminated, truncated, info = env.step(action)
        steps += 1
        done = terminated or truncated
    return {"success": bool(info["success"]), "steps": steps, "optimal": info["optimal_length"]}


def fit(network: PlainQNetwork, labels: Labels, config: DaggerConfig, generator: torch.Generator,
        optimizer: torch.optim.Optimizer) -> float:
    """`config.epochs` passes of masked cross-entropy over `labels`; the last pass's mean loss."""
    obs = torch.from_numpy(np.stack(labels.obs))
    actions = torch.tensor(labels.actions, dtype=torch.int64)
    allowed = torch.from_numpy(np.stack(labels.masks))
    weights = torch.where(actions == WAIT, config.wait_weight, 1.0)
    network.train().requires_grad_(True)
    mean = 0.0
    for _ in range(config.epochs):
        order = torch.randperm(len(actions), generator=generator)
        total, batches = 0.0, 0
        for start in range(0, len(order), config.batch_size):
            index = order[start:start + config.batch_size]
            logits = network(obs[index]).masked_fill(~allowed[index], -1e9)
            loss = (torch.nn.functional.cross_entropy(logits, actions[index], reduction="none")
                    * weights[index]).sum() / weights[index].sum()
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
            total, batches = total + loss.item(), batches + 1
        mean = total / max(batches, 1)
    network.eval().requires_grad_(False)
    return mean


def dagger(start: Policy, config: DaggerConfig,
           progress: Callable[[dict[str, Any]], None] = lambda row: None) -> tuple[Policy, list[dict[str, Any]]]:
    """Run DAgger from `start` (its network, learner config and MDP) and return the imitating policy and one row of
    figures per iteration (module doc)."""
    torch.manual_seed(config.seed)
    rng = np.random.default_rng(config.seed)
    generator = torch.Generator().manual_seed(config.seed)
    overview = start.mdp.get("memory_overview", 0) if config.memory_overview < 0 else config.memory_overview
    policy_mdp = {**start.mdp, "memory_overview": overview,
                  "memory_motion": start.mdp.get("memory_motion", False) or config.memory_motion}
    mdp = MDPConfig(**{**policy_mdp, "max_steps": config.max_steps})
    if config.expert not in EXPERTS:
        raise ValueError(f"unknown expert {config.expert!r}; choose one of {', '.join(EXPERTS)}")
    env = AGVEnv(config.map, mdp_config=mdp, task=config.task)
    spec = start.config.net_spec(observation_dim(mdp), int(env.action_space.n))  # the wait among moving obstacles
    network = plain_module(spec)  # nn.Linear's own initialisation, from the seeded torch generator
    if spec == start.module.spec:  # the same input: start from what the Q-learning found
        network.load_state_dict(start.module.state_dict())
    network.eval().requires_grad_(False)
    policy = Policy(network, start.config, policy_mdp, start.tau,
                    {**start.meta, "outputs": "logits", "imitation": {"method": "dagger", "expert": config.expert,
                                                                      "config": asdict(config)}},
                    action_names(spec.n_actions))
    optimizer = torch.optim.Adam(list(network.parameters()), lr=config.lr)
    expert = make_baseline(config.expert, mdp)
    labels, rows = Labels(), []
    for iteration in range(config.iterations + 1):
        t0 = time.perf_counter()
        share = 1.0 if iteration == 0 else config.mix ** iteration
        driver = None if iteration == 0 else policy
        episodes = [rollout(env, expert, driver, share, rng, labels) for _ in range(config.episodes)]
        loss = fit(network, labels, config, generator, optimizer)
        successes = [e for e in episodes if e["success"] and e["optimal"]]
        rows.append({"iteration": iteration, "expert_share": share, "labels": len(labels), "loss": loss,
                     "success": sum(e["success"] for e in episodes) / len(episodes),
                     "path_ratio": float(np.mean([e["steps"] / e["optimal"] for e in successes])) if successes
                     else None, "env_steps": sum(e["steps"] for e in episodes), "wall_s": time.perf_counter() - t0})
        progress(rows[-1])
    env.close()
    policy.meta["imitation"]["iterations"] = rows
    return policy, rows
