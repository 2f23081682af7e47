"""The held-out evaluation set of the generalist and the table that puts a learned policy beside every baseline.

The set (docs/explanation/generalist.md) has four families, each a fixed list of layouts drawn from seeds that training
never uses: every held-out layout comes from ``numpy.random.default_rng([HELD_OUT_KEY, family, size, i])``, a seed
sequence whose entropy differs from any ``default_rng(seed)`` a training run (or the `mix:` source, which draws from the
env's own stream) can produce.  Tasks are drawn by the evaluation env from its seed, so every policy in one table
faces the same layouts, starts and goals.

- warehouse: 10x10, 20x20, 30x30, 50x50 with varied blocks (racks 7-10 cells long, which the training mix never
  builds), aisles and docks; random tasks;
- random: 20 % obstacle fields, 10x10, 20x20, 30x30; random tasks;
- utrap: 15x15 and 25x25 U-traps with the generator's own task (start in the cup, goal behind its bottom);
- maze: 11x11 and 21x21 perfect mazes; random tasks.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from agv_mujoco.agents.baseline_registry import BASELINE_USES, make_baseline, untrained_policy
from agv_mujoco.agents.policy import Policy
from agv_mujoco.agents.presets import preset_mdp
from agv_mujoco.envs.mdp import MDPConfig
from agv_mujoco.maps.generators import maze_layout, random_layout, u_trap_layout, warehouse_layout
from agv_mujoco.maps.layout import Layout
from agv_mujoco.maps.specs import LayoutSource
from agv_mujoco.runs.evaluation import evaluate

HELD_OUT_KEY = 20_261_115
"""First entropy word of every held-out layout's seed sequence (never a training seed's)."""

SPLITS = {"held-out": HELD_OUT_KEY, "validation": HELD_OUT_KEY + 1}
"""The reported set and a validation set of the same families and sizes but other layouts, on which training
choices (which run, which checkpoint) are made, so that the reported figures are not the ones that chose them."""

FAMILIES = ("warehouse", "random", "utrap", "maze")


@dataclass(frozen=True)
class Family:
    name: str
    sizes: tuple[int, ...]
    draw: Callable[[int, np.random.Generator], Layout]
    task: str
    """"random" draws start and goal per episode; "fixed" keeps the generator's task (the U-trap's point)."""


def _warehouse(side: int, rng: np.random.Generator) -> Layout:
    """Racks 7-10 cells long: the training mix's are 2-6, so no held-out warehouse is a training layout."""
    block = (int(rng.integers(1, 4)), int(rng.integers(7, 11)))
    return warehouse_layout(side, side, block, int(rng.integers(1, 3)), int(rng.integers(0, 3)), seed=rng)


SET = {
    "warehouse": Family("warehouse", (10, 20, 30, 50), _warehouse, "random"),
    "random": Family("random", (10, 20, 30), lambda side, rng: random_layout(side, side, 0.2, seed=rng), "random"),
    "utrap": Family("utrap", (15, 25), lambda side, rng: u_trap_layout(side, side, seed=rng), "fixed"),
    "maze": Family("maze", (11, 21), lambda side, rng: maze_layout(side, side, seed=rng), "random"),
}


def held_out_layouts(family: str, per_size: int = 10, split: str = "held-out") -> list[Layout]:
    """`per_size` layouts of each size of `family` in `split` (SPLITS), always the same ones."""
    spec = SET[family]
    index = FAMILIES.index(family)
    return [spec.draw(side, np.random.default_rng([SPLITS[split], index, side, i]))
            for side in spec.sizes for i in range(per_size)]


