"""The baselines of every generalisation table, each on maps where its behaviour is known (issue 11)."""

from __future__ import annotations

import numpy as np
import pytest

from agv_mujoco.agents.baseline_registry import BASELINE_NAMES, BASELINE_USES, make_baseline, untrained_policy
from agv_mujoco.agents.baselines import m_line
from agv_mujoco.cli import main
from agv_mujoco.envs.mdp import MDPConfig
from agv_mujoco.maps.generators import maze_layout, random_layout, u_trap_layout
from agv_mujoco.maps.layout import Layout
from agv_mujoco.runs.evaluation import evaluate

LOCAL = MDPConfig(observation="local")


def test_every_baseline_names_what_it_knows_beyond_the_observation():
    built = {name: make_baseline(name, LOCAL) for name in BASELINE_NAMES if name != "untrained"}
    assert {name: baseline.uses for name, baseline in built.items()} == {name: BASELINE_USES[name] for name in built}
    assert [name for name, baseline in built.items() if baseline.uses == "the observation only"] == ["random"]
    assert "own cell" in BASELINE_USES["untrained"] and "full map" in BASELINE_USES["astar"]
    with pytest.raises(ValueError, match="unknown baseline 'untrained'"):
        make_baseline("untrained")  # a Policy, made by untrained_policy


def test_astar_walks_shortest_paths():
    result = evaluate(make_baseline("astar", LOCAL), "random:15x15", tasks=30, task="random", seed=1)
    assert result["success_rate"] == 1.0
    assert all(e["steps"] == e["optimal"] for e in result["episodes"])


@pytest.mark.parametrize("spec", ["random:15x15:0.3", "maze:11x11"])
def test_mapping_planner_always_arrives_and_is_optimal_on_an_empty_floor(spec):
    result = evaluate(make_baseline("mapping", LOCAL), spec, tasks=25, task="random", seed=2)
    assert result["success_rate"] == 1.0
    assert all(e["collisions"] == 0 for e in result["episodes"])  # it never tries a sensed obstacle
    empty = Layout(np.zeros((12, 12), dtype=bool), (0, 0), (11, 11))
    assert evaluate(make_baseline("mapping", LOCAL), empty, tasks=5, task="random")["optimal_ratio"]["max"] == 1.0


def test_mapping_planner_needs_the_local_window():
    with pytest.raises(ValueError, match="local"):
        make_baseline("mapping", MDPConfig(observation="lidar"))


def test_bug2_completes_u_traps_that_block_the_straight_line():
    for seed in range(12):
        trap = u_trap_layout(16, 16, seed=seed)
        line = m_line(trap.start, trap.goal)
        assert any(trap.obstacles[c] for c in line), "the trap blocks the start-goal line"
        result = evaluate(make_baseline("bug2"), trap, tasks=1)
        assert result["success_rate"] == 1.0, trap.to_text()


def test_bug2_finds_the_exit_of_a_perfect_maze():
    result = evaluate(make_baseline("bug2"), maze_layout(11, 11, seed=4), tasks=1)
    assert result["success_rate"] == 1.0


def test_m_line_is_a_four_connected_digital_segment():
    line = m_line((2, 1), (7, 9))
    assert line[0] == (2, 1) and line[-1] == (7, 9) and len(line) == 5 + 8 + 1
    assert all(abs(a[0] - b[0]) + abs(a[1] - b[1]) == 1 for a, b in zip(line, line[1:], strict=False))


def test_random_baseline_is_uniform_and_rarely_optimal():
    baseline = make_baseline("random")
    rng = np.random.default_rng(0)
    counts = np.bincount([baseline.act(np.zeros(6), rng=rng) for _ in range(4000)], minlength=4)
    assert counts.min() > 900
    layout = random_layout(15, 15, 0.2, seed=0)
    result = evaluate(baseline, layout, tasks=20, task="random")
    assert result["success_rate"] < 1.0 or result["optimal_ratio"]["mean"] > 2


def test_untrained_network_has_the_learner_shape_and_acts_with_loop_memory():
    policy = untrained_policy(LOCAL)
    layout = random_layout(10, 10, 0.2, seed=5)
    result = evaluate(policy, layout, tasks=10, task="random", loop_memory=True)
    # Loop memory makes any greedy policy a complete search on a finite map (evaluation.LoopMemory).
    assert result["success_rate"] > 0.5 and result["loop_memory"]
    assert policy.spec["obs_dim"] == 6 + 3 + 81


def test_agv_eval_runs_baselines_by_name(capsys):
    assert (
        main(["eval", "--policy", "baseline:untrained", "--map", "random:10x10", "--task", "random", "--tasks", "3"])
        == 0
    )
    assert "with loop memory" in capsys.readouterr().out
    assert main(["eval", "--policy", "baseline:bug2", "--map", "utrap:12x12", "--tasks", "2"]) == 0
    assert main(["eval", "--policy", "baseline:dijkstra", "--map", "random:10x10"]) == 2
    err = capsys.readouterr().err
    assert "unknown baseline" in err and err.count("\n") == 1
