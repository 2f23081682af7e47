"""One DQN learner; DQN, Double DQN, Dueling DQN, PER DQN and B-PER DQN are configurations of it (`presets`).

The update is Eq. 11 with the target of Eq. 12 (or its double-DQN form), weighted by the PER importance weights:
    L = mean_i w_i (y_i - Q(s_i, a_i))^2,   y_i = r_i + gamma (1 - done_i) Q_target(s'_i, a*_i)
with a*_i = argmax_a Q_target(s'_i, a) (vanilla) or argmax_a Q_online(s'_i, a) (double).  Only `terminated`
stops the bootstrap; a truncation at the episode cap is not a property of the state.

The learner holds K independent *members* (seeds) and N envs per member.  Their networks are one `QNetwork` with a
member axis, updated by one `torch.optim.Adam` step on the sum of the members' losses; since Adam is elementwise
and no operation mixes members, member k's parameters move exactly as if it trained alone, provided every member of
the batch takes the same number of updates (Adam's bias correction uses one step count per parameter tensor).
Members that step their envs in lockstep do; `sync_key` tells which members can share a batch after a resume.  Each
member keeps its own replay buffer, exploration schedule, temperature and NumPy RNG.  K = 1, N = 1 is a single run.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass, fields
from typing import Literal

import numpy as np
import torch

from agv_mujoco.agents.exploration import AdaptiveTemperature, EpsilonSchedule, select_actions
from agv_mujoco.agents.layers import LANES
from agv_mujoco.agents.network import NetSpec, QNetwork
from agv_mujoco.agents.replay import MemberBuffer, MemberReplay, ReplaySpec
from agv_mujoco.agents.runtime import configure_cpu, flush_denormals
from agv_mujoco.core.typed_config import (
    LayerSizes,
    NonNegativeFloat,
    NonNegativeInt,
    PositiveFloat,
    PositiveInt,
    UnitFloat,
)


@dataclass(frozen=True)
class DQNConfig:
    """Learner settings; defaults are Table 1 and the reading of Eqs. 5, 8-10 in docs/explanation/learner.md)."""

    algo: str = "dqn"
    gamma: UnitFloat = 0.99
    lr: PositiveFloat = 1e-3
    hidden: LayerSizes = (128, 128, 128)
    encoder: str = "flat"
    """The observation encoder in front of the MLP (`agv_mujoco.agents.encoders.ENCODERS`)."""
    batch_size: PositiveInt = 32
    target_sync: PositiveInt = 100
    """Copy the online weights to the target network every this many updates."""
    buffer_size: PositiveInt = 2000
    learning_starts: NonNegativeInt = 256
    """Updates begin once the buffer holds more than this many transitions (Algorithm 1, line 8)."""
    train_freq: PositiveInt = 1
    """Update every this many env steps (vector steps with several envs) ..."""
    gradient_steps: PositiveInt = 1
    """... taking this many gradient steps each time (the paper: one update per step)."""
    loss: Literal["mse", "huber"] = "mse"
    """'mse': Eq. 11; 'huber': smooth L1 with `huber_delta` (what most DQN code uses since Mnih et al. 2015)."""
    huber_delta: PositiveFloat = 1.0
    max_grad_norm: PositiveFloat | None = None
    """Clip each member's gradient to this L2 norm before the Adam step; None (the paper): no clipping."""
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
    """Beyond the paper: never choose a move the env's action mask shows as blocked (``info["action_mask"]``, what
    the paper's state shows as E_i = -1), when acting and in the bootstrap max, for which the replay keeps each
    next state's mask (an untrained masked action's Q would otherwise poison the target, measured)."""

    def __post_init__(self) -> None:
        """Rules across fields (each field's own range is in its annotation, `agv_mujoco.core.typed_config`)."""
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

    def net_spec(self, obs_dim: int, n_actions: int) -> NetSpec:
        return NetSpec(int(obs_dim), tuple(self.hidden), int(n_actions), self.dueling, self.encoder)


BATCH_FIELDS = ("hidden", "encoder", "dueling", "lr", "batch_size", "target_sync", "learning_starts", "train_freq",
                "gradient_steps", "loss", "huber_delta", "max_grad_norm")
"""Settings every member of one batched learner shares (network shape, optimizer, update schedule); all other
fields may differ per member, so runs of several algorithms can share a batch."""


