"""Evaluation: the paper's statistics with failures at the cap, optimal ratios, and loops made visible."""

import json

import numpy as np
import pytest

from agv_mujoco.cli import main
from agv_mujoco.maps.layout import Layout
from agv_mujoco.runs.evaluation import BUMP_WINDOW, evaluate, report, stats


class ScriptedPolicy:
    """Duck-typed Policy: acts from the observation (or a batch of them) with a fixed rule."""

    mdp: dict = {}
    tau = 1.0

    def __init__(self, rule):
        self.rule = rule

    def q_values(self, obs):
        return np.eye(4)[np.broadcast_to(self.rule(obs), obs.shape[:-1])]

    def allowed(self, action_mask):
        return None

    def act(self, obs, mode="greedy", rng=None, tau=None, action_mask=None):
        return int(self.rule(obs))

    def choose(self, q, allowed, mode="greedy", rngs=None, tau=None):
        return np.argmax(q, axis=-1)


def shuttle(obs):
    """Right when the left neighbour is blocked, else left: shuttles between the first two cells."""
    return np.where(obs[..., 4] == -1, 3, 2)


CORRIDOR = Layout.from_text("S..G\n....\n")


def test_a_straight_policy_succeeds_with_ratio_one():
    result = evaluate(ScriptedPolicy(lambda obs: 3), CORRIDOR, tasks=3)
    assert result["success_rate"] == 1.0
    assert result["path_length"] == {"median": 3.0, "mean": 3.0, "max": 3.0, "min": 3.0, "std": 0.0}
    assert result["optimal_ratio"]["mean"] == 1.0
    episode = result["episodes"][0]
    assert episode["path"] == [[0, 0], [0, 1], [0, 2], [0, 3]] and episode["optimal"] == 3
    assert episode["failure"] is None


def test_bumping_and_looping_are_counted_and_failures_sit_at_the_cap():
    bump = evaluate(ScriptedPolicy(lambda obs: 0), CORRIDOR, tasks=2)  # up, into the map border, forever
    assert bump["failures"] == {"looped": 0, "bumped": 2, "belief": 0}
    assert bump["path_length"]["max"] == bump["cap"] and bump["success_rate"] == 0.0
    assert bump["optimal_ratio"]["mean"] is None
    loop = evaluate(ScriptedPolicy(shuttle), CORRIDOR, tasks=1)
    assert loop["failures"] == {"looped": 1, "bumped": 0, "belief": 0}
    assert loop["episodes"][0]["collisions"] == 0
    assert bump["cap"] > BUMP_WINDOW


def test_report_statistics_count_failures_at_the_cap():
    episodes = [{"success": True, "steps": 20, "optimal": 18, "failure": None},
                {"success": True, "steps": 18, "optimal": 18, "failure": None},
                {"success": False, "steps": 300, "optimal": 18, "failure": "looped"}]
    result = report(episodes, {})
    assert result["success_rate"] == pytest.approx(2 / 3)
    assert result["path_length"]["mean"] == pytest.approx(338 / 3)
    assert result["path_length"]["std"] == pytest.approx(np.std([20, 18, 300]))
    assert result["optimal_ratio"]["max"] == pytest.approx(20 / 18)
    assert stats([])["mean"] is None


def test_random_tasks_are_drawn_among_free_cells_and_reproducible():
    policy = ScriptedPolicy(lambda obs: 3)
    a = evaluate(policy, "paper-10", tasks=20, seed=4, task="random")
    b = evaluate(policy, "paper-10", tasks=20, seed=4, task="random")
    assert a["episodes"] == b["episodes"]
    assert len({(tuple(e["start"]), tuple(e["goal"])) for e in a["episodes"]}) > 10


