"""Evaluation with the paper's metrics (Section 4.3): path-length statistics (Tables 2-3), completion rate (Eq. 13),
plus what the paper does not show: the ratio of each successful path to the shortest one, and how failures end.

A failed episode counts at the cap in the path-length statistics, as the paper's maxima of 300 and 1200 show.  The
6-D state aliases, so a greedy policy can cycle forever; every failure is classified, never hidden:
- "bumped": the AGV spent the last `BUMP_WINDOW` steps pushing against an obstacle without moving;
- "looped": it kept moving but never arrived (a cycle through aliased states, or aimless wandering).

One protocol for every planner (`evaluation_cap`): each episode runs to the same cap whoever drives it, the larger of
the driver's own MDP cap (a policy trained with a short one) and the map's default, or `max_steps` when given, so
a learned policy, its baselines, `agv eval`, `agv transfer` and the held-out suite give the same numbers for the
same tasks.

Report format (also `docs/explanation/learner.md`)::

    {"tasks", "success_rate", "completion_rate", "path_length": {median, mean, max, min, std},
     "optimal_ratio": {...}, "failures": {"looped", "bumped", "belief"}, "belief": {"off_map", "in_shelf",
     "episodes"}, "cap", "cap_range", "cap_rule", "localisation", "episodes": [{"map", "start", "goal", "success",
     "steps", "optimal", "path", "collisions", "failure", "cap", "belief_off_map", "belief_in_shelf"}], ...settings}

A failure is "belief" when the AGV stopped because it believed it was at the goal and was not.

With moving obstacles (a ``+dynamic`` map spec) each episode also records its ``dynamic`` events and the report a
``dynamic`` block (`dynamic_summary`): success, the collision rate (episodes with a contact the AGV was at fault
for), the episodes where an obstacle ran into the standing AGV, near misses per 100 m driven, time to goal over the
obstacle-free shortest path (steps, each one move's duration, waits included) and timeouts.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from gymnasium.vector import AutoresetMode

from agv_mujoco.agents.baselines import Baseline
from agv_mujoco.agents.policy import ActMode, Policy
from agv_mujoco.agents.runtime import configure_cpu
from agv_mujoco.envs.agv_env import AGVEnv, TaskMode, episode_layout
from agv_mujoco.envs.mdp import MDPConfig, default_max_steps
from agv_mujoco.envs.observers import EpisodeSummary, RunObserver, observed_step
from agv_mujoco.envs.vector_env import GridVectorEnv
from agv_mujoco.maps.layout import N_ACTIONS, Layout
from agv_mujoco.maps.specs import LayoutSource, resolve

BUMP_WINDOW = 20
EVAL_ENVS = 64
"""A policy's grid-world episodes run this many at a time (`evaluate(envs=...)`); the report does not depend on it."""


class LoopMemory:
    """Loop handling for a greedy policy, beyond the paper: remember how often each action was taken in each cell
    and take the least-tried action there, ties broken by Q (then by the lower action index).

    On a first visit every count is zero, so the choice is exactly the greedy one; only when the AGV comes back to
    a cell (the signature of a loop through aliased states, or of bumping) does it try the next-best action.  That
    turns any greedy policy into a complete search on a finite map, in either world, because it needs nothing but
    the cell the world reports.  Masked (blocked) actions of a `mask_blocked` policy are never chosen.  One memory
    serves N episodes side by side (the batched evaluation); `forget` clears one of them for its next episode.
    """

    def __init__(self, episodes: int, shape: tuple[int, int], actions: int = N_ACTIONS) -> None:
        self.counts = np.zeros((episodes, *shape, actions), dtype=np.int64)
        self._rows = np.arange(episodes)

    def forget(self, index: int) -> None:
        self.counts[index] = 0

    def choose(self, cells: np.ndarray, q: np.ndarray, allowed: np.ndarray | None) -> np.ndarray:
        """Actions for N episodes at `cells` (N, 2) with Q-values `q` (N, 4); counts the choice."""
        here = self.counts[self._rows, cells[:, 0], cells[:, 1]]
        keys = here if allowed is None else np.where(allowed, here, np.iinfo(np.int64).max)
        least_tried = keys == keys.min(axis=1, keepdims=True)
        actions = np.argmax(np.where(least_tried, q, -np.inf), axis=1)
        self.counts[self._rows, cells[:, 0], cells[:, 1], actions] += 1
        return actions


