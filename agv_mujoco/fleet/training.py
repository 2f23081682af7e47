"""Training the fleet policy: parameter sharing on the project's DQN core, every AGV one of the learner's envs.

One `DQNLearner` member learns from every AGV of a `FleetGrid` at once: each AGV acts on its own
`fleet_heuristic_observations` row (the map's distance field is in it, see that module), all AGVs' transitions go
into the one replay buffer, and the member takes one update per fleet step.  An AGV's arrival at its goal ends its
transition (the next task starts a new one).  The exploration schedules advance every `segment` fleet steps, the
"episode" of a lifelong run, and every `restart` fleet steps the AGVs start afresh from new cells (a jam in one long
run would otherwise fill the buffer with itself).  A curriculum trains on fewer AGVs first (`stages`).  A stage
whose AGV count is `DRAWN` trains across maps and densities instead: every restart draws a generated warehouse, its
AGV count (6-15 % of its free cells) and its task kind (`generated_maps.draw_map`, the maps the guidance graph
trains on, never a benchmark's), so one network meets many layouts and crowds rather than one map at one density.

Snapshot selection: every `validate_every` fleet steps of the last stage, the greedy policy runs `VALIDATION_STEPS`
steps on validation seeds (`VALIDATION_SEEDS`, which no figure uses) -- on the training map, or, after a drawn
stage, on the generated `generated_maps.VALIDATION_MAPS` at their densities (one seed each) -- and the weights that
completed the most tasks with at most `MAX_CONFLICT_RATE` conflicts per 1000 AGV-steps are the ones kept
(value-based learners oscillate; the last weights are not the best ones).

The reward is shaped for the fleet, not Eq. 3 (`FleetShaping`, every term named): progress along the goal's
distance field, a conflict penalty, a penalty for entering a cell an AGV of precedence may also step into (the
right of way), a penalty for standing in the way of an AGV of precedence that wants the cell, and a goal bonus.

With `shield` the network trains for the collision shield it will run under (`agv_mujoco.fleet.planners.shield`,
CS-PIBT): the behaviour policy's action is each AGV's first preference and its Q-values order the rest, PIBT
executes, and the executed action is the one stored.  Moves into another AGV's cell are then the shield's to
resolve, so the mask the learner sees is the map's alone (shelves and walls), the right-of-way and in-the-way
terms are off (`SHIELD_SHAPING`: no conflict can happen, and who yields is PIBT's decision, not the AGV's), and
validation runs the shielded policy.

With `one_way` the network acts on the ``fleet-heuristic-one-way`` observation (each move's drop of the least cost
to the goal over the one-way streets' guidance graph, `agv_mujoco.fleet.guidance_graph`) and its progress reward is
that drop too instead of the distance's: it learns for the graph ``one-way-pibt`` ranks by (the whole cost of a task
is still paid once, summed over its steps), and decides itself where to leave it.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass

import numpy as np

from agv_mujoco.agents import DQNLearner, preset
from agv_mujoco.agents.dqn import DQNConfig
from agv_mujoco.agents.policy import Policy, save_checkpoint
from agv_mujoco.fleet.conflicts import N_FLEET_ACTIONS, WAIT
from agv_mujoco.fleet.generated_maps import draw_map, validation_maps
from agv_mujoco.fleet.grid import FleetGrid
from agv_mujoco.fleet.guidance_graph import GuidedCosts
from agv_mujoco.fleet.lanes import cell_lane_features
from agv_mujoco.fleet.observation import (
    LANES_KIND,
    OBSERVATION_DIMS,
    OBSERVATION_KIND,
    ONE_WAY_KIND,
    channel,
    fleet_heuristic_observations,
    neighbour_table,
)
from agv_mujoco.fleet.planners.execution_rules import NO_RULES
from agv_mujoco.fleet.planners.learned import LearnedPlanner, one_way_costs
from agv_mujoco.fleet.planners.shield import CollisionShield, ShieldedPlanner, map_masks
from agv_mujoco.fleet.runner import run_grid
from agv_mujoco.fleet.tasks import TaskKind
from agv_mujoco.maps.layout import Layout, action_names

FLEET_ACTIONS = action_names(N_FLEET_ACTIONS)
VALIDATION_SEEDS = (1000, 1001, 1002)
VALIDATION_STEPS = 400
MAX_CONFLICT_RATE = 0.5
DRAWN = 0
"""A stage's AGV count that means: a generated map, AGV count and task kind drawn at every restart (module doc)."""


