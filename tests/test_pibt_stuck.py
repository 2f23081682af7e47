"""PIBT's stuck rule: an AGV that has gone `STALL_STEPS` steps without getting closer to its goal outranks the
others (and leaves a guidance graph), which ends the deadlock spells that task age alone lets happen in a crowd."""

from __future__ import annotations

import pytest

from agv_mujoco.fleet import run_grid
from agv_mujoco.fleet.benchmarks.pogema import pogema_tasks
from agv_mujoco.fleet.guidance_graph import OneWayStreets
from agv_mujoco.fleet.planners import GuidedPIBTPlanner, PIBTPlanner
from agv_mujoco.fleet.planners.pibt import STALL_STEPS
from agv_mujoco.maps.benchmark_maps import benchmark_layout, wfi_warehouse

NEVER = 10**6
"""A stall no run reaches: the stuck rule switched off."""


def one_way_pibt(stall_steps: int = STALL_STEPS) -> GuidedPIBTPlanner:
    return GuidedPIBTPlanner(OneWayStreets(), stall_steps)


def crowded_warehouse_run(planner, seed: int) -> dict:
    """192 AGVs on POGEMA's warehouse for its 256 steps with the benchmark's tasks of `seed`, POGEMA's rules."""
    return run_grid(benchmark_layout("wfi_warehouse"), 192, planner, 256, seed=seed,
                    tasks=pogema_tasks(wfi_warehouse(), 192, seed, 256), allow_rotations=True).report


@pytest.mark.parametrize(("make", "seed"), [(PIBTPlanner, 0), (one_way_pibt, 111)], ids=["pibt", "one-way-pibt"])
def test_stuck_agvs_outranking_the_others_end_the_deadlock_spells_of_a_crowd(make, seed):
    """Runs of the benchmark's 128 seeds that deadlocked by task age alone: seed 0 for plain PIBT (5 spells),
    seed 111 for the one-way streets (its only one)."""
    by_age = crowded_warehouse_run(make(NEVER), seed)
    with_rule = crowded_warehouse_run(make(), seed)
    assert by_age["deadlocks"] > 0
    assert with_rule["deadlocks"] == 0
    assert by_age["collisions"]["total"] == with_rule["collisions"]["total"] == 0
    assert with_rule["tasks_completed"] > 0.9 * by_age["tasks_completed"]


def test_a_stall_shorter_than_a_step_is_refused():
    with pytest.raises(ValueError, match="stall_steps"):
        PIBTPlanner(stall_steps=0)