def stats(values: Sequence[float]) -> dict[str, float | None]:
    """median, mean, max, min and (population) std; all None for an empty sequence (e.g. no success at all)."""
    if not values:
        return dict.fromkeys(("median", "mean", "max", "min", "std"))
    a = np.asarray(values, dtype=float)
    return {"median": float(np.median(a)), "mean": float(a.mean()), "max": float(a.max()), "min": float(a.min()),
            "std": float(a.std())}


def classify_failure(success: bool, blocked_tail: int, stopped: bool = False) -> str | None:
    """None for a success; "belief" when the AGV stopped short believing it had arrived (`stopped`); "bumped"
    when the episode ended with BUMP_WINDOW blocked moves in a row, else "looped"."""
    if success:
        return None
    if stopped:
        return "belief"
    return "bumped" if blocked_tail >= BUMP_WINDOW else "looped"


def evaluation_cap(layout: Layout, mdp: MDPConfig, max_steps: int | None = None) -> int:
    """The episode cap every planner gets on `layout`: `max_steps` when given, else the larger of the driver's own
    MDP cap (`mdp.max_steps`, e.g. the generalist's 150 moves of training) and the map's default
    (`mdp.default_max_steps`)."""
    if max_steps is not None:
        return max_steps
    return max(mdp.max_steps or 0, default_max_steps(layout.rows, layout.cols))


def cap_rule(mdp: MDPConfig, max_steps: int | None = None) -> str:
    """`evaluation_cap`'s rule in words, for report headers."""
    if max_steps is not None:
        return f"--max-steps {max_steps} for every planner"
    own = f"the policy's {mdp.max_steps} or " if mdp.max_steps else ""
    return f"{own}the map's default, the larger, for every planner"


def evaluate(policy: Policy | Baseline, map_spec: str | Layout, tasks: int = 500, seed: int = 0,
             mode: ActMode = "greedy",
             world: str = "grid", task: TaskMode = "fixed", observers: Sequence[RunObserver] = (),
             world_options: dict[str, Any] | None = None, tau: float | None = None,
             loop_memory: bool = False, envs: int = EVAL_ENVS, max_steps: int | None = None) -> dict[str, Any]:
    """Run `tasks` episodes of `policy` and return the report (see the module doc).

    The env is built with the policy's own MDP settings, so a policy trained with an observation extension sees
    the observations it learned on.  `task="fixed"` keeps each layout's start and goal (the paper: the same task
    500 times, which only a stochastic `mode` makes more than one experiment on a fixed map); "random" draws start
    and goal among the free cells.  `tau` is the softmax temperature (default: the policy's final training tau).
    `loop_memory` makes greedy acting use `LoopMemory` (it is a greedy-mode option).  Every episode runs to
    `evaluation_cap` (`max_steps`, or the larger of the policy's cap and the map's default).  A `Baseline` acts through
    the one-by-one loop; it is told about each episode's env (`Baseline.start_episode`) and has no Q-values to
    record.

    Episodes of a policy on the grid world run `envs` at a time in one `GridVectorEnv` (batched Q-values, one
    vector step for all); the report is the same as running them one by one (`envs=1`), because the tasks are
    drawn in the same order from the same seed, greedy acting is deterministic, and each softmax episode draws its
    actions from its own random stream, `episode_stream(seed, k)`, whichever loop runs it.  Baselines, observers
    (recording) and the physical world run episode by episode in `AGVEnv` (with the same per-episode streams for a
    policy's softmax episodes, so a recorded or physical run samples as the batched grid run does).
    Decision: the random baseline keeps the one stream `np.random.default_rng([seed, 1])` in episode order that its
    documented figures were measured with; it always runs one by one, so nothing asks it to change.
    """
    if loop_memory and mode != "greedy":
        raise ValueError("loop memory is an option of greedy acting (mode='greedy')")
    if loop_memory and isinstance(policy, Baseline):
        raise ValueError(f"loop memory ranks a policy's Q-values; the {policy.name} baseline has none")
    if envs < 1:
        raise ValueError(f"envs must be at least 1, got {envs}")
    configure_cpu()
    config = MDPConfig(**policy.mdp)
    tau_used = (policy.tau if tau is None else tau) if mode == "softmax" else None
    settings = {"map": str(map_spec), "world": world, "task": task, "mode": mode, "tau": tau_used,
                "loop_memory": loop_memory, "seed": seed, "cap_rule": cap_rule(config, max_steps),
                "localisation": localisation(world, config, world_options)}
    batched = (world == "grid" and not observers and not isinstance(policy, Baseline) and not config.grid_errors
               and resolve(map_spec).dynamic is None)  # moving obstacles and the pose error model run in AGVEnv
    if batched and envs > 1:
        episodes = _evaluate_batched(policy, resolve(map_spec), tasks, seed, mode, tau_used, task, config,
                                     loop_memory, envs, max_steps)
    else:
        episodes = _evaluate_one_by_one(policy, map_spec, tasks, seed, mode, world, task, observers,
                                        world_options, tau_used, loop_memory, config, max_steps)
    return report(episodes, settings)