def contenders(policy: Policy | None, mdp: MDPConfig) -> list[tuple[str, Any, bool]]:
    """(label, actor, loop memory) for every column of the table: the learned policy greedy and with loop memory
    (when given), then the baselines, all under `mdp` (the policy's own), so every column runs to the same cap
    (`evaluation.evaluation_cap`: the larger of the policy's and the map's default)."""
    rows: list[tuple[str, Any, bool]] = []
    if policy is not None:
        rows += [("learned", policy, False), ("learned+loop memory", policy, True)]
    untrained = untrained_policy(mdp, policy.config if policy is not None else None)
    rows += [("random", make_baseline("random", mdp), False), ("untrained+loop memory", untrained, True),
             ("bug2", make_baseline("bug2", mdp), False), ("mapping", make_baseline("mapping", mdp), False),
             ("astar (optimum)", make_baseline("astar", mdp), False)]
    return rows


def evaluate_family(actor: Any, family: str, tasks: int, seed: int, loop_memory: bool, per_size: int = 10,
                    world: str = "grid", world_options: dict[str, Any] | None = None,
                    split: str = "held-out", max_steps: int | None = None) -> dict[str, Any]:
    """One policy or baseline on one family of the held-out (or validation) set."""
    source = LayoutSource(f"{split} {family}", layouts=tuple(held_out_layouts(family, per_size, split)))
    spec = SET[family]
    return evaluate(actor, source, tasks=tasks, seed=seed, task=spec.task, loop_memory=loop_memory, world=world,
                    world_options=world_options, max_steps=max_steps)


def evaluate_suite(policy: Policy | None, families: Sequence[str] = FAMILIES, tasks: int = 200, seed: int = 0,
                   per_size: int = 10, split: str = "held-out", learned_only: bool = False,
                   on_family: Callable[[str], None] | None = None) -> dict[str, dict[str, dict[str, Any]]]:
    """The generalisation table's figures: ``{family: {contender: summary}}`` (`contenders`, episodes left out),
    every contender facing the same layouts and tasks, all under the policy's own MDP (without one, the generalist
    preset's) and so to one episode cap (`contenders`).
    `learned_only` runs the learned policy's two columns alone (the baselines' do not depend on the policy);
    `on_family` is called with each family's name once it is done."""
    unknown = sorted(set(families) - set(FAMILIES))
    if unknown:
        raise ValueError(f"unknown famil{'ies' if len(unknown) > 1 else 'y'} {', '.join(unknown)}; choose from "
                         f"{', '.join(FAMILIES)}")
    if learned_only and policy is None:
        raise ValueError("learned_only needs a policy")
    mdp = MDPConfig(**policy.mdp) if policy is not None else preset_mdp("generalist")
    columns = contenders(policy, mdp)[:2 if learned_only else None]
    results: dict[str, dict[str, dict[str, Any]]] = {}
    for family in families:
        results[family] = {}
        for label, actor, memory in columns:
            report = evaluate_family(actor, family, tasks, seed, memory, per_size, split=split)
            report.pop("episodes")
            results[family][label] = report
        if on_family is not None:
            on_family(family)
    return results


def table(results: dict[str, dict[str, dict[str, Any]]], families: Sequence[str]) -> list[str]:
    """Success rate and mean path / shortest per family (rows) and contender (columns)."""
    labels = list(next(iter(results.values())))
    width = max(len(label) for label in labels) + 2
    lines = [f"{'family':<11}" + "".join(f"{label:>{width}}" for label in labels)]
    for family in families:
        cells = []
        for label in labels:
            r = results[family][label]
            ratio = r["optimal_ratio"]["mean"]
            cells.append(f"{r['success_rate']:.3f} / {'-' if ratio is None else f'{ratio:.2f}'}")
        lines.append(f"{family:<11}" + "".join(f"{c:>{width}}" for c in cells))
    lines.append("cells: success rate / mean path length over shortest (successful episodes)")
    first = next(iter(results.values()))[labels[0]]
    lines.append(f"every column: localisation {first['localisation']}; cap {first['cap_rule']}")
    lines.append("beyond the observation: untrained+loop memory and learned+loop memory use the AGV's own cell; "
                 f"bug2 {BASELINE_USES['bug2']}; mapping {BASELINE_USES['mapping']}; astar {BASELINE_USES['astar']}")
    return lines