@dataclass(frozen=True)
class FleetShaping:
    """The fleet policy's training reward per AGV and step (each term is added when it applies)."""

    progress: float = 1.0
    """Times the drop of the AGV's distance-field distance to its goal (-1, 0 or +1 per step), or with `one_way`
    training of its least cost over the one-way streets (-3 to +3)."""
    step: float = -0.1
    """Every step: time costs."""
    goal: float = 5.0
    """Reaching the goal (the transition ends there)."""
    conflict: float = -3.0
    """A move refused because of another AGV (vertex, swap, rotation)."""
    bump: float = -1.0
    """A move into a shelf or wall."""
    right_of_way: float = -2.0
    """A move into a cell next to another AGV of precedence (``rival_first``), whether or not it moved there too."""
    in_the_way: float = -2.0
    """Staying put while an AGV of precedence wants this AGV's cell, or while pushed (priority inherited)."""


SHIELD_SHAPING = FleetShaping(right_of_way=0.0, in_the_way=0.0)
"""The reward under the collision shield: progress, time, the goal, bumps (`train_fleet_policy`'s `shield`)."""


def shaped_rewards(obs: np.ndarray, actions: np.ndarray, before: np.ndarray, after: np.ndarray,
                   arrived: np.ndarray, refused: np.ndarray, bumped: np.ndarray, moved: np.ndarray,
                   shaping: FleetShaping) -> np.ndarray:
    """`FleetShaping` for one fleet step: `obs` the observations acted on, `before` / `after` each AGV's distance
    to the goal it held during the step, the rest per-AGV flags of the step's resolution."""
    moves = actions < WAIT
    into = np.zeros_like(moves)
    into[moves] = channel(obs, "rival_first")[moves, actions[moves]]
    wanted = (channel(obs, "agv_wants_mine") & channel(obs, "agv_first")).any(axis=1) | (obs[:, -1] > 0.5)
    return (shaping.progress * (before - np.where(arrived, 0, after)) + shaping.step + shaping.goal * arrived
            + shaping.conflict * refused + shaping.bump * bumped + shaping.right_of_way * into
            + shaping.in_the_way * (wanted & ~moved)).astype(np.float32)


def costs_to_goal(fleet: FleetGrid, guided: GuidedCosts | None) -> np.ndarray:
    """(N,) what the progress reward counts down: every AGV's distance to its goal, or with `guided` (`one_way`
    training) its least cost over the one-way streets."""
    return fleet.goal_distances() if guided is None else guided.at(fleet, fleet.cells[:, None])[:, 0]


def fleet_learner_config(gamma: float = 0.8, **overrides) -> DQNConfig:
    """The `bper` preset (prioritised replay, the hybrid epsilon/Boltzmann acting) sized for a fleet: double
    targets, a short horizon (gamma 0.8: the decisions are local), blocked moves masked, a buffer that holds a few
    thousand fleet steps, epsilon decayed per segment."""
    return preset("bper", double=True, gamma=gamma, lr=5e-4, hidden=(128, 128), batch_size=64, buffer_size=50_000,
                  learning_starts=1000, target_sync=250, mask_blocked=True, eps_decay=0.85, eps_min=0.02,
                  eps_floor_episodes=0, eps_final=0.02, tau_start=0.1, tau_min=0.05, tau_max=0.3, **overrides)