def localisation(world: str, mdp: MDPConfig, world_options: dict[str, Any] | None = None) -> str:
    """What localisation an evaluation's AGV drives on, for every report and table: the grid's exact cell or its
    pose error model, or the physical world's `PhysicsConfig.localisation`."""
    if world == "grid":
        errors = mdp.grid_errors
        if not errors:
            return "grid: exact cell"
        return f"grid: pose error {errors['pose_error']} cells, heading {errors['heading_error_deg']} deg"
    from agv_mujoco.worlds.mujoco.config import PhysicsConfig  # only when the physical world runs

    return PhysicsConfig(**(world_options or {})).localisation_mode


def episode_stream(seed: int, episode: int) -> np.random.Generator:
    """The random stream of a policy's softmax episode `episode`: its own, so that episodes can run side by side
    (in any order, any batch size) and still draw what they would one after another."""
    return np.random.default_rng([seed, 1, episode])


def _episode_record(layout: Layout, map_name: str, success: bool, steps: int, optimal: int | None,
                    path: list[list[int]], collisions: int, blocked_tail: int, cap: int, stopped: bool = False,
                    beliefs: tuple[int, int] = (0, 0), dynamic: dict[str, Any] | None = None) -> dict[str, Any]:
    record = {"map": layout.name or map_name, "start": list(layout.start), "goal": list(layout.goal),
              "success": success, "steps": steps, "optimal": optimal, "path": path, "collisions": collisions,
              "failure": classify_failure(success, blocked_tail, stopped), "cap": cap,
              "belief_off_map": beliefs[0], "belief_in_shelf": beliefs[1]}
    if dynamic is not None:
        record["dynamic"] = dynamic
    return record


def _evaluate_one_by_one(policy: Policy | Baseline, map_spec: str | Layout, tasks: int, seed: int, mode: ActMode,
                         world: str, task: TaskMode, observers: Sequence[RunObserver],
                         world_options: dict[str, Any] | None, tau: float | None, loop_memory: bool,
                         config: MDPConfig, max_steps: int | None) -> list[dict]:
    """Episodes in one `AGVEnv`, one after another, each step reported to the observers.  A baseline draws from
    one stream in episode order (its documented figures), a policy from each episode's `episode_stream`."""
    env = AGVEnv(map_spec, world=world, mdp_config=config, task=task, world_options=world_options)
    baseline_rng = np.random.default_rng([seed, 1])
    episodes = []
    try:
        for episode in range(tasks):
            obs, info = env.reset(seed=seed if episode == 0 else None)
            env.max_steps = evaluation_cap(env.layout, config, max_steps)
            if isinstance(policy, Baseline):
                policy.start_episode(env)
                rng = baseline_rng
            else:
                rng = episode_stream(seed, episode)
            for observer in observers:
                observer.on_episode_start(episode, env)
            steps, blocked_tail, episode_return, done = 0, 0, 0.0, False
            memory = LoopMemory(1, env.layout.shape, env.action_space.n) if loop_memory else None
            while not done:
                q = policy.q_values(obs) if (observers or memory) and not isinstance(policy, Baseline) else None
                if memory is not None:
                    allowed = policy.allowed(info["action_mask"])
                    action = int(memory.choose(np.array([info["cell"]]), q[None],
                                               None if allowed is None else allowed[None])[0])
                else:
                    action = policy.act(obs, mode, rng, tau, info["action_mask"])
                next_obs, reward, terminated, truncated, info = observed_step(env, action, obs, episode, observers,
                                                                              q, None, tau)
                steps += 1
                episode_return += reward
                blocked_tail = blocked_tail + 1 if info["blocked"] else 0
                done = terminated or truncated
                obs = next_obs
            record = _episode_record(env.layout, env.source.spec, bool(info["success"]), steps,
                                     info["optimal_length"], [list(c) for c in info["path"]], info["collisions"],
                                     blocked_tail, env.max_steps, bool(terminated),
                                     (info["belief_off_map"], info["belief_in_shelf"]), info.get("dynamic"))
            for observer in observers:
                observer.on_episode_end(EpisodeSummary(episode, episode_return, steps, record["success"],
                                                       info["optimal_length"], info["collisions"],
                                                       {"failure": record["failure"]}))
            episodes.append(record)
    finally:
        env.close()
        for observer in observers:
            observer.close()
    return episodes


