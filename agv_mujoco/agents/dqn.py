"""One DQN learner; DQN, Double DQN, Dueling DQN, PER DQN and B-PER DQN are configurations of it (`presets`).

The update is Eq. 11 with the target of Eq. 12 (or its double-DQN form), weighted by the PER importance weights:
    L = mean_i w_i (y_i - Q(s_i, a_i))^2,   y_i = r_i + gamma (1 - done_i) Q_target(s'_i, a*_i)
with a*_i = argmax_a Q_target(s'_i, a) (vanilla) or argmax_a Q_online(s'_i, a) (double).  Only `terminated`
stops the bootstrap; a truncation at the episode cap is not a property of the state.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields
from typing import Literal

import numpy as np

from agv_mujoco.agents.exploration import AdaptiveTemperature, EpsilonSchedule, select_action
from agv_mujoco.agents.network import DTYPE, Adam, NetSpec, QNetwork, init_params
from agv_mujoco.agents.replay import Batch, PrioritizedReplay, UniformReplay
from agv_mujoco.agents.runtime import configure_cpu
from agv_mujoco.typed_config import (
    LayerSizes,
    NonNegativeFloat,
    NonNegativeInt,
    PositiveFloat,
    PositiveInt,
    UnitFloat,
)


@dataclass(frozen=True)
class DQNConfig:
    """Learner settings; defaults are Table 1 and the issue's reading of Eqs. 5, 8-10 (see docs/algorithms.md)."""

    algo: str = "dqn"
    gamma: UnitFloat = 0.99
    lr: PositiveFloat = 1e-3
    hidden: LayerSizes = (128, 128, 128)
    batch_size: PositiveInt = 32
    target_sync: PositiveInt = 100
    """Copy the online weights to the target network every this many updates."""
    buffer_size: PositiveInt = 2000
    learning_starts: NonNegativeInt = 256
    """Updates begin once the buffer holds more than this many transitions (Algorithm 1, line 8)."""
    double: bool = False
    dueling: bool = False
    replay: Literal["uniform", "prioritized"] = "uniform"
    per_alpha: NonNegativeFloat = 0.6
    per_beta: UnitFloat = 0.4
    per_beta_final: UnitFloat | None = None
    """Anneal beta linearly to this value over `per_beta_episodes` episodes; None keeps beta fixed (the paper)."""
    per_beta_episodes: PositiveInt = 500
    per_eps: PositiveFloat = 1e-5
    exploration: Literal["epsilon", "hybrid"] = "epsilon"
    """'epsilon': epsilon-greedy; 'hybrid': Eq. 8, epsilon-uniform else softmax(Q / tau)."""
    eps_start: UnitFloat = 1.0
    eps_decay: UnitFloat = 0.995
    eps_min: UnitFloat = 0.2
    eps_floor_episodes: NonNegativeInt = 100
    eps_final: UnitFloat = 0.0
    eps_decay_unit: Literal["episode", "step"] = "episode"
    """Apply Eq. 9 after every episode (Algorithm 1, line 13) or after every env step (the reading under which the
    0.2 floor of the first 100 episodes binds: 0.995^100 = 0.61 per episode never reaches it)."""
    tau_start: PositiveFloat = 0.1
    """The paper gives no tau_0; 0.1 measured best (paper-10, 500 episodes: 0.61 vs 0.33 completion for 1.0)."""
    tau_window: PositiveInt = 10
    tau_down: PositiveFloat = 0.95
    tau_up: PositiveFloat = 1.05
    tau_min: PositiveFloat = 0.1
    tau_max: PositiveFloat = 1.0
    mask_blocked: bool = False
    """Beyond the paper: never choose a move the state shows as blocked (E_i = -1), when acting and in the
    bootstrap max (an untrained masked action's Q would otherwise poison the target, DESIGN.md)."""

    def __post_init__(self) -> None:
        """Rules across fields (each field's own range is in its annotation, `agv_mujoco.typed_config`)."""
        if self.batch_size > self.buffer_size:
            raise ValueError(f"batch_size {self.batch_size} exceeds buffer_size {self.buffer_size}")
        if self.learning_starts >= self.buffer_size:
            raise ValueError(f"learning_starts {self.learning_starts} must be below buffer_size {self.buffer_size}, "
                             "or updates never start")

    def to_dict(self) -> dict:
        d = asdict(self)
        d["hidden"] = list(self.hidden)
        return d

    @classmethod
    def from_dict(cls, data: dict) -> DQNConfig:
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise ValueError(f"unknown learner options: {', '.join(unknown)}")
        data = dict(data)
        if "hidden" in data:
            data["hidden"] = tuple(data["hidden"])
        return cls(**data)


def allowed_actions(obs: np.ndarray) -> np.ndarray:
    """Actions whose neighbour (E_0..E_3 = obs[2:6], action order) is not an obstacle; works for batches too."""
    return obs[..., 2:6] != -1


