"""`AGVEnv`: the paper's MDP as a gymnasium environment over either world.

The env owns the episode (layout choice, task, step count, path, collisions) and asks `envs.mdp` for states and
rewards; the world only moves the AGV.  That split is what makes a grid-trained policy see the same MDP on the
physical AGV.  Registered as ``agv_mujoco/GridAGV-v0`` (grid) and ``agv_mujoco/MujocoAGV-v0`` (physics).
"""

from __future__ import annotations

from typing import Any, Literal

import gymnasium as gym
import numpy as np

from agv_mujoco.envs import mdp
from agv_mujoco.envs.memory import EpisodeMemory
from agv_mujoco.maps.drawing import ascii_map, top_down
from agv_mujoco.maps.generators import random_task
from agv_mujoco.maps.layout import N_ACTIONS, Cell, Layout
from agv_mujoco.maps.planning import UNREACHABLE, distance_field
from agv_mujoco.maps.specs import LayoutSource, resolve
from agv_mujoco.worlds import WAIT, World, make_world
from agv_mujoco.worlds.dynamic.events import StepEvents

TaskMode = Literal["fixed", "random"]
TASK_MODES: tuple[str, ...] = ("fixed", "random")


def episode_layout(source: LayoutSource, task: TaskMode, rng: np.random.Generator) -> Layout:
    """The layout and task of the next episode, drawn from `rng`: the source's next layout, with its own start and
    goal ("fixed") or a connected pair drawn among its free cells ("random").  Every env (`AGVEnv`, `GridVectorEnv`)
    and the batched evaluation draw episodes here, so one seed gives the same tasks whichever runs them."""
    layout = source.sample(rng)
    return random_task(layout, rng) if task == "random" else layout