def validate(learner: DQNLearner, layout: Layout, agvs: int, tasks: TaskKind,
             shield: bool = False, observation: str = OBSERVATION_KIND) -> tuple[int, float]:
    """Greedy tasks completed and conflicts per 1000 AGV-steps of the learner's current weights on the validation
    seeds, the network alone (`NO_RULES`: the selection judges what was learned, not the execution rules) or,
    trained for it, under the collision shield; with `agvs` `DRAWN`, on the generated validation maps, one seed
    each."""
    policy = policy_of(learner, observation)
    planner = ShieldedPlanner(policy) if shield else LearnedPlanner(policy, NO_RULES)
    runs = ([(m, n, kind, VALIDATION_SEEDS[0]) for m, n, kind in validation_maps()] if agvs == DRAWN else
            [(layout, agvs, tasks, s) for s in VALIDATION_SEEDS])
    reports = [run_grid(m, n, planner, VALIDATION_STEPS, seed=s, tasks=kind).report for m, n, kind, s in runs]
    return (sum(r["tasks_completed"] for r in reports),
            float(np.mean([r["conflicts_per_1000_agv_steps"] for r in reports])))


def policy_of(learner: DQNLearner, kind: str = OBSERVATION_KIND) -> Policy:
    """The learner's current weights as the `Policy` a saved file would load as (acting on observation `kind`)."""
    return Policy.of(learner.online.member_state_dict(0), learner.spec, learner.config, {},
                     learner.members[0].temperature.value, {"fleet_observation": kind}, FLEET_ACTIONS)