class DQNLearner:
    """Acts, stores transitions, and learns: `act` -> env.step -> `observe` ... `end_episode`."""

    def __init__(self, config: DQNConfig, obs_dim: int, n_actions: int, seed: int) -> None:
        configure_cpu()
        self.config = config
        self.rng = np.random.default_rng(seed)
        self.spec = NetSpec(obs_dim, tuple(config.hidden), n_actions, config.dueling)
        self.online = QNetwork(self.spec, init_params(self.spec, self.rng))
        self.target = QNetwork(self.spec, self.online.params.copy())
        self.grad = np.zeros_like(self.online.params)
        self.optimizer = Adam(self.spec.n_params, lr=config.lr)
        if config.replay == "prioritized":
            self.buffer: UniformReplay = PrioritizedReplay(config.buffer_size, obs_dim, config.per_alpha,
                                                           config.per_beta, config.per_eps)
        else:
            self.buffer = UniformReplay(config.buffer_size, obs_dim)
        self.epsilon = EpsilonSchedule(config.eps_start, config.eps_decay, config.eps_min,
                                       config.eps_floor_episodes, config.eps_final)
        self.temperature = AdaptiveTemperature(config.tau_start, config.tau_window, config.tau_down,
                                               config.tau_up, config.tau_min, config.tau_max)
        self.updates = 0
        self.episodes = 0
        self._rows = np.arange(config.batch_size)

    @property
    def tau(self) -> float | None:
        """The Boltzmann temperature in use, None for epsilon-greedy."""
        return self.temperature.value if self.config.exploration == "hybrid" else None

    def act(self, obs: np.ndarray) -> tuple[int, np.ndarray]:
        """The behaviour policy's action and the Q-values it was chosen from."""
        q = self.online.q_values(obs)
        allowed = allowed_actions(obs) if self.config.mask_blocked else None
        action = select_action(q, self.rng, self.epsilon.value, self.tau, allowed)
        if self.config.eps_decay_unit == "step":
            self.epsilon.decay_once(self.episodes)
        return action, q

    def observe(self, obs: np.ndarray, action: int, reward: float, next_obs: np.ndarray,
                terminated: bool) -> float | None:
        """Store the transition and, once the buffer is warm, run one update; returns its loss or None."""
        self.buffer.add(obs, action, reward, next_obs, terminated)
        if len(self.buffer) <= self.config.learning_starts:
            return None
        return self.update(self.buffer.sample(self.config.batch_size, self.rng))

    def targets(self, batch: Batch) -> np.ndarray:
        """y = r + gamma (1 - done) Q_target(s', a*), a* from the target (vanilla) or online (double) network."""
        q_next = self.target.q_values(batch.next_obs)
        chooser = self.online.q_values(batch.next_obs) if self.config.double else q_next
        if self.config.mask_blocked:
            chooser = np.where(allowed_actions(batch.next_obs), chooser, -np.inf)
        best = np.argmax(chooser, axis=1)
        bootstrap = q_next[np.arange(len(best)), best]
        return (batch.rewards + self.config.gamma * (1.0 - batch.dones) * bootstrap).astype(DTYPE)

    def update(self, batch: Batch) -> float:
        """One Adam step on the importance-weighted squared TD error (Eq. 11), returning the loss; syncs the
        target network every `target_sync` updates."""
        y = self.targets(batch)
        q, inputs = self.online.forward(batch.obs)
        rows = self._rows[:len(y)]
        td = q[rows, batch.actions] - y
        grad_q = np.zeros_like(q)
        grad_q[rows, batch.actions] = (2.0 / len(y)) * batch.weights * td
        self.online.backward(grad_q, inputs, self.grad)
        self.optimizer.step(self.online.params, self.grad)
        self.buffer.update_priorities(batch.indices, td)
        self.updates += 1
        if self.updates % self.config.target_sync == 0:
            self.target.params[...] = self.online.params
        return float(np.mean(batch.weights * td * td))

    def end_episode(self, episode_return: float) -> None:
        """Algorithm 1, lines 12-13: adapt tau (Eq. 10), decay epsilon (Eq. 9), anneal beta when asked."""
        self.temperature.end_episode(episode_return)
        if self.config.eps_decay_unit == "episode":
            self.epsilon.decay_once(self.episodes)
        self.episodes += 1
        c = self.config
        if c.per_beta_final is not None and isinstance(self.buffer, PrioritizedReplay):
            progress = min(1.0, self.episodes / c.per_beta_episodes)
            self.buffer.beta = c.per_beta + progress * (c.per_beta_final - c.per_beta)

    # -- checkpoints -----------------------------------------------------------------------------------------------
    def state(self) -> dict:
        """Everything needed to resume bit-for-bit: weights, optimizer, buffer, schedules, counters, rng."""
        return {
            "online": self.online.params.copy(), "target": self.target.params.copy(),
            "optimizer": self.optimizer.state(), "buffer": self.buffer.state(),
            "epsilon": self.epsilon.value, "temperature": self.temperature.state(),
            "updates": self.updates, "episodes": self.episodes, "rng": self.rng.bit_generator.state,
            "beta": getattr(self.buffer, "beta", None),
        }

    def load_state(self, state: dict) -> None:
        self.online.params[...] = state["online"]
        self.target.params[...] = state["target"]
        self.optimizer.load_state(state["optimizer"])
        self.buffer.load_state(state["buffer"])
        self.epsilon.value = float(state["epsilon"])
        self.temperature.load_state(state["temperature"])
        self.updates = int(state["updates"])
        self.episodes = int(state["episodes"])
        self.rng.bit_generator.state = state["rng"]
        if state.get("beta") is not None:
            self.buffer.beta = float(state["beta"])
