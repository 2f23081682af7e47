"""Training a guidance graph for PIBT with the project's DQN core, on generated warehouses only.

The learner's observation is one of a cell's two decisions, its `lane_features` row (the axis, the parity of the
cell's line along it, which cells one and two steps away are free), its three actions the preference along that
axis (none, left or up, right or down; `agv_mujoco.fleet.planners.guided`), and a run is one decision of every
cell: a fleet runs PIBT on the guidance graph they make, and the reward of every choice is the run's throughput
over plain PIBT's on the same map, tasks and seed, minus 1 (a contextual bandit: each transition ends where it
starts, so gamma plays no part).

Decisions that look the same choose together: one transition per distinct feature row and run, acted on by the
learner's own epsilon-greedy rule, so an exploratory draw changes a whole class of decisions (the horizontal ones of
every even-row aisle cell, say) at once. A single cell's choice would move the fleet's throughput by less than the
tasks' noise; a class's choice moves it measurably, and while epsilon is small most classes keep their greedy
choice, so the reward tells the few that explored whether their draw was better. Each map is drawn at random (size,
shelf blocks, aisle width, dock rows, AGV density of 6-15 % of the free cells, shelf or uniform tasks), its
plain-PIBT throughput is run once and `draws_per_map` guidance draws are run against it.

Snapshot selection as for the fleet policy: every `validate_every` runs the greedy guidance runs on the
`VALIDATION_MAPS` (generated warehouses no training run draws, and no benchmark map), and the weights with the
highest mean throughput ratio over plain PIBT are kept.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import asdict, dataclass

import numpy as np

from agv_mujoco.agents import DQNLearner, preset
from agv_mujoco.agents.dqn import DQNConfig
from agv_mujoco.agents.policy import save_checkpoint
from agv_mujoco.fleet.generated_maps import VALIDATION_MAPS, VALIDATION_SEED, draw_map, validation_maps
from agv_mujoco.fleet.guidance_graph import STRENGTH
from agv_mujoco.fleet.lanes import FEATURES, lane_features
from agv_mujoco.fleet.planners.guided import CHOICES, GUIDANCE_KIND, GivenPreferences, GuidedPIBTPlanner, preferences_of
from agv_mujoco.fleet.planners.pibt import PIBTPlanner
from agv_mujoco.fleet.runner import run_grid
from agv_mujoco.fleet.tasks import TaskKind
from agv_mujoco.maps.layout import Layout

CHOICE_NAMES = ("none", "left-or-up", "right-or-down")
"""The three actions: no preference, or the preferred direction along the decision's axis."""


@dataclass(frozen=True)
class GuidanceTraining:
    runs: int = 600
    """Guided fleet runs (learner decisions), `draws_per_map` per drawn map."""
    draws_per_map: int = 4
    steps: int = 200
    """Fleet steps per run."""
    validate_every: int = 50


def guidance_learner_config(**overrides) -> DQNConfig:
    """The `dqn` preset as a contextual bandit over classes of decisions: epsilon-greedy per class, decayed per run to
    0.05, several updates per run (one run gives a few dozen transitions), a small network."""
    return preset("dqn", lr=1e-3, hidden=(64, 64), batch_size=64, buffer_size=20_000, learning_starts=256,
                  target_sync=50, gradient_steps=16, eps_decay=0.99, eps_min=0.05, eps_floor_episodes=0,
                  eps_final=0.05, **overrides)


def throughput(layout: Layout, agvs: int, planner, steps: int, seed: int, tasks: TaskKind) -> float:
    return run_grid(layout, agvs, planner, steps, seed=seed, tasks=tasks).report["tasks_completed"] / steps


def classes_of(layout: Layout) -> tuple[np.ndarray, np.ndarray]:
    """The distinct `lane_features` rows of `layout`'s decisions and, per decision, the row it has."""
    features = lane_features(layout)
    unique, inverse = np.unique(features, axis=0, return_inverse=True)
    return unique, inverse.ravel()