class Member:
    """One seed's own learning state: config, RNG, replay buffer, epsilon schedule, temperature, counters."""

    def __init__(self, config: DQNConfig, seed: int, buffer: MemberBuffer) -> None:
        self.config, self.seed = config, seed
        self.rng = np.random.default_rng(seed)
        self.buffer = buffer
        """The member's row of the learner's `MemberReplay`."""
        self.epsilon = EpsilonSchedule(config.eps_start, config.eps_decay, config.eps_min,
                                       config.eps_floor_episodes, config.eps_final)
        self.temperature = AdaptiveTemperature(config.tau_start, config.tau_window, config.tau_down,
                                               config.tau_up, config.tau_min, config.tau_max)
        self.updates = 0
        self.episodes = 0
        self.ticks = 0
        """Env steps (vector steps) observed; with `train_freq` it decides when the member updates."""
        self.active = True
        """False once the member's run is over: it no longer acts, stores or learns."""

    @property
    def tau(self) -> float | None:
        """The Boltzmann temperature in use, None for epsilon-greedy."""
        return self.temperature.value if self.config.exploration == "hybrid" else None

    @property
    def warm(self) -> bool:
        return len(self.buffer) > self.config.learning_starts

    def end_episode(self, episode_return: float) -> None:
        """Algorithm 1, lines 12-13: adapt tau (Eq. 10), decay epsilon (Eq. 9), anneal beta when asked."""
        self.temperature.end_episode(episode_return)
        if self.config.eps_decay_unit == "episode":
            self.epsilon.decay_once(self.episodes)
        self.episodes += 1
        c = self.config
        if c.per_beta_final is not None and c.replay == "prioritized":
            progress = min(1.0, self.episodes / c.per_beta_episodes)
            self.buffer.beta = c.per_beta + progress * (c.per_beta_final - c.per_beta)


