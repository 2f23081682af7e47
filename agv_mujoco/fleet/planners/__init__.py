"""Fleet planners by name: ``prioritised`` (space-time reservations), ``pibt``, ``inheritance`` (a decentralised
rule on the fleet observation, the learned fleet policy's baseline), ``random``, and ``learned`` (a policy file on
every AGV, chosen with `--policy`)."""

from __future__ import annotations

from agv_mujoco.fleet.planners.base import Planner
from agv_mujoco.fleet.planners.inheritance import InheritancePlanner
from agv_mujoco.fleet.planners.learned import LearnedPlanner
from agv_mujoco.fleet.planners.pibt import PIBTPlanner
from agv_mujoco.fleet.planners.prioritised import PrioritisedPlanner
from agv_mujoco.fleet.planners.random_moves import RandomPlanner

PLANNERS: dict[str, type[Planner]] = {"prioritised": PrioritisedPlanner, "pibt": PIBTPlanner,
                                      "inheritance": InheritancePlanner, "random": RandomPlanner}
"""Planners that need no file; the learned one is built from a policy with `LearnedPlanner(load_policy(path))`."""


def make_planner(name: str) -> Planner:
    if name not in PLANNERS:
        raise ValueError(f"unknown planner {name!r}; choose one of {', '.join(PLANNERS)} (or --policy FILE)")
    return PLANNERS[name]()


__all__ = ["PLANNERS", "InheritancePlanner", "LearnedPlanner", "PIBTPlanner", "Planner", "PrioritisedPlanner",
           "RandomPlanner", "make_planner"]