def _evaluate_batched(policy: Policy, source: LayoutSource, tasks: int, seed: int, mode: ActMode, tau: float | None,
                      task: TaskMode, config: MDPConfig, loop_memory: bool, envs: int,
                      max_steps: int | None) -> list[dict]:
    """Episodes `envs` at a time in a `GridVectorEnv`.  The episodes are drawn up front from the generator
    `AGVEnv.reset(seed=seed)` would seed, in the same order, and handed to the sub-envs as they free up; a sub-env
    samples softmax actions from its current episode's `episode_stream` through `Policy.choose` (`act`'s rule)."""
    rng = np.random.default_rng(seed)  # what gymnasium's seeding gives AGVEnv for reset(seed=seed)
    layouts = [episode_layout(source, task, rng) for _ in range(tasks)]
    caps = [evaluation_cap(layout, config, max_steps) for layout in layouts]
    n = min(envs, tasks)
    vector = GridVectorEnv(n, map=source, mdp_config=config, task=task, autoreset_mode=AutoresetMode.DISABLED)
    obs, info = vector.reset(options={"layouts": layouts[:n], "max_steps": caps[:n]})
    shape = (max(layout.rows for layout in layouts), max(layout.cols for layout in layouts))
    memory = LoopMemory(n, shape) if loop_memory else None
    cells = np.zeros((n, max(caps) + 1, 2), dtype=np.int16)  # each sub-env's cells, step by step, this episode
    moved = np.zeros((n, max(caps) + 1), dtype=bool)
    cells[:, 0], moved[:, 0] = info["cell"], True
    episode_of, next_task, blocked_tail = np.arange(n), n, np.zeros(n, dtype=np.int64)
    streams = [episode_stream(seed, k) for k in range(n)] if mode == "softmax" else []
    active = np.ones(n, dtype=bool)
    episodes: list[dict | None] = [None] * tasks
    while active.any():
        q = policy.q_values(obs)
        allowed = policy.allowed(info["action_mask"])
        if memory is not None:
            actions = memory.choose(info["cell"], q, allowed)
        else:  # a finished softmax sub-env's draws come from its spent stream, which no episode reads again
            actions = policy.choose(q, allowed, mode, streams or None, tau)
        obs, _, terminated, truncated, info = vector.step(actions)
        live = np.flatnonzero(active)
        cells[live, info["step"][live]] = info["cell"][live]
        moved[live, info["step"][live]] = ~info["blocked"][live]
        blocked_tail = np.where(info["blocked"], blocked_tail + 1, 0)
        ended = np.flatnonzero((terminated | truncated) & active)
        for i in ended:
            steps = int(info["step"][i])
            path = cells[i, : steps + 1][moved[i, : steps + 1]].tolist()
            episodes[episode_of[i]] = _episode_record(layouts[episode_of[i]], source.spec, bool(info["success"][i]),
                                                      steps, int(info["optimal_length"][i]), path,
                                                      int(info["collisions"][i]), int(blocked_tail[i]),
                                                      caps[episode_of[i]], bool(terminated[i]))
        restart = ended[: tasks - next_task]  # sub-envs that take the next episodes, in index order
        active[ended[len(restart) :]] = False
        if len(restart):
            mask = np.zeros(n, dtype=bool)
            mask[restart] = True
            episode_of[restart] = np.arange(next_task, next_task + len(restart))
            next_task += len(restart)
            obs, info = vector.reset(options={"reset_mask": mask, "layouts": [layouts[k] for k in episode_of[restart]],
                                              "max_steps": [caps[k] for k in episode_of[restart]]})
            cells[restart, 0], moved[restart, 0], blocked_tail[restart] = info["cell"][restart], True, 0
            for i in restart:
                if streams:
                    streams[i] = episode_stream(seed, int(episode_of[i]))
                if memory is not None:
                    memory.forget(i)
    return episodes