class DQNLearner:
    """K members acting on N envs each: `act` -> envs step -> `observe` ... `end_episode(k, return)`.

    Arrays are member-major: observations ``[K, N, obs_dim]``, actions/rewards/flags ``[K, N]``.
    """

    def __init__(self, config: DQNConfig | Sequence[DQNConfig], obs_dim: int, n_actions: int,
                 seeds: int | Sequence[int] = 0) -> None:
        configure_cpu()
        seeds = [seeds] if isinstance(seeds, int) else [int(s) for s in seeds]
        configs = [config] * len(seeds) if isinstance(config, DQNConfig) else list(config)
        if len(configs) != len(seeds):
            raise ValueError(f"{len(configs)} configs for {len(seeds)} seeds")
        for name in BATCH_FIELDS:
            values = {repr(getattr(c, name)) for c in configs}
            if len(values) > 1:
                raise ValueError(f"members of one batch must share {name!r}, got {', '.join(sorted(values))}")
        self.config = shared = configs[0]
        self.spec = shared.net_spec(obs_dim, n_actions)
        self.replay = MemberReplay([replay_spec(c) for c in configs], obs_dim, n_actions)
        self.members = [Member(c, s, MemberBuffer(self.replay, k))
                        for k, (c, s) in enumerate(zip(configs, seeds, strict=True))]
        self.online = QNetwork(self.spec, len(seeds), seeds)
        self.target = QNetwork(self.spec, len(seeds), seeds)
        self.target.load_state_dict(self.online.state_dict())
        self.target.requires_grad_(False)
        self.optimizer = _adam(self.online, shared.lr)
        self._parameters = list(self.online.parameters())
        column = (len(seeds), 1, 1)
        self._gamma = torch.tensor([c.gamma for c in configs], dtype=torch.float32).view(len(seeds), 1)
        self._double = torch.tensor([c.double for c in configs]).view(column)
        self._mask = torch.tensor([c.mask_blocked for c in configs]).view(column)
        self._any_double, self._any_mask = bool(self._double.any()), bool(self._mask.any())
        self._batch: dict[str, np.ndarray] | None = None
        self._batch_tensors: dict[str, torch.Tensor] = {}

    @property
    def k(self) -> int:
        return len(self.members)

    @property
    def needs_masks(self) -> bool:
        """Whether a member masks blocked moves, so `act` and `observe` need the envs' action masks."""
        return self._any_mask

    def q_values(self, obs: np.ndarray) -> np.ndarray:
        """Q of every member for its own observations ``[K, N, obs_dim] -> [K, N, n_actions]``."""
        with torch.no_grad(), flush_denormals():
            return self.online(torch.from_numpy(np.ascontiguousarray(obs, dtype=np.float32))).numpy()

    def act(self, obs: np.ndarray, masks: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """The behaviour policy's actions ``[K, N]`` and the Q-values ``[K, N, A]`` they were chosen from, in one
        forward pass for all members; an inactive member's actions are 0 and draw nothing from its RNG.  `masks`
        ``[K, N, A]`` bool are the envs' action masks (``info["action_mask"]``), needed when a member masks
        blocked moves (`DQNConfig.mask_blocked`)."""
        q = self.q_values(obs)
        n = obs.shape[1]
        rows = [(k, i) for k, m in enumerate(self.members) if m.active for i in range(n)]
        rngs, epsilons, taus = [], [], []
        for k, _ in rows:  # a member's epsilon as each of its env slots chooses (a per-step schedule decays between)
            m = self.members[k]
            rngs.append(m.rng)
            epsilons.append(m.epsilon.value)
            taus.append(m.tau)
            if m.config.eps_decay_unit == "step":
                m.epsilon.decay_once(m.episodes)
        actions = np.zeros(obs.shape[:2], dtype=np.int64)
        if rows:
            members, slots = np.array(rows).T
            allowed = None
            if self._any_mask:  # a member that does not mask allows every action
                allowed = self._need_masks(masks)[members, slots] | ~self._mask.numpy()[members, 0]
            actions[members, slots] = select_actions(q[members, slots], rngs, epsilons, taus, allowed)
        return actions, q

    def observe(self, obs: np.ndarray, actions: np.ndarray, rewards: np.ndarray, next_obs: np.ndarray,
                terminated: np.ndarray, next_masks: np.ndarray | None = None) -> np.ndarray | None:
        """Store every active member's N transitions and, when the members are warm and `train_freq` says so, run
        `gradient_steps` updates; returns the last update's loss per member (nan where inactive) or None.
        `next_masks` ``[K, N, A]``: the next states' action masks (an ended episode's last state's), kept for the
        bootstrap target when a member masks blocked moves."""
        rows = self._active_rows()
        if self._any_mask:
            next_masks = self._need_masks(next_masks)
        for i in range(obs.shape[1]):  # env slot by env slot: a member's transitions go in in slot order
            self.replay.add(rows, obs[:, i], actions[:, i], rewards[:, i], next_obs[:, i], terminated[:, i],
                            None if next_masks is None else next_masks[:, i])
        for k in rows.tolist():
            self.members[k].ticks += 1
        learning = [m for m in self.members if m.active and m.warm and m.ticks % m.config.train_freq == 0]
        if not learning:
            return None
        if len(learning) != sum(m.active for m in self.members):
            raise RuntimeError("active members disagree on when to update; batch only members with one sync_key")
        loss = None
        for _ in range(self.config.gradient_steps):
            loss = self.update()
        return loss

    def _need_masks(self, masks: np.ndarray | None) -> np.ndarray:
        """The envs' masks as bool (they come as gymnasium's int8), or ValueError when a member needs them."""
        if masks is None:
            raise ValueError("a member masks blocked moves (mask_blocked): pass the envs' action masks "
                             "(info['action_mask'])")
        return np.asarray(masks, dtype=bool)

    def _active_rows(self) -> np.ndarray:
        return np.array([k for k, m in enumerate(self.members) if m.active], dtype=np.int64)

    def sample(self) -> tuple[dict[str, torch.Tensor], tuple[np.ndarray, np.ndarray]]:
        """One mini-batch per member, member-major ``[K, B, ...]``, and where it came from: the active members and
        their replay slots ``[len(rows), B]`` (for the priority updates); an inactive member's slice is zeros with
        weight 0.  The arrays are reused from update to update (the replay writes them in place), and the tensors
        share their memory."""
        c, k = self.config, self.k
        if self._batch is None:
            self._batch = {"obs": np.zeros((k, c.batch_size, self.spec.obs_dim), np.float32),
                           "actions": np.zeros((k, c.batch_size), np.int64),
                           "rewards": np.zeros((k, c.batch_size), np.float32),
                           "next_obs": np.zeros((k, c.batch_size, self.spec.obs_dim), np.float32),
                           "dones": np.zeros((k, c.batch_size), np.float32),
                           "weights": np.zeros((k, c.batch_size), np.float32)}
            if self.replay.masks:
                self._batch["next_masks"] = np.ones((k, c.batch_size, self.spec.n_actions), bool)
            self._batch_tensors = {key: torch.from_numpy(a) for key, a in self._batch.items()}
        rows = self._active_rows()
        if len(rows) < k:
            for array in self._batch.values():
                array[...] = 0
        slots = self.replay.sample(rows, c.batch_size, [self.members[r].rng for r in rows.tolist()], self._batch)
        return self._batch_tensors, (rows, slots)

    def targets(self, batch: dict[str, torch.Tensor]) -> torch.Tensor:
        """y = r + gamma (1 - done) Q_target(s', a*), a* from the target (vanilla) or online (double) network,
        per member ``[K, B]``."""
        with torch.no_grad():
            next_obs = batch["next_obs"]
            q_next = self.target(next_obs)
            if self._any_double or self._any_mask:
                chooser = torch.where(self._double, self.online(next_obs), q_next) if self._any_double else q_next
                if self._any_mask:
                    blocked = ~batch["next_masks"] & self._mask
                    chooser = chooser.masked_fill(blocked, -torch.inf)
                bootstrap = q_next.gather(2, chooser.argmax(dim=2, keepdim=True)).squeeze(2)
            else:  # the target network both chooses and values a*: its max, the same number in fewer tensor calls
                bootstrap = q_next.amax(dim=2)
            return batch["rewards"] + self._gamma * (1.0 - batch["dones"]) * bootstrap

    def update(self, batch: dict[str, torch.Tensor] | None = None) -> np.ndarray:
        """One Adam step on every member's importance-weighted TD loss (Eq. 11), summed over members, on `batch`
        (default: one sampled from each member's buffer, whose priorities it then updates); returns the loss per
        member (nan where inactive).  Syncs the target networks every `target_sync` updates."""
        c = self.config
        drawn: tuple[np.ndarray, np.ndarray] | None = None
        if batch is None:
            batch, drawn = self.sample()
        with flush_denormals():
            y = self.targets(batch)
            q = self.online(batch["obs"]).gather(2, batch["actions"].unsqueeze(2)).squeeze(2)
            td_error = q - y
            if c.loss == "huber":
                per_sample = torch.nn.functional.huber_loss(q, y, reduction="none", delta=c.huber_delta)
            else:
                per_sample = td_error.square()
            member_loss = (batch["weights"] * per_sample).mean(dim=1)
            for p in self._parameters:
                p.grad = None
            member_loss.sum().backward()
            if c.max_grad_norm is not None:
                self._clip_gradients(c.max_grad_norm)
            self.optimizer.step()
        losses = member_loss.detach().numpy().astype(float)
        if drawn is not None:
            rows, slots = drawn
            self.replay.update_priorities(rows, slots, td_error.detach().numpy()[rows])
        for k, m in enumerate(self.members):
            if m.active:
                m.updates += 1
            else:
                losses[k] = float("nan")
        updates = max(m.updates for m in self.members)
        if updates % c.target_sync == 0:
            self.target.load_state_dict(self.online.state_dict())
        return losses

    def _clip_gradients(self, max_norm: float) -> None:
        """`torch.nn.utils.clip_grad_norm_` applied to each member on its own (norms never mix members)."""
        grads = [p.grad for p in self._parameters if p.grad is not None]
        norms = torch.stack([g.flatten(1).square().sum(dim=1) for g in grads]).sum(dim=0).sqrt()
        scale = (max_norm / (norms + 1e-6)).clamp(max=1.0)
        for g in grads:
            g.mul_(scale.view(-1, *([1] * (g.dim() - 1))))

    def end_episode(self, k: int, episode_return: float) -> None:
        self.members[k].end_episode(episode_return)

    # -- per-member checkpoints ------------------------------------------------------------------------------------
    def sync_key(self, k: int) -> tuple[int, int, int]:
        """Members with equal keys update on the same env steps from now on, so they may share one batch."""
        m = self.members[k]
        return m.updates, m.ticks % m.config.train_freq, min(len(m.buffer), m.config.learning_starts + 1)

    def member_state(self, k: int) -> dict:
        """Everything member k needs to resume bit-for-bit: weights, its slice of Adam's moments (both in the plain
        module's layout, `QNetwork.member_state_dict`), buffer, schedules, counters, RNG."""
        m = self.members[k]
        moments: dict[str, dict[str, torch.Tensor]] = {"exp_avg": {}, "exp_avg_sq": {}}
        for name, p, view in self.online.plain_parameters():
            state = self._optimizer_state(p)
            for key in moments:
                moment = state[key] if key in state else torch.zeros_like(p)
                moments[key][name] = view(moment, k).contiguous().clone()
        return {
            "online": self.online.member_state_dict(k), "target": self.target.member_state_dict(k),
            "optimizer": moments, "buffer": m.buffer.state(), "epsilon": m.epsilon.value,
            "temperature": m.temperature.state(), "updates": m.updates, "episodes": m.episodes, "ticks": m.ticks,
            "rng": m.rng.bit_generator.state, "beta": m.buffer.beta if m.config.replay == "prioritized" else None,
        }

    def load_member_state(self, k: int, state: dict) -> None:
        m = self.members[k]
        self.online.load_member_state_dict(k, _tensors(state["online"]))
        self.target.load_member_state_dict(k, _tensors(state["target"]))
        m.buffer.load_state(state["buffer"])
        m.epsilon.value = float(state["epsilon"])
        m.temperature.load_state(state["temperature"])
        m.updates, m.episodes, m.ticks = int(state["updates"]), int(state["episodes"]), int(state["ticks"])
        m.rng.bit_generator.state = state["rng"]
        if state.get("beta") is not None:
            m.buffer.beta = float(state["beta"])
        steps = {mm.updates for mm in self.members if mm.updates}
        if len(steps) > 1:
            raise ValueError(f"members of one batch must have taken the same number of updates, got {sorted(steps)}")
        if m.updates == 0:
            return  # a member that never updated has no Adam moments to restore
        with torch.no_grad():
            for name, p, view in self.online.plain_parameters():
                opt_state = self._optimizer_state(p)
                if not opt_state:
                    opt_state.update(step=torch.tensor(0.0), exp_avg=torch.zeros_like(p),
                                     exp_avg_sq=torch.zeros_like(p))
                opt_state["step"].fill_(float(m.updates))
                for key in ("exp_avg", "exp_avg_sq"):
                    view(opt_state[key], k).copy_(torch.as_tensor(state["optimizer"][key][name]))

    def _optimizer_state(self, p: torch.nn.Parameter) -> dict:
        return self.optimizer.state[p]


FUSED_ALIGNMENT = LANES
"""Fused Adam runs SIMD lanes over the whole tensor and a scalar loop over its last numel % lanes elements, and the
two round differently (measured: an unpadded 4-element head bias drifted apart after ~20 episodes).  A member's
elements go through the same path for any K only when its slice fills whole lanes, so only such parameters get the
fused kernel.  `MemberLinear` pads its bias to whole lanes, so in the default networks that is every parameter; a
layer whose weight does not fill them (e.g. 6 inputs x 10 units) falls back to single-tensor Adam."""


def replay_spec(config: DQNConfig) -> ReplaySpec:
    """A member's replay buffer as its config asks for it."""
    return ReplaySpec(config.buffer_size, config.replay == "prioritized", config.per_alpha, config.per_beta,
                      config.per_eps, config.mask_blocked)


def _adam(network: QNetwork, lr: float) -> torch.optim.Adam:
    """One torch.optim.Adam, fused where that is exact per member (`FUSED_ALIGNMENT`), single-tensor for the rest, in
    two parameter groups of one optimizer.  The same update rule and a member's result never depends on K.  Why one
    optimizer and the fused kernel everywhere it can: at K = 1 Adam's Python overhead is most of its cost (one step
    of the paper's network, measured: fused for all 86 us, fused + a foreach optimizer for one 4-element bias 571 us;
    `python scripts/bench/bench_train.py` shows the whole effect)."""
    aligned, rest = [], []
    for p in network.parameters():
        (aligned if p[0].numel() % FUSED_ALIGNMENT == 0 else rest).append(p)
    groups = [{"params": params, **kind} for params, kind in ((aligned, {"fused": True, "foreach": False}),
                                                               (rest, {"fused": False, "foreach": False})) if params]
    return torch.optim.Adam(groups, lr=lr)


def _tensors(state: dict) -> dict[str, torch.Tensor]:
    return {name: torch.as_tensor(value) for name, value in state.items()}
