"""`GridVectorEnv`: N grid-world AGV envs as one gymnasium `VectorEnv`, stepped as NumPy arrays in one call.

It is `AGVEnv` on the grid world N times over, not an approximation of it: the episode draws (`env.episode_layout`),
the MDP (`envs.mdp`, whose functions run on arrays as well as on numbers) and the moves (`VectorGridWorld`) are
the ones `AGVEnv` uses, and `tests/test_vector_env.py` replays action sequences through both and compares every
observation, reward, flag and info field.  Sub-env i reset with seed s behaves exactly like `AGVEnv` reset with seed
s + i (gymnasium's convention for vector seeds).

    envs = gymnasium.make_vec("agv_mujoco/GridAGV-v0", num_envs=64, map="random:10x10", task="random")

Maps of different sizes (a folder of maps, or a generator) share one obstacle-padded canvas: see `VectorGridWorld`.

Autoreset: gymnasium's three modes (`autoreset_mode=`, declared in `metadata["autoreset_mode"]`):
- ``NEXT_STEP`` (default, gymnasium's default): the step after an episode ends resets that sub-env, ignores its
  action and returns reward 0, no flags;
- ``SAME_STEP``: the ending step resets it at once; ``info["final_obs"]`` (N, D) float32 and ``info["final_info"]``
  hold the last observation and info of the sub-envs flagged in ``info["_final_obs"]``;
- ``DISABLED``: the caller resets with ``reset(options={"reset_mask": mask})``.

``reset(options=...)`` takes ``reset_mask`` (bool (N,): reset only these; all by default), ``layouts`` (one
`Layout` per sub-env being reset, in order: use these episodes instead of drawing them, as batched evaluation does)
and ``max_steps`` (one cap per sub-env being reset, in order: the evaluation's cap, `runs.evaluation`).

The grid's pose error model (`MDPConfig.pose_error`) is `AGVEnv`'s only: this env refuses it.

``info`` holds, per sub-env (arrays with a leading N axis, each key with gymnasium's ``_key`` mask): ``cell``,
``goal``, ``start`` (N, 2), ``step``, ``optimal_length``, ``collisions``, ``success``, ``action_mask`` (N, 4) bool (the
moves not sensed as blocked; also `action_masks()`) and after a step ``blocked`` and ``reward_terms`` (an
`mdp.RewardTerms` of arrays), as `AGVEnv`'s info.  There is no ``path``: a path list per sub-env
would cost a Python append per env and step; callers that want paths keep the cells (batched evaluation does).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from agv_mujoco.envs import mdp
from agv_mujoco.envs.agv_env import TASK_MODES, TaskMode, episode_layout
from agv_mujoco.envs.memory import EpisodeMemory
from agv_mujoco.maps.layout import N_ACTIONS, Layout
from agv_mujoco.maps.planning import UNREACHABLE, distance_field
from agv_mujoco.maps.specs import LayoutSource, resolve
from agv_mujoco.worlds.grid import grid_scan
from agv_mujoco.worlds.vector_grid import VectorGridWorld


class GoalDistances:
    """Each sub-env's shortest-path distances to its goal (`planning.distance_field`), padded to one array, read
    like one env's field: ``distances[(rows, cols)]`` with (N,) arrays gives each sub-env's value at its cell (what
    `mdp.reward` reads for the geodesic r1)."""

    def __init__(self, n: int) -> None:
        self._fields = np.full((n, 1, 1), UNREACHABLE, dtype=np.int32)
        self._index = np.arange(n)

    def store(self, i: int, field: np.ndarray) -> None:
        rows, cols = field.shape
        if rows > self._fields.shape[1] or cols > self._fields.shape[2]:
            grown = np.full((len(self._index), max(rows, self._fields.shape[1]), max(cols, self._fields.shape[2])),
                            UNREACHABLE, dtype=np.int32)
            grown[:, : self._fields.shape[1], : self._fields.shape[2]] = self._fields
            self._fields = grown
        self._fields[i] = UNREACHABLE
        self._fields[i, :rows, :cols] = field

    def __getitem__(self, cell: tuple[np.ndarray, np.ndarray]) -> np.ndarray:
        return self._fields[self._index, cell[0], cell[1]]


class GridVectorEnv(VectorEnv):
    """N grid-world AGV envs stepped together; the arguments are `AGVEnv`'s (grid world only) plus `num_envs` and
    `autoreset_mode`."""

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}

    def __init__(
        self,
        num_envs: int = 8,
        map: str | Layout | LayoutSource = "paper-10",
        mdp_config: mdp.MDPConfig | None = None,
        task: TaskMode = "fixed",
        autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
        world: str = "grid",
        render_mode: str | None = None,
    ) -> None:
        if world != "grid":
            raise ValueError(
                f"GridVectorEnv steps grid worlds only, got world={world!r}; for the physical world use "
                "gymnasium.vector.SyncVectorEnv over AGVEnv"
            )
        if render_mode is not None:
            raise ValueError(f"GridVectorEnv does not render (render_mode={render_mode!r}); use AGVEnv to watch")
        if task not in TASK_MODES:
            raise ValueError(f"task must be 'fixed' or 'random', got {task!r}")
        if not isinstance(num_envs, int | np.integer) or num_envs < 1:
            raise ValueError(f"num_envs must be a positive integer, got {num_envs!r}")
        self.num_envs = int(num_envs)
        self.autoreset_mode = AutoresetMode(autoreset_mode)
        self.metadata = {**type(self).metadata, "autoreset_mode": self.autoreset_mode}
        self.source = resolve(map)
        if self.source.dynamic is not None:
            raise ValueError(f"GridVectorEnv has no moving obstacles ({self.source.spec}); use AGVEnv, or "
                             "gymnasium.vector.SyncVectorEnv over AGVEnvs")
        self.config = mdp_config or mdp.MDPConfig()
        if self.config.grid_errors:
            raise ValueError("GridVectorEnv has no pose error model (MDPConfig.pose_error, heading_error_deg); "
                             "use AGVEnv")
        self.task = task
        self.render_mode = None
        self.single_observation_space = gym.spaces.Box(
            -1.0, 1.0, shape=(mdp.observation_dim(self.config),), dtype=np.float32
        )
        self.single_action_space = gym.spaces.Discrete(N_ACTIONS)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)

        n = self.num_envs
        self.world = VectorGridWorld(n)
        self.layouts: list[Layout] = [self.source.sample(np.random.default_rng(0))] * n
        self._rngs: list[np.random.Generator | None] = [None] * n
        self._rows, self._cols = np.zeros(n, dtype=np.int64), np.zeros(n, dtype=np.int64)
        self._goal = np.zeros((2, n), dtype=np.int64)
        self._start = np.zeros((2, n), dtype=np.int64)
        self._caps, self._optimal = np.zeros(n, dtype=np.int64), np.zeros(n, dtype=np.int64)
        self._goal_distances = GoalDistances(n)
        self._memories: list[EpisodeMemory | None] = [None] * n
        self._steps, self._collisions = np.zeros(n, dtype=np.int64), np.zeros(n, dtype=np.int64)
        self._ended = np.zeros(n, dtype=bool)
        self._all = np.ones(n, dtype=bool)
        self._all.setflags(write=False)
        self._sensed: tuple[np.ndarray, ...] = (np.zeros(n, dtype=np.int64),) * 4
        """Every sub-env's four neighbour values of the last observation, from which the action masks come."""
        for i in range(n):
            self._load(i, self.layouts[i], first=True)

    # -- episodes --------------------------------------------------------------------------------------------------
    def reset(self, *, seed: int | Sequence[int | None] | None = None, options: dict[str, Any] | None = None):
        """Reset every sub-env, or those of ``options["reset_mask"]``; see the module doc for `seed` and `options`."""
        options = dict(options or {})
        mask = np.asarray(options.pop("reset_mask", self._all))
        if mask.shape != (self.num_envs,) or mask.dtype != np.bool_:
            raise ValueError(f"options['reset_mask'] must be a bool array of shape ({self.num_envs},)")
        seeds = self._seeds(seed)
        indices = np.flatnonzero(mask)
        layouts = options.pop("layouts", None)
        caps = options.pop("max_steps", None)
        if options:
            raise ValueError(f"unknown reset options {sorted(options)}; GridVectorEnv takes reset_mask, layouts and "
                             "max_steps")
        for name, given in (("layouts", layouts), ("max_steps", caps)):
            if given is not None and len(given) != len(indices):
                raise ValueError(f"options[{name!r}] holds {len(given)} entries for {len(indices)} sub-envs to reset")
        for k, i in enumerate(indices):
            if seeds[i] is not None or self._rngs[i] is None:
                self._rngs[i], _ = seeding.np_random(seeds[i])
            self._load(i, episode_layout(self.source, self.task, self._rngs[i]) if layouts is None else layouts[k])
            if caps is not None:
                self._caps[i] = caps[k]
        self._ended[indices] = False
        return self._observe(), self._info()

    @property
    def sub_env_rngs(self) -> list[np.random.Generator]:
        """Each sub-env's episode generator (after the first reset): what a training checkpoint saves."""
        if any(rng is None for rng in self._rngs):
            raise RuntimeError("GridVectorEnv.sub_env_rngs before the first reset")
        return list(self._rngs)

    def draw_from(self, rngs: Sequence[np.random.Generator]) -> None:
        """Draw sub-env i's episodes from ``rngs[i]`` from now on, the generator object itself (not a copy): a
        batch of training runs shares each run's own env generator this way, so the run's checkpoint, which saves
        that generator, stays right (`agv_mujoco.runs.training`)."""
        if len(rngs) != self.num_envs:
            raise ValueError(f"draw_from needs num_envs={self.num_envs} generators, got {len(rngs)}")
        self._rngs = list(rngs)

    def _seeds(self, seed: int | Sequence[int | None] | None) -> list[int | None]:
        if seed is None:
            return [None] * self.num_envs
        if isinstance(seed, int | np.integer):
            return [int(seed) + i for i in range(self.num_envs)]
        seeds = list(seed)
        if len(seeds) != self.num_envs:
            raise ValueError(f"seed lists must hold num_envs={self.num_envs} seeds, got {len(seeds)}")
        return seeds

    def _load(self, i: int, layout: Layout, first: bool = False) -> None:
        if first or layout is not self.layouts[i]:  # a fixed map repeats its layout: search it once
            field = distance_field(layout.obstacles, layout.goal)
            self._optimal[i] = field[layout.start]
            if self.config.distance == "geodesic":
                self._goal_distances.store(i, field)
        self.layouts[i] = layout
        self.world.load(i, layout, layout.start)
        self._rows[i], self._cols[i] = layout.shape
        self._goal[:, i], self._start[:, i] = layout.goal, layout.start
        self._caps[i] = mdp.episode_cap(layout, self.config)
        self._steps[i] = self._collisions[i] = 0
        self._memories[i] = mdp.new_memory(layout.shape, self.config)

    # -- stepping --------------------------------------------------------------------------------------------------
    def step(self, actions):
        actions = np.asarray(actions)
        if actions.shape != (self.num_envs,) or not np.issubdtype(actions.dtype, np.integer):
            raise ValueError(f"actions must be {self.num_envs} integers, got shape {actions.shape} {actions.dtype}")
        if ((actions < 0) | (actions >= N_ACTIONS)).any():
            raise ValueError(f"actions must be 0..3 (up, down, left, right), got {actions}")
        restarting = self._ended if self.autoreset_mode == AutoresetMode.NEXT_STEP else None
        if restarting is not None and restarting.any():
            restarting = restarting.copy()
        previous = (self.world.row.copy(), self.world.col.copy())
        blocked = self.world.move(actions)
        self._steps += 1
        self._collisions += blocked
        cell, goal, shape = (self.world.row, self.world.col), (self._goal[0], self._goal[1]), (self._rows, self._cols)
        terms = mdp.reward(previous, cell, goal, blocked, self._steps, shape, self.config, self._goal_distances,
                           self._visited())
        terminated = mdp.terminated(cell, goal, blocked, self.config)
        truncated = mdp.truncated(self._steps, self._caps, terminated)
        reward = np.array(terms.total, dtype=np.float64)
        ended = terminated | truncated
        obs = self._observe()
        info = self._info()
        info["blocked"], info["_blocked"] = blocked, self._all
        info["reward_terms"], info["_reward_terms"] = terms, self._all
        if restarting is not None and restarting.any():
            obs, reward, terminated, truncated, ended = self._restart(
                restarting, obs, reward, terminated, truncated, ended, info
            )
        elif self.autoreset_mode == AutoresetMode.SAME_STEP and ended.any():
            obs = self._restart_same_step(ended, obs, info)
        self._ended = ended
        return obs, reward, terminated, truncated, info

    def _restart(
        self,
        restarting: np.ndarray,
        obs: np.ndarray,
        reward: np.ndarray,
        terminated: np.ndarray,
        truncated: np.ndarray,
        ended: np.ndarray,
        info: dict[str, Any],
    ):
        """NEXT_STEP autoreset: the sub-envs whose episode ended last step start a new one instead of moving."""
        reset_obs, reset_info = self.reset(options={"reset_mask": restarting})
        obs[restarting] = reset_obs[restarting]
        reward[restarting] = 0.0
        for flags in (terminated, truncated, ended, info["blocked"]):
            flags[restarting] = False
        for key in ("cell", "goal", "start", "step", "optimal_length", "collisions", "success", "action_mask"):
            info[key] = reset_info[key]
        info["_blocked"] = info["_reward_terms"] = ~restarting  # a sub-env that restarted made no move
        return obs, reward, terminated, truncated, ended

    def _restart_same_step(self, ended: np.ndarray, obs: np.ndarray, info: dict[str, Any]) -> np.ndarray:
        """SAME_STEP autoreset: the sub-envs that just ended start a new episode now; their last obs and info are
        kept under final_obs / final_info."""
        final_info = dict(info)
        reset_obs, reset_info = self.reset(options={"reset_mask": ended})
        info.update(reset_info)
        info["_blocked"] = info["_reward_terms"] = ~ended  # these now describe the new episode's first state
        info["final_obs"], info["_final_obs"] = obs.copy(), ended.copy()
        info["final_info"], info["_final_info"] = final_info, ended.copy()
        obs[ended] = reset_obs[ended]
        return obs

    # -- views -----------------------------------------------------------------------------------------------------
    def action_masks(self) -> np.ndarray:
        """Every sub-env's moves not sensed as blocked in its current state, (N, 4) bool (``info["action_mask"]``)."""
        return mdp.action_mask(self._sensed)

    def _observe(self) -> np.ndarray:
        self._sensed = self.world.sense()
        return mdp.observation(
            (self.world.row, self.world.col),
            (self._goal[0], self._goal[1]),
            (self._rows, self._cols),
            self._sensed,
            self.config,
            self._sensing() if self.config.senses_scan else None,
        )

    def _visited(self) -> np.ndarray | float:
        """Each sub-env's visit value of the cell it is in, before this step is recorded (the "memory" kind)."""
        if not self.config.remembers:
            return 0.0
        return np.array([memory.visit_value((int(r), int(c)))
                         for memory, r, c in zip(self._memories, self.world.row, self.world.col, strict=True)])

    def _sensing(self) -> np.ndarray:
        """The sensing block, env by env through the scalar functions (`grid_scan`, `sensing_features`, each
        sub-env's episode memory for the "memory" kind): the same numbers as AGVEnv's, at a Python call per sub-env;
        the "paper" kind and the extensions are vectorised."""
        config, blocks = self.config, []
        for i, layout in enumerate(self.layouts):
            cell = (int(self.world.row[i]), int(self.world.col[i]))
            scan = grid_scan(layout, cell, config.lidar_beams, config.lidar_range * layout.cell_size)
            blocks.append(mdp.sensing_features(cell, layout.goal, scan, layout.cell_size, layout.centre(cell), config,
                                               self._memories[i], int(self._steps[i])))
        return np.stack(blocks)

    def _info(self) -> dict[str, Any]:
        cell = np.stack([self.world.row, self.world.col], axis=1)
        goal = self._goal.T.copy()
        info = {
            "cell": cell,
            "goal": goal,
            "start": self._start.T.copy(),
            "step": self._steps.copy(),
            "optimal_length": self._optimal.copy(),
            "collisions": self._collisions.copy(),
            "success": (cell == goal).all(axis=1),
            "action_mask": self.action_masks(),
        }
        info.update({f"_{key}": self._all for key in list(info)})
        return info