def report(episodes: list[dict[str, Any]], settings: dict[str, Any]) -> dict[str, Any]:
    """The summary of a list of episode records; `steps` of a failure is the cap (the episode ran until it)."""
    successes = [e for e in episodes if e["success"]]
    rate = len(successes) / len(episodes) if episodes else 0.0
    extra = {"dynamic": dynamic_summary(episodes)} if episodes and "dynamic" in episodes[0] else {}
    caps = [e["cap"] for e in episodes if "cap" in e] or [0]
    return {
        **settings,
        "cap": max(caps),
        "cap_range": [min(caps), max(caps)],
        "tasks": len(episodes),
        "success_rate": rate,
        "completion_rate": rate,
        "path_length": stats([e["steps"] for e in episodes]),
        "optimal_ratio": stats([e["steps"] / e["optimal"] for e in successes if e["optimal"]]),
        "failures": {kind: sum(e["failure"] == kind for e in episodes) for kind in ("looped", "bumped", "belief")},
        "belief": {"off_map": sum(e.get("belief_off_map", 0) for e in episodes),
                   "in_shelf": sum(e.get("belief_in_shelf", 0) for e in episodes),
                   "episodes": sum(e.get("belief_off_map", 0) + e.get("belief_in_shelf", 0) > 0 for e in episodes)},
        **extra,
        "episodes": episodes,
    }


def dynamic_summary(episodes: list[dict[str, Any]]) -> dict[str, Any]:
    """The moving-obstacle metrics of episodes that recorded ``dynamic`` events (module doc)."""
    n = len(episodes)
    driven = sum(e["dynamic"]["driven"] for e in episodes)
    near = sum(e["dynamic"]["near_misses"] for e in episodes)
    closest = [e["dynamic"]["min_distance"] for e in episodes if e["dynamic"]["min_distance"] is not None]
    return {
        "success_rate": sum(e["success"] for e in episodes) / n,
        "collision_rate": sum(e["dynamic"]["agv_contacts"] > 0 for e in episodes) / n,
        "agv_contacts": sum(e["dynamic"]["agv_contacts"] for e in episodes),
        "hit_while_standing_rate": sum(e["dynamic"]["obstacle_contacts"] > 0 for e in episodes) / n,
        "obstacle_contacts": sum(e["dynamic"]["obstacle_contacts"] for e in episodes),
        "near_misses": near,
        "near_misses_per_100m": 100.0 * near / driven if driven else None,
        "driven_m": driven,
        "time_ratio": stats([e["steps"] / e["optimal"] for e in episodes if e["success"] and e["optimal"]]),
        "timeouts": sum(not e["success"] for e in episodes),
        "closest_m": stats(closest),
    }


def summary_lines(result: dict[str, Any]) -> list[str]:
    """The Tables 2-3 view of a report, for the terminal."""
    pl, ratio = result["path_length"], result["optimal_ratio"]

    def row(name: str, d: dict[str, float | None]) -> str:
        cells = "  ".join(f"{k} {'-' if v is None else f'{v:.2f}'}" for k, v in d.items())
        return f"{name:<14}{cells}"

    tau = f" tau {result['tau']:.3g}" if result["tau"] is not None else ""
    tau += " with loop memory" if result["loop_memory"] else ""
    low, high = result["cap_range"]
    failures, belief = result["failures"], result["belief"]
    lines = [
        f"{result['tasks']} tasks on {result['map']} ({result['world']}, {result['task']} tasks, {result['mode']}"
        f"{tau}, seed {result['seed']})",
        f"cap           {low if low == high else f'{low}-{high}'} moves ({result['cap_rule']}); localisation "
        f"{result['localisation']}",
        f"success rate  {result['success_rate']:.3f}",
        row("path length", pl),
        row("path/optimal", ratio),
        f"failures      looped {failures['looped']}  bumped {failures['bumped']}  stopped short {failures['belief']} "
        f"(looped and bumped episodes count their cap above)",
    ]
    if belief["episodes"]:
        lines.append(f"belief        off the map {belief['off_map']} steps, in a shelf {belief['in_shelf']} steps, "
                     f"in {belief['episodes']} episodes (clamped to the map; the AGV acted on it)")
    return lines + (dynamic_lines(result["dynamic"]) if "dynamic" in result else [])


def dynamic_lines(d: dict[str, Any]) -> list[str]:
    """The moving-obstacle block of a report, for the terminal."""
    near = "-" if d["near_misses_per_100m"] is None else f"{d['near_misses_per_100m']:.2f}"
    time = d["time_ratio"]["mean"]
    return [f"moving obstacles: collision rate {d['collision_rate']:.3f} (AGV at fault, {d['agv_contacts']} "
            f"contacts), hit while standing {d['hit_while_standing_rate']:.3f}, near misses {near} per 100 m, "
            f"time {'-' if time is None else f'{time:.2f}'}x the obstacle-free shortest path, timeouts "
            f"{d['timeouts']}"]
