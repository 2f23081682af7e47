"""The protective field (agents.protective_field): the safety layer stop_wait's A* and a trained planner run under.
It halts (or refuses the move towards) a moving body the LiDAR senses, leaves the planner alone otherwise, and
stop_wait is A* under it."""

from __future__ import annotations

import numpy as np
import pytest

from agv_mujoco.agents.baseline_registry import make_baseline
from agv_mujoco.agents.protective_field import GuardedPolicy, ProtectiveField, SensedFloor
from agv_mujoco.envs.agv_env import AGVEnv
from agv_mujoco.envs.mdp import MDPConfig
from agv_mujoco.maps.layout import WAIT

UP, DOWN, LEFT, RIGHT = range(4)


def _field(rule: str, moving: list[tuple[int, int]], radius: float = 2.0) -> ProtectiveField:
    field = ProtectiveField(rule, radius)
    field.floor = SensedFloor((12, 12))
    for cell in moving:
        field.floor.moving[cell] = True
    return field


def test_the_halt_field_stops_every_move_while_a_sensed_moving_body_is_within_its_radius():
    field = _field("halt", [(5, 7)])
    assert [field.guard((5, 5), a) for a in (UP, DOWN, LEFT, RIGHT, WAIT)] == [WAIT] * 5
    far = _field("halt", [(5, 8)])  # 3 cells: outside the field
    assert [far.guard((5, 5), a) for a in (UP, DOWN, LEFT, RIGHT, WAIT)] == [UP, DOWN, LEFT, RIGHT, WAIT]
    assert _field("halt", [(5, 8)], radius=3.0).guard((5, 5), LEFT) == WAIT


def test_the_directional_field_refuses_only_the_moves_that_end_near_a_sensed_moving_body():
    field = _field("directional", [(5, 8)])
    # From (5, 5): right ends 2 cells from the body, up and down sqrt(10) > 2, left 4.
    assert [field.guard((5, 5), a) for a in (UP, DOWN, LEFT, RIGHT, WAIT)] == [UP, DOWN, LEFT, WAIT, WAIT]
    near = _field("directional", [(5, 7)])  # inside the radius: the AGV may still step away from it
    assert [near.guard((5, 5), a) for a in (UP, DOWN, LEFT, RIGHT)] == [UP, DOWN, LEFT, WAIT]
    assert _field("halt", [(5, 7)]).guard((5, 5), LEFT) == WAIT
    assert _field("directional", []).guard((5, 5), RIGHT) == RIGHT  # nothing sensed: the planner's move


class _Always:
    """A planner stub that always wants the same move, on the memory observation."""

    mdp = MDPConfig(observation="memory").to_dict()

    def __init__(self, action: int) -> None:
        self.action = action

    def act(self, obs, mode="greedy", rng=None, tau=None, action_mask=None) -> int:
        return self.action


def _one_person() -> AGVEnv:
    env = AGVEnv("warehouse-20x30+dynamic:people=1,forklifts=0", task="random",
                 mdp_config=MDPConfig(observation="memory"))
    env.reset(seed=0)
    return env


def _beside_a_person(env: AGVEnv) -> tuple[tuple[int, int], int]:
    """Put the AGV on a free cell beside the first person; the person's cell and the move into it."""
    world = env.world
    person = tuple(int(v) for v in np.argwhere(world.occupied)[0])
    for action, (dr, dc) in enumerate(((1, 0), (-1, 0), (0, 1), (0, -1))):  # the move from there back to the person
        cell = (person[0] + dr, person[1] + dc)
        if env.layout.is_free(cell):
            world._cell = cell
            return person, action
    raise AssertionError("no free cell beside the person")


@pytest.mark.parametrize("rule", ["halt", "directional"])
def test_a_guarded_planner_waits_before_a_sensed_moving_person_and_moves_when_none_is_sensed(rule):
    env = _one_person()
    person, towards = _beside_a_person(env)
    guarded = GuardedPolicy(_Always(towards), ProtectiveField(rule))
    guarded.start_episode(env)
    obs = env._observe()
    guarded.field.floor.seen_free[person] = True  # an earlier scan saw the cell free: the person walked in
    assert guarded.act(obs, action_mask=env.action_masks()) == WAIT
    assert guarded.field.floor.moving[person]  # the field found the person in the LiDAR scan itself
    guarded.field.floor.seen_free[person] = False  # never seen free: a shelf to the field, so the planner drives
    assert guarded.act(obs, action_mask=env.action_masks()) == towards
    assert "LiDAR scan" in guarded.uses and rule in guarded.name


def test_stop_wait_is_astar_under_the_halt_field_on_the_fields_own_floor():
    env = _one_person()
    baseline = make_baseline("stop_wait", MDPConfig(observation="memory"))
    baseline.start_episode(env)
    assert baseline.field.rule == "halt" and baseline.field.radius == 2.0 and baseline.floor is baseline.field.floor
    baseline.act(env._observe(), action_mask=env.action_masks())
    assert baseline.floor.hit.any()  # one scan read, into the floor both use


def test_the_field_is_refused_without_a_scan_or_without_the_wait():
    with pytest.raises(ValueError, match="rule"):
        ProtectiveField("sideways")
    with pytest.raises(ValueError, match="radius"):
        ProtectiveField("halt", 0.0)
    paper = _Always(UP)
    paper.mdp = MDPConfig().to_dict()
    with pytest.raises(ValueError, match="LiDAR"):
        GuardedPolicy(paper, ProtectiveField())
    env = AGVEnv("warehouse-20x30", task="random", mdp_config=MDPConfig(observation="memory"))
    env.reset(seed=0)
    with pytest.raises(ValueError, match="moving obstacles"):
        GuardedPolicy(_Always(UP), ProtectiveField()).start_episode(env)


def test_agv_eval_drives_a_policy_under_the_field_and_says_so(tmp_path, capsys):
    import json

    from cli_helpers import agv

    out = tmp_path / "eval.json"
    code, stdout, err = agv(capsys, "eval", "--policy", "policies/agv-generalist.pt", "--map", "warehouse:20x20",
                            "--dynamic", "people=3,forklifts=0", "--task", "random", "--tasks", "2",
                            "--field", "directional", "--json", str(out), "--no-progress")
    assert code == 0, err
    report = json.loads(out.read_text())
    assert report["field"] == "directional" and report["dynamic"]["success_rate"] >= 0
    assert "under the directional protective field" in stdout

