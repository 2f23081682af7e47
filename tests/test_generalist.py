"""A seeded short generalist training beats the random baseline on held-out maps (issue 11)."""

from __future__ import annotations

import pytest

from agv_mujoco.agents import load_policy, preset
from agv_mujoco.agents.baseline_registry import make_baseline
from agv_mujoco.envs.mdp import MDPConfig
from agv_mujoco.experiments.heldout import evaluate_family
from agv_mujoco.runs.training import TrainConfig, train


@pytest.mark.slow
def test_short_generalist_training_beats_random_on_held_out_layouts(tmp_path):
    config = TrainConfig(algo="generalist", map="mix:10-12", episodes=60, seed=0, task="random",
                         out=str(tmp_path / "run"), learner=preset("generalist", learning_starts=300))
    result = train(config, progress=False, tensorboard=False)
    policy = load_policy(result.policy_path)
    assert policy.mdp["observation"] == "memory" and policy.mdp["distance"] == "geodesic"
    policy.mdp = {**policy.mdp, "max_steps": None}  # evaluate under the default cap, as the baseline is
    learned = evaluate_family(policy, "random", tasks=40, seed=0, loop_memory=False, per_size=2)
    random = evaluate_family(make_baseline("random", MDPConfig(**policy.mdp)), "random", tasks=40, seed=0,
                             loop_memory=False, per_size=2)
    assert learned["success_rate"] > random["success_rate"] + 0.2
    assert learned["optimal_ratio"]["mean"] < random["optimal_ratio"]["mean"]