class AGVEnv(gym.Env):
    """Observation Box(6,) float32 (Eq. 2), Discrete(4) actions (up, down, left, right), reward Eq. 3.

    Args:
        map: a map spec (`agv_mujoco.maps.specs`), a Layout or a LayoutSource; a generator spec or folder draws a new
            layout each episode.
        world: "grid" or "mujoco".
        mdp_config: reward and episode settings (`MDPConfig`).
        task: "fixed" keeps each layout's own start and goal (the paper); "random" draws both among free cells.
        render_mode: "ansi" (text map) or "rgb_array" (a top-down picture on the grid, the MuJoCo camera otherwise).
        world_options: keyword arguments for the world (the physics world's settings).

    `reset(options=...)` accepts "layout" (a Layout or map spec), "start" and "goal" cells, each overriding the
    episode's draw.  `max_steps` is the episode's cap (`mdp.episode_cap`); an evaluation may set it after `reset`
    to give every planner the same one (`runs.evaluation.evaluation_cap`).  `info` carries the cell the AGV
    believes it is in (`cell`: what it decides on, docs/explanation/localisation.md) and the one it is really in
    (`true_cell`), where the belief lies (`belief`: ok, off_map or in_shelf, and the episode's counts of the last
    two), the optimal length from the episode's start, the collisions so far, the path so far (true cells; a live
    list for the episode, copy it to keep a snapshot), whether the AGV is at the goal (`success`, the truth: the
    episode ends when the AGV believes it has arrived) and ``action_mask``, the actions allowed, int8 over the
    action space (1: the moves not sensed as blocked, `mdp.action_mask`; also `action_masks()`, the name
    sb3-contrib's maskable learners call), plus after a step the reward terms and, on the physical world, its own
    figures.

    A map spec with moving obstacles (``+dynamic:...``, `agv_mujoco.maps.dynamic`) puts people and forklifts in both
    worlds: the env then also takes action 4 (`WAIT`, stand still a step), adds Eq. 3's obstacle term r5
    (`mdp.with_obstacle_penalty`), and its info carries ``dynamic`` (the episode's contacts, near misses, closest
    approach and distance driven so far, `worlds.dynamic.events`).
    """

    metadata = {"render_modes": ["ansi", "rgb_array"], "render_fps": 4}

    def __init__(
        self,
        map: str | Layout | LayoutSource = "paper-10",
        world: str = "grid",
        mdp_config: mdp.MDPConfig | None = None,
        task: TaskMode = "fixed",
        render_mode: str | None = None,
        world_options: dict[str, Any] | None = None,
    ) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be one of {self.metadata['render_modes']}, got {render_mode!r}")
        if task not in TASK_MODES:
            raise ValueError(f"task must be 'fixed' or 'random', got {task!r}")
        self.source = resolve(map)
        self.world_name = world
        self.dynamic = self.source.dynamic
        self.config = mdp_config or mdp.MDPConfig()
        options = dict(world_options or {})
        if world == "grid":
            options = {**self.config.grid_errors, **options}
        self.world: World = make_world(world, dynamic=self.dynamic, **options)
        self.task = task
        self.render_mode = render_mode
        self.observation_space = gym.spaces.Box(-1.0, 1.0, shape=(mdp.observation_dim(self.config),),
                                                dtype=np.float32)
        self.action_space = gym.spaces.Discrete(N_ACTIONS + (self.dynamic is not None))  # WAIT with obstacles
        self.layout: Layout = self.source.sample(np.random.default_rng(0))
        self.max_steps = mdp.episode_cap(self.layout, self.config)
        self._cell: Cell = self.layout.start
        self._true_cell: Cell = self.layout.start
        self._beliefs = {"off_map": 0, "in_shelf": 0}
        self._steps = 0
        self._collisions = 0
        self._optimal: int | None = None
        self._goal_distances: np.ndarray | None = None
        self._path: list[Cell] = []
        self._memory = self._new_memory()
        self._events: StepEvents | None = None
        self._sensed: tuple = (0, 0, 0, 0)
        """The four neighbour values the last observation was built from: the action mask comes from the same
        reading (a noisy physical sensor is read once per step)."""

    def _new_memory(self) -> EpisodeMemory | None:
        decay = self.dynamic.memory_decay if self.dynamic is not None else 1.0
        return mdp.new_memory(self.layout.shape, self.config, decay)

    # -- episode ---------------------------------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        options = options or {}
        layout = options.get("layout")
        source = self.source if layout is None else resolve(layout)
        layout = episode_layout(source, self.task, self.np_random)
        if "start" in options or "goal" in options:
            start, goal = options.get("start", layout.start), options.get("goal", layout.goal)
            layout = layout.with_task(tuple(start), tuple(goal))
        if layout is not self.layout or self._goal_distances is None:  # a fixed map repeats its layout: search once
            self._goal_distances = distance_field(layout.obstacles, layout.goal)
            optimal = int(self._goal_distances[layout.start])
            self._optimal = None if optimal == UNREACHABLE else optimal
        self.layout = layout
        self.max_steps = mdp.episode_cap(layout, self.config)
        self.world.reset(layout, layout.start, self.np_random)
        self._cell, self._true_cell = self.world.cell, self.world.true_cell
        self._beliefs = {"off_map": 0, "in_shelf": 0}
        self._steps = 0
        self._collisions = 0
        self._path = [self._true_cell]
        self._memory = self._new_memory()
        self._events = StepEvents() if self.dynamic is not None else None
        return self._observe(), self._info()

    def step(self, action):
        action = int(action)
        if not (0 <= action < N_ACTIONS or (action == WAIT and self.dynamic is not None)):
            waits = ", 4 wait" if self.dynamic is not None else ""
            raise ValueError(f"action must be 0..3 (up, down, left, right{waits}), got {action}")
        previous = self._true_cell
        result = self.world.move(action)
        self._cell, self._true_cell = result.cell, self.world.true_cell
        belief = self.world.belief
        if belief != "ok":
            self._beliefs[belief] += 1
        self._steps += 1
        # A moving body can push the physical AGV through a wall (its kinematic bodies push with any force): the
        # episode ends there, a failure, rather than reading cells off the map.
        left_map = not self.layout.inside(self._true_cell)
        if result.blocked:
            self._collisions += 1
        elif not left_map:
            self._path.append(self._true_cell)
        waited = action == WAIT  # a wait enters no cell: no revisit charge for standing aside
        visited = self._memory.visit_value(result.cell) if self._memory is not None and not waited else 0.0
        # The reward is the simulator's training signal, of the true cells; the charge for revisits is of the AGV's
        # own memory, and the episode ends when the AGV believes it is at the goal.
        terms = mdp.reward(previous, previous if left_map else self._true_cell, self.layout.goal, result.blocked,
                           self._steps, self.layout.shape, self.config, self._goal_distances, visited)
        details = result.details
        if self._events is not None:
            details = dict(details)
            events = details.pop("dynamic")
            self._events.add(events)
            terms = mdp.with_obstacle_penalty(terms, events.agv_contacts, events.near_misses,
                                              self.dynamic.contact_reward, self.dynamic.near_miss_reward, self.config)
        terminated = mdp.terminated(result.cell, self.layout.goal, result.blocked, self.config) or left_map
        truncated = mdp.truncated(self._steps, self.max_steps, terminated)
        obs = self._observe()
        info = self._info()
        info["blocked"] = result.blocked
        info["belief"] = belief
        if left_map:
            info["left_map"] = True
        info["reward_terms"] = terms
        info.update(details)
        return obs, terms.total, terminated, truncated, info

    def action_masks(self) -> np.ndarray:
        """The actions allowed in the current state, int8 over the action space (as ``info["action_mask"]``): the
        moves not sensed as blocked, and `WAIT`, always, on a map with moving obstacles."""
        moves = mdp.action_mask(self._sensed)
        return moves if self.dynamic is None else np.append(moves, np.int8(1))

    def _observe(self) -> np.ndarray:
        sensing = None
        if self.config.senses_scan:
            scan = self.world.scan(self.config.lidar_beams, self.config.lidar_range * self.layout.cell_size)
            sensing = mdp.sensing_features(self._cell, self.layout.goal, scan, self.layout.cell_size,
                                           self.layout.centre(self._cell), self.config, self._memory, self._steps)
        self._sensed = self.world.sense()
        return mdp.observation(self._cell, self.layout.goal, self.layout.shape, self._sensed, self.config, sensing)

    def _info(self) -> dict[str, Any]:
        return {
            "cell": self._cell,
            "true_cell": self._true_cell,
            "goal": self.layout.goal,
            "start": self.layout.start,
            "step": self._steps,
            "optimal_length": self._optimal,
            "collisions": self._collisions,
            "path": self._path,
            "success": self._true_cell == self.layout.goal,
            "belief_off_map": self._beliefs["off_map"],
            "belief_in_shelf": self._beliefs["in_shelf"],
            "action_mask": self.action_masks(),
        } | ({} if self._events is None else {"dynamic": self._events.to_dict()})

    # -- views -----------------------------------------------------------------------------------------------------
    @property
    def memory(self) -> mdp.EpisodeMemory | None:
        """The episode's memory (the "memory" observation kind), as the AGV has drawn it from its own estimate."""
        return self._memory

    def render(self):
        if self.render_mode == "ansi":
            return ascii_map(self.layout, self._true_cell, self._path)
        if self.render_mode == "rgb_array":
            frame = self.world.render(320, 240)
            return frame if frame is not None else top_down(self.layout, self._true_cell, self._path)
        return None

    def close(self) -> None:
        self.world.close()

