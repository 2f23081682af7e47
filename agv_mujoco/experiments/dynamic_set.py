"""The evaluation set among people and forklifts: unseen warehouse layouts 20x30 to 50x50 with moving obstacles, and
every contender that faces them on the same episodes.

Layouts come from ``numpy.random.default_rng([DYNAMIC_KEY, rows, cols, i])``, seeds no training run draws (as the
held-out set's, `heldout`), with racks 7-10 cells long (the training mix builds 2-6). Tasks and the obstacles'
seeds are drawn by the evaluation env from its seed, so every contender meets the same starts, goals and people.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from agv_mujoco.agents.baseline_registry import make_baseline, untrained_policy
from agv_mujoco.agents.policy import Policy
from agv_mujoco.envs.mdp import MDPConfig
from agv_mujoco.experiments.heldout import HELD_OUT_KEY
from agv_mujoco.maps.dynamic import DynamicConfig
from agv_mujoco.maps.generators import warehouse_layout
from agv_mujoco.maps.layout import N_ACTIONS, Layout
from agv_mujoco.maps.specs import LayoutSource
from agv_mujoco.runs.evaluation import evaluate

DYNAMIC_KEY = HELD_OUT_KEY + 29
"""First entropy word of every layout's seed sequence here (neither a training seed nor a held-out one)."""
SIZES = ((20, 30), (30, 30), (40, 40), (50, 50))
BASELINE_ROWS = ("stop_wait", "directional_wait", "replan", "reservations", "mapping", "random", "untrained", "astar",
                 "oracle_seen", "oracle")
"""The baselines beside the learned planners: the four planners for moving obstacles (two of them A* under the
protective field, `agents.protective_field`, as the learned planner drives under it in its guarded rows), the static
mapping planner, a uniform random policy, an untrained network with loop memory, A* on the full map ignoring the
obstacles (the obstacle-free optimum every time ratio is measured against), and the two planners that know the
obstacles' future (`agents.dynamic_oracle`): of the bodies the LiDAR has seen, and of all (the optimum among them)."""


def dynamic_layouts(rows: int, cols: int, count: int) -> list[Layout]:
    """`count` warehouse layouts of `rows` x `cols`, always the same ones."""
    out = []
    for i in range(count):
        rng = np.random.default_rng([DYNAMIC_KEY, rows, cols, i])
        block = (int(rng.integers(1, 4)), int(rng.integers(7, 11)))
        out.append(warehouse_layout(rows, cols, block, int(rng.integers(1, 3)), int(rng.integers(0, 3)), seed=rng))
    return out


def source(rows: int, cols: int, count: int, dynamic: DynamicConfig) -> LayoutSource:
    return LayoutSource(f"dynamic-set {rows}x{cols}", layouts=tuple(dynamic_layouts(rows, cols, count)),
                        dynamic=dynamic)


def contender(name: str, mdp: MDPConfig, learned: Policy | None = None) -> tuple[Any, bool]:
    """(actor, loop memory) of a baseline row under `mdp`. The untrained network is the `learned` planner's (its
    network, its observation, the wait) with fresh weights, so it acts by the same rules; without one, the
    learner's default network on `mdp` with the wait."""
    if name != "untrained":
        return make_baseline(name, mdp), False
    if learned is None:
        return untrained_policy(mdp, actions=N_ACTIONS + 1), True
    own = MDPConfig(**{**learned.mdp, "max_steps": mdp.max_steps})
    return untrained_policy(own, learned.config, actions=learned.module.spec.n_actions), True


def run(actor: Policy | Any, rows: int, cols: int, count: int, dynamic: DynamicConfig, tasks: int, seed: int,
        loop_memory: bool = False, world: str = "grid", world_options: dict[str, Any] | None = None
        ) -> dict[str, Any]:
    """One contender on one size of the set: the evaluation report (with its ``dynamic`` block)."""
    return evaluate(actor, source(rows, cols, count, dynamic), tasks=tasks, seed=seed, task="random",
                    loop_memory=loop_memory, world=world, world_options=world_options)
