"""Evaluation with the paper's metrics (Section 4.3): path-length statistics (Tables 2-3), completion rate (Eq. 13),
plus what the paper does not show: the ratio of each successful path to the shortest one, and how failures end.

A failed episode counts at the cap in the path-length statistics, as the paper's maxima of 300 and 1200 show.  The
6-D state aliases, so a greedy policy can cycle forever; every failure is classified, never hidden:
- "bumped": the AGV spent the last `BUMP_WINDOW` steps pushing against an obstacle without moving;
- "looped": it kept moving but never arrived (a cycle through aliased states, or aimless wandering).

Report format (also `docs/algorithms.md`)::

    {"tasks", "success_rate", "completion_rate", "path_length": {median, mean, max, min, std},
     "optimal_ratio": {...}, "failures": {"looped", "bumped"}, "episodes": [{"map", "start", "goal", "success",
     "steps", "optimal", "path", "collisions", "failure"}], ...settings}
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from agv_mujoco.agents.baselines import Baseline
from agv_mujoco.agents.policy import ActMode, Policy
from agv_mujoco.agents.runtime import configure_cpu
from agv_mujoco.env import AGVEnv, TaskMode
from agv_mujoco.layout import Layout
from agv_mujoco.mdp import MDPConfig
from agv_mujoco.observers import EpisodeSummary, RunObserver, observed_step

BUMP_WINDOW = 20


class LoopMemory:
    """Loop handling for a greedy policy, beyond the paper: remember how often each action was taken in each cell
    and take the least-tried action there, ties broken by Q.

    On a first visit every count is zero, so the choice is exactly the greedy one; only when the AGV comes back to
    a cell (the signature of a loop through aliased states, or of bumping) does it try the next-best action.  That
    turns any greedy policy into a complete search on a finite map, in either world, because it needs nothing but
    the cell the world reports.  Masked (blocked) actions of a `mask_blocked` policy are never chosen.
    """

    def __init__(self) -> None:
        self.counts: dict[tuple[int, int], np.ndarray] = {}

    def choose(self, cell: tuple[int, int], q: np.ndarray, allowed: np.ndarray | None) -> int:
        counts = self.counts.setdefault(cell, np.zeros(len(q)))
        keys = counts if allowed is None else np.where(allowed, counts, np.inf)
        action = int(np.lexsort((-q, keys))[0])
        counts[action] += 1
        return action


def stats(values: Sequence[float]) -> dict[str, float | None]:
    """median, mean, max, min and (population) std; all None for an empty sequence (e.g. no success at all)."""
    if not values:
        return dict.fromkeys(("median", "mean", "max", "min", "std"))
    a = np.asarray(values, dtype=float)
    return {"median": float(np.median(a)), "mean": float(a.mean()), "max": float(a.max()), "min": float(a.min()),
            "std": float(a.std())}


def classify_failure(success: bool, blocked_tail: int) -> str | None:
    """None for a success; "bumped" when the episode ended with BUMP_WINDOW blocked moves in a row, else "looped"."""
    if success:
        return None
    return "bumped" if blocked_tail >= BUMP_WINDOW else "looped"


def evaluate(policy: Policy | Baseline, map_spec: str | Layout, tasks: int = 500, seed: int = 0,
             mode: ActMode = "greedy",
             world: str = "grid", task: TaskMode = "fixed", observers: Sequence[RunObserver] = (),
             world_options: dict[str, Any] | None = None, tau: float | None = None,
             loop_memory: bool = False) -> dict[str, Any]:
    """Run `tasks` episodes of `policy` and return the report (see the module doc).

    The env is built with the policy's own MDP settings, so a policy trained with an observation extension sees
    the observations it learned on.  `task="fixed"` keeps each layout's start and goal (the paper: the same task
    500 times, which only a stochastic `mode` makes more than one experiment on a fixed map); "random" draws start
    and goal among the free cells.  `tau` is the softmax temperature (default: the policy's final training tau).
    `loop_memory` makes greedy acting use `LoopMemory` (it is a greedy-mode option).  A `Baseline` acts through
    the same loop; it is told about each episode's env (`Baseline.start_episode`) and has no Q-values to record.
    """
    if loop_memory and mode != "greedy":
        raise ValueError("loop memory is an option of greedy acting (mode='greedy')")
    if loop_memory and isinstance(policy, Baseline):
        raise ValueError(f"loop memory ranks a policy's Q-values; the {policy.name} baseline has none")
    configure_cpu()
    env = AGVEnv(map_spec, world=world, mdp_config=MDPConfig(**policy.mdp), task=task, world_options=world_options)
    rng = np.random.default_rng([seed, 1])
    tau_used = (policy.tau if tau is None else tau) if mode == "softmax" else None
    episodes = []
    try:
        for episode in range(tasks):
            obs, info = env.reset(seed=seed if episode == 0 else None)
            if isinstance(policy, Baseline):
                policy.start_episode(env)
            for observer in observers:
                observer.on_episode_start(episode, env)
            steps, blocked_tail, episode_return, done = 0, 0, 0.0, False
            memory = LoopMemory() if loop_memory else None
            while not done:
                q = policy.q_values(obs) if (observers or memory) and not isinstance(policy, Baseline) else None
                if memory is not None:
                    action = memory.choose(info["cell"], q, policy.allowed(obs))
                else:
                    action = policy.act(obs, mode, rng, tau_used)
                next_obs, reward, terminated, truncated, info = observed_step(env, action, obs, episode, observers,
                                                                              q, None, tau_used)
                steps += 1
                episode_return += reward
                blocked_tail = blocked_tail + 1 if info["blocked"] else 0
                done = terminated or truncated
                obs = next_obs
            success = bool(info["success"])
            failure = classify_failure(success, blocked_tail)
            for observer in observers:
                observer.on_episode_end(EpisodeSummary(episode, episode_return, steps, success,
                                                       info["optimal_length"], info["collisions"],
                                                       {"failure": failure}))
            episodes.append({"map": env.layout.name or env.source.spec, "start": list(info["start"]),
                             "goal": list(info["goal"]), "success": success, "steps": steps,
                             "optimal": info["optimal_length"], "path": [list(c) for c in info["path"]],
                             "collisions": info["collisions"], "failure": failure})
    finally:
        env.close()
        for observer in observers:
            observer.close()
    return report(episodes, {"map": str(map_spec), "world": world, "task": task, "mode": mode, "tau": tau_used,
                             "loop_memory": loop_memory, "seed": seed, "cap": env.max_steps})


def report(episodes: list[dict[str, Any]], settings: dict[str, Any]) -> dict[str, Any]:
    """The summary of a list of episode records; `steps` of a failure is the cap (the episode ran until it)."""
    successes = [e for e in episodes if e["success"]]
    rate = len(successes) / len(episodes) if episodes else 0.0
    return {
        **settings,
        "tasks": len(episodes),
        "success_rate": rate,
        "completion_rate": rate,
        "path_length": stats([e["steps"] for e in episodes]),
        "optimal_ratio": stats([e["steps"] / e["optimal"] for e in successes if e["optimal"]]),
        "failures": {"looped": sum(e["failure"] == "looped" for e in episodes),
                     "bumped": sum(e["failure"] == "bumped" for e in episodes)},
        "episodes": episodes,
    }


def summary_lines(result: dict[str, Any]) -> list[str]:
    """The Tables 2-3 view of a report, for the terminal."""
    pl, ratio = result["path_length"], result["optimal_ratio"]

    def row(name: str, d: dict[str, float | None]) -> str:
        cells = "  ".join(f"{k} {'-' if v is None else f'{v:.2f}'}" for k, v in d.items())
        return f"{name:<14}{cells}"

    tau = f" tau {result['tau']:.3g}" if result["tau"] is not None else ""
    tau += " with loop memory" if result["loop_memory"] else ""
    return [
        f"{result['tasks']} tasks on {result['map']} ({result['world']}, {result['task']} tasks, {result['mode']}"
        f"{tau}, seed {result['seed']}, cap {result['cap']})",
        f"success rate  {result['success_rate']:.3f}",
        row("path length", pl),
        row("path/optimal", ratio),
        f"failures      looped {result['failures']['looped']}  bumped {result['failures']['bumped']} "
        f"(failures count as {result['cap']} steps above)",
    ]