def validation_gain(learner: DQNLearner, baselines: list[float], steps: int) -> float:
    """Mean throughput ratio of the learner's greedy guidance over plain PIBT on the `VALIDATION_MAPS`."""
    ratios = []
    for (layout, agvs, tasks), base in zip(validation_maps(), baselines, strict=True):
        unique, inverse = classes_of(layout)
        greedy = np.argmax(learner.q_values(unique[None])[0], axis=1)
        planner = GuidedPIBTPlanner(GivenPreferences(preferences_of(greedy[inverse])))
        ratios.append(throughput(layout, agvs, planner, steps, VALIDATION_SEED, tasks) / base)
    return float(np.mean(ratios))


def validation_baselines(steps: int) -> list[float]:
    return [throughput(layout, agvs, PIBTPlanner(), steps, VALIDATION_SEED, tasks)
            for layout, agvs, tasks in validation_maps()]


def train_guidance(settings: GuidanceTraining = GuidanceTraining(), seed: int = 0,
                   config: DQNConfig | None = None,
                   progress: Callable[[str], None] | None = None) -> tuple[DQNLearner, dict]:
    """Train the guidance Q-network (see the module doc); returns the learner holding the selected weights and a
    summary (per run: map, AGVs, reward, epsilon; per validation: the gain)."""
    learner = DQNLearner(config or guidance_learner_config(), FEATURES, CHOICES, seed)
    rng = np.random.default_rng(seed)
    began = time.perf_counter()
    baselines = validation_baselines(settings.steps)
    history, validations = [], []
    best: tuple[float, dict] | None = None
    layout = agvs = tasks = base = unique = inverse = None
    for run in range(settings.runs):
        if run % settings.draws_per_map == 0:
            layout, agvs, tasks = draw_map(rng)
            run_seed = int(rng.integers(2**31))
            base = throughput(layout, agvs, PIBTPlanner(), settings.steps, run_seed, tasks)
            unique, inverse = classes_of(layout)
        actions, _ = learner.act(unique[None])
        planner = GuidedPIBTPlanner(GivenPreferences(preferences_of(actions[0][inverse])))
        guided = throughput(layout, agvs, planner, settings.steps, run_seed, tasks)
        reward = float(np.clip(guided / max(base, 1e-9) - 1.0, -1.0, 1.0))
        count = len(unique)
        learner.observe(unique[None], actions, np.full((1, count), reward, dtype=np.float32), unique[None],
                        np.ones((1, count), dtype=bool))
        learner.end_episode(0, reward)
        history.append({"run": run, "rows": layout.rows, "cols": layout.cols, "agvs": agvs, "tasks": tasks,
                        "classes": count, "pibt": base, "guided": guided, "reward": reward,
                        "epsilon": learner.members[0].epsilon.value})
        if (run + 1) % settings.validate_every == 0:
            gain = validation_gain(learner, baselines, settings.steps)
            validations.append({"run": run + 1, "gain": gain})
            if best is None or gain > best[0]:
                best = (gain, {k: v.clone() for k, v in learner.online.member_state_dict(0).items()})
            if progress is not None:
                recent = [h["reward"] for h in history[-settings.validate_every:]]
                progress(f"run {run + 1}: mean reward {np.mean(recent):+.3f}, epsilon "
                         f"{learner.members[0].epsilon.value:.3f}, validation {gain:.3f}x plain PIBT, "
                         f"{time.perf_counter() - began:.0f} s")
    if best is not None:
        learner.online.load_member_state_dict(0, best[1])
    summary = {"settings": asdict(settings), "seed": seed, "strength": STRENGTH, "seconds": time.perf_counter() - began,
               "validation_maps": [list(map(str, m)) for m in VALIDATION_MAPS], "validation_seed": VALIDATION_SEED,
               "selected_validation_gain": None if best is None else best[0], "validations": validations,
               "history": history}
    return learner, summary


def save_guidance(path, learner: DQNLearner, summary: dict) -> None:
    """Write the trained network as a policy file (`LearnedGuidance` reads it; ``agv fleet --policy FILE`` runs
    PIBT on its guidance graph)."""
    save_checkpoint(path, learner.online.member_state_dict(0), learner.spec, learner.config, {}, 0.0,
                    {"guidance": GUIDANCE_KIND, "strength": STRENGTH, "guidance_training": summary},
                    actions=CHOICE_NAMES)