def test_eval_command_writes_the_documented_json(tmp_path, capsys):
    from agv_mujoco.agents import DQNLearner, preset
    from agv_mujoco.agents.policy import save_checkpoint
    from agv_mujoco.envs.mdp import MDPConfig

    learner = DQNLearner(preset("bper"), 6, 4, seeds=0)
    save_checkpoint(tmp_path / "p.pt", learner.online.member_state_dict(0), learner.spec, learner.config,
                    MDPConfig().to_dict(), 0.2, {})
    out = tmp_path / "r.json"
    assert main(["eval", "--policy", str(tmp_path / "p.pt"), "--map", "paper-10", "--tasks", "4", "--mode",
                 "softmax", "--json", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "success rate" in printed and "looped" in printed
    data = json.loads(out.read_text())
    assert {"tasks", "success_rate", "path_length", "optimal_ratio", "episodes"} <= set(data)
    assert set(data["episodes"][0]) >= {"map", "start", "goal", "success", "steps", "optimal", "path"}
    assert data["tau"] == 0.2 and data["tasks"] == 4


def test_loop_memory_breaks_the_loop_that_plain_greedy_cannot():
    plain = evaluate(ScriptedPolicy(shuttle), CORRIDOR, tasks=1)
    remembered = evaluate(ScriptedPolicy(shuttle), CORRIDOR, tasks=1, loop_memory=True)
    assert plain["success_rate"] == 0.0 and remembered["success_rate"] == 1.0
    assert remembered["loop_memory"] and remembered["path_length"]["max"] < 60
    straight = evaluate(ScriptedPolicy(lambda obs: 3), CORRIDOR, tasks=1, loop_memory=True)
    assert straight["episodes"][0]["steps"] == 3  # without a revisit it is exactly greedy
    with pytest.raises(ValueError, match="greedy"):
        evaluate(ScriptedPolicy(shuttle), CORRIDOR, tasks=1, mode="softmax", loop_memory=True)


def test_shipped_policies_load_and_reach_the_goal(capsys):
    from pathlib import Path

    from agv_mujoco.agents import load_policy

    folder = Path(__file__).resolve().parents[1] / "policies"
    for path in sorted(folder.glob("*.pt")):
        assert path.stat().st_size < 1_000_000
        assert path.with_suffix(".md").exists(), f"{path.name} has no card"
        load_policy(path)
    assert main(["eval", "--policy", str(folder / "bper-paper10.pt"), "--map", "paper-10", "--tasks", "3"]) == 0
    assert "success rate  1.000" in capsys.readouterr().out


@pytest.mark.parametrize(("policy_name", "map_spec", "task", "mode", "loop_memory"), [
    ("bper-paper10.pt", "paper-10", "fixed", "greedy", False),
    ("bper-paper10.pt", "paper-10", "random", "greedy", False),
    ("bper-paper10-6d.pt", "paper-10", "random", "greedy", True),
    ("bper-paper10-random.pt", "paper-10", "random", "greedy", False),
    ("bper-random10.pt", "random:10x10", "fixed", "greedy", True),
    ("bper-random10.pt", "mixed sizes", "random", "greedy", False),
    ("bper-paper10.pt", "paper-10", "fixed", "softmax", False),
    ("bper-paper10-6d.pt", "paper-10", "random", "softmax", False),
    ("bper-random10.pt", "mixed sizes", "random", "softmax", False),
])
def test_batched_evaluation_reports_what_one_by_one_does(policy_name, map_spec, task, mode, loop_memory):
    """Grid episodes side by side in a GridVectorEnv: the same tasks, paths and report as one at a time, greedy
    or sampled (each softmax episode has its own random stream)."""
    from pathlib import Path

    from agv_mujoco.agents import load_policy
    from agv_mujoco.maps.generators import random_layout, warehouse_layout
    from agv_mujoco.maps.specs import LayoutSource

    policy = load_policy(Path(__file__).resolve().parents[1] / "policies" / policy_name)
    if map_spec == "mixed sizes":
        map_spec = LayoutSource("mixed", layouts=(random_layout(6, 9, seed=1), warehouse_layout(14, 12, seed=2),
                                                  random_layout(10, 10, seed=3)))
    kwargs = {"tasks": 40, "seed": 5, "task": task, "mode": mode, "loop_memory": loop_memory}
    one_by_one = evaluate(policy, map_spec, envs=1, **kwargs)
    batched = evaluate(policy, map_spec, envs=7, **kwargs)
    assert batched["episodes"] == one_by_one["episodes"]
    assert batched == one_by_one
    if mode == "softmax":  # it really sampled: on the same tasks it takes paths that greedy acting does not
        greedy = evaluate(policy, map_spec, envs=7, **(kwargs | {"mode": "greedy"}))
        assert [e["path"] for e in batched["episodes"]] != [e["path"] for e in greedy["episodes"]]
    assert len({(tuple(e["start"]), tuple(e["goal"])) for e in batched["episodes"]}) > (1 if task == "random" else 0)