def train_fleet_policy(layout: Layout, stages: Sequence[tuple[int, int]], seed: int = 0,
                       tasks: TaskKind = "shelves", segment: int = 100, restart: int = 500,
                       validate_every: int = 1000, shaping: FleetShaping | None = None,
                       config: DQNConfig | None = None, shield: bool = False, lanes: bool = False,
                       one_way: bool = False, progress: Callable[[str], None] | None = None
                       ) -> tuple[DQNLearner, dict]:
    """Train one shared Q-network on `stages` [(AGVs or `DRAWN`, fleet steps), ...] in order, a fresh fleet every
    `restart` steps (seeded from `seed`, the stage and the restart), with `shield` under the collision shield
    (module doc), with `lanes` on the ``fleet-heuristic-lanes`` observation, with `one_way` on the
    ``fleet-heuristic-one-way`` one and its progress (module doc); returns the learner holding the
    selected weights and a summary (per segment: tasks, conflicts; per validation: tasks, conflicts)."""
    shaping = shaping or (SHIELD_SHAPING if shield else FleetShaping())
    executor = CollisionShield() if shield else None

    def masks_of(fleet: FleetGrid, table: np.ndarray) -> np.ndarray:
        return map_masks(table, fleet) if shield else fleet.action_masks()

    config = config or fleet_learner_config()
    observation = ONE_WAY_KIND if one_way else LANES_KIND if lanes else OBSERVATION_KIND
    learner = DQNLearner(config, OBSERVATION_DIMS[observation], N_FLEET_ACTIONS, seed)
    began = time.perf_counter()
    history, validations = [], []
    best: tuple[int, dict] | None = None
    for index, (stage_agvs, steps) in enumerate(stages):
        last_stage = index == len(stages) - 1
        returns, tasks_done, conflicts = 0.0, 0, 0
        for step in range(1, steps + 1):
            if (step - 1) % restart == 0:
                start_seed = int(np.random.SeedSequence([seed, index, step]).generate_state(1)[0])
                ground, agvs, kind = layout, stage_agvs, tasks
                if stage_agvs == DRAWN:
                    ground, agvs, kind = draw_map(np.random.default_rng(start_seed))
                fleet = FleetGrid(ground, agvs, kind, start_seed)
                table = neighbour_table(fleet)
                lane_table = cell_lane_features(ground) if lanes or one_way else None
                guided = one_way_costs(fleet) if one_way else None
                obs, masks = fleet_heuristic_observations(fleet, table, lane_table, guided), masks_of(fleet, table)
                if executor is not None:
                    executor.reset(fleet, start_seed)
            chosen, q = learner.act(obs[None], masks[None])
            actions = chosen[0]
            if executor is not None:  # the behaviour policy's choice first, then the network's order
                values = q[0].copy()
                values[np.arange(fleet.n), actions] = np.inf
                actions = executor.shielded(fleet, values)
            before = costs_to_goal(fleet, guided)
            result = fleet.step(actions)
            res = result.resolution
            after = costs_to_goal(fleet, guided)  # the goals just reached already replaced
            rewards = shaped_rewards(obs, actions, before, after, result.arrived, res.conflicts, res.bumped,
                                     res.moved, shaping)
            next_obs, next_masks = (fleet_heuristic_observations(fleet, table, lane_table, guided),
                                    masks_of(fleet, table))
            learner.observe(obs[None], actions[None], rewards[None], next_obs[None], result.arrived[None],
                            next_masks[None])
            obs, masks = next_obs, next_masks
            returns += float(rewards.sum())
            tasks_done += int(result.arrived.sum())
            conflicts += int(res.conflicts.sum())
            if step % segment == 0:
                learner.end_episode(0, returns / agvs)
                row = {"stage": index, "agvs": agvs, "step": step, "tasks_per_100_steps": 100.0 * tasks_done / segment,
                       "conflicts_per_1000_agv_steps": 1000.0 * conflicts / (segment * agvs),
                       "epsilon": learner.members[0].epsilon.value, "seconds": time.perf_counter() - began}
                history.append(row)
                if progress is not None:
                    progress(f"stage {index} ({agvs} AGVs) step {step}: {row['tasks_per_100_steps']:.1f} tasks / 100 "
                             f"steps, {row['conflicts_per_1000_agv_steps']:.2f} conflicts / 1000 AGV-steps, "
                             f"epsilon {row['epsilon']:.3f}, {row['seconds']:.0f} s")
                returns, tasks_done, conflicts = 0.0, 0, 0
            if last_stage and step % validate_every == 0:
                done, rate = validate(learner, layout, stage_agvs, tasks, shield, observation)
                validations.append({"step": step, "tasks": done, "conflicts_per_1000_agv_steps": rate})
                if rate <= MAX_CONFLICT_RATE and (best is None or done > best[0]):
                    best = (done, {k: v.clone() for k, v in learner.online.member_state_dict(0).items()})
                if progress is not None:
                    progress(f"validation at step {step}: {done} tasks, {rate:.2f} conflicts / 1000 AGV-steps")
    if best is not None:
        learner.online.load_member_state_dict(0, best[1])
    summary = {"stages": [list(s) for s in stages], "seed": seed, "tasks": tasks, "segment": segment,
               "restart": restart, "validate_every": validate_every, "validation_seeds": list(VALIDATION_SEEDS),
               "validation_steps": VALIDATION_STEPS, "selected_validation_tasks": None if best is None else best[0],
               "shaping": asdict(shaping), "shield": shield, "observation": observation,
               "seconds": time.perf_counter() - began, "history": history,
               "validations": validations}
    return learner, summary


def save_fleet_policy(path, learner: DQNLearner, summary: dict) -> None:
    """Write the trained member as an ordinary policy file that `agv fleet --policy` runs on every AGV; its meta
    names the observation (the summary's, `OBSERVATION_KIND` or `LANES_KIND`) so the planner builds the same one."""
    save_checkpoint(path, learner.online.member_state_dict(0), learner.spec, learner.config, {},
                    learner.members[0].temperature.value,
                    {"fleet_observation": summary.get("observation", OBSERVATION_KIND), "fleet_training": summary},
                    actions=FLEET_ACTIONS)
