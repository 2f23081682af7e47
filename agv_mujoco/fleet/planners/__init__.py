"""Fleet planners by name: ``prioritised`` (space-time reservations), ``pibt``, ``windowed-lns`` (a PIBT-rolled
window repaired by large-neighbourhood search, the League of Robot Runners 2023 winner's scheme; ``windowed-lns-deep``
tries four times as many repairs per step), ``inheritance``
(a decentralised rule on the fleet observation, the learned fleet policy's baseline), ``random``, ``one-way-pibt``
(PIBT on a guidance graph of one-way streets), and the planners a policy file drives (`policy_planner`, chosen with
`--policy`): a fleet policy on every AGV, executed by one of `EXECUTIONS` (``cs-pibt``: the collision shield;
``learned``: its execution rules or the network alone), or PIBT on a learned guidance graph (``guided-pibt``).

The registry is open: `register_planner` makes a planner class (or any factory returning a `Planner`) selectable by
name everywhere a planner is named, ``agv fleet --planner NAME`` included, as `register_encoder` does for the
learner's observation encoders.  A name is matched in either English spelling (``prioritized`` is ``prioritised``,
`agv_mujoco.core.spelling`)."""

from __future__ import annotations

from collections.abc import Callable

from agv_mujoco.agents.policy import Policy
from agv_mujoco.core.spelling import canonical_choice
from agv_mujoco.fleet.guidance_graph import OneWayStreets
from agv_mujoco.fleet.planners.base import Planner
from agv_mujoco.fleet.planners.execution_rules import NO_RULES
from agv_mujoco.fleet.planners.guided import GuidedPIBTPlanner, LearnedGuidance
from agv_mujoco.fleet.planners.inheritance import InheritancePlanner
from agv_mujoco.fleet.planners.learned import LearnedPlanner
from agv_mujoco.fleet.planners.pibt import PIBTPlanner
from agv_mujoco.fleet.planners.prioritised import PrioritisedPlanner
from agv_mujoco.fleet.planners.random_moves import RandomPlanner
from agv_mujoco.fleet.planners.shield import ShieldedPlanner
from agv_mujoco.fleet.planners.windowed import DEFAULT_ITERATIONS, WindowedLNSPlanner

PlannerFactory = Callable[[], Planner]
PLANNERS: dict[str, PlannerFactory] = {}
"""Planners that need no file, by name, in the order registered; the learned one is built from a policy with
`LearnedPlanner(load_policy(path))`."""


def register_planner(name: str, factory: PlannerFactory) -> None:
    """Make ``factory()`` selectable as the planner `name` (`make_planner`, ``agv fleet --planner``); registering a
    name again replaces its factory."""
    if not name or not name.replace("-", "").replace("_", "").isalnum():
        raise ValueError(f"a planner name is letters, digits, '-' and '_', got {name!r}")
    PLANNERS[name] = factory


def planner_name(name: str) -> str:
    """The registered name `name` spells (itself or its other English spelling), or ValueError listing them."""
    found = canonical_choice(name, PLANNERS)
    if found is None:
        raise ValueError(f"unknown planner {name!r}; choose one of {', '.join(PLANNERS)} (or --policy FILE)")
    return found


def make_planner(name: str) -> Planner:
    """A fresh planner of the registered `name`."""
    return PLANNERS[planner_name(name)]()


EXECUTIONS = ("shield", "rules", "network")
"""How a fleet policy's AGVs execute the network's choices: ``shield``, PIBT ranking each AGV's moves by the network's
values (CS-PIBT, `agv_mujoco.fleet.planners.shield`: centralised, collision-free); ``rules``, the greedy choice
with the right of way and unjamming (`agv_mujoco.fleet.planners.execution_rules`, decentralised); ``network``, the
greedy choice alone."""
DEFAULT_EXECUTION = "rules"
"""Decentralised by default: the shield turns the fleet policy into a centralised planner, a different thing to
run, which a user chooses (docs/explanation/fleet.md)."""


def policy_planner(policy: Policy, execution: str = DEFAULT_EXECUTION) -> Planner:
    """The planner a policy file drives: PIBT on its guidance graph for a guidance policy (``meta["guidance"]``),
    else the policy on every AGV, executed as `execution` says (a single-AGV policy has no fleet channels and
    always acts alone, `LearnedPlanner`)."""
    if execution not in EXECUTIONS:
        raise ValueError(f"unknown execution {execution!r}; choose one of {', '.join(EXECUTIONS)}")
    if "guidance" in policy.meta:
        return GuidedPIBTPlanner(LearnedGuidance(policy))
    if "fleet_observation" not in policy.meta:
        return LearnedPlanner(policy)
    if execution == "shield":
        return ShieldedPlanner(policy)
    return LearnedPlanner(policy, NO_RULES if execution == "network" else None)


for _name, _factory in (("prioritised", PrioritisedPlanner), ("pibt", PIBTPlanner),
                        ("inheritance", InheritancePlanner), ("random", RandomPlanner),
                        ("windowed-lns", WindowedLNSPlanner),
                        ("windowed-lns-deep", lambda: WindowedLNSPlanner(iterations=4 * DEFAULT_ITERATIONS)),
                        ("one-way-pibt", lambda: GuidedPIBTPlanner(OneWayStreets()))):
    register_planner(_name, _factory)

__all__ = ["DEFAULT_EXECUTION", "EXECUTIONS", "PLANNERS", "GuidedPIBTPlanner", "InheritancePlanner", "LearnedPlanner",
           "PIBTPlanner", "Planner", "PlannerFactory", "PrioritisedPlanner", "RandomPlanner", "ShieldedPlanner",
           "WindowedLNSPlanner", "make_planner", "planner_name", "policy_planner", "register_planner"]
