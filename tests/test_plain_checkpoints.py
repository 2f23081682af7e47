"""Every shipped policy is the plain module's state_dict: it loads with ``strict=True`` into
`agv_mujoco.agents.plain_module`, and into the plain-torch module docs/reference/checkpoints.md builds, and both
give the project's own Q-values on real observations (the issue's figure is 1e-6; they are equal); converting it
again changes no byte."""

from __future__ import annotations

import re
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from agv_mujoco.agents import load_policy
from agv_mujoco.agents.policy import FORMAT
from agv_mujoco.envs.agv_env import AGVEnv
from agv_mujoco.envs.mdp import MDPConfig
from agv_mujoco.fleet import FleetGrid, make_planner
from agv_mujoco.fleet.lanes import lane_features
from agv_mujoco.fleet.planners.learned import LearnedPlanner
from agv_mujoco.maps.generators import warehouse_layout

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = sorted((ROOT / "policies").glob("*.pt"))
DOC = ROOT / "docs" / "reference" / "checkpoints.md"


def doc_snippets() -> list[str]:
    """The page's Python blocks, in order: plain torch, plain_module, acting."""
    return re.findall(r"```python\n(.*?)```", DOC.read_text(), re.S)
sys.path.insert(0, str(ROOT / "scripts"))


def real_observations(policy, steps: int = 120) -> np.ndarray:
    """Observations the policy meets: a guidance graph's from a warehouse's cells, a fleet policy's from a
    PIBT-driven fleet, a single-AGV policy's from random walks in a grid env built with its own MDP settings."""
    rng = np.random.default_rng(0)
    if policy.meta.get("guidance"):  # a guidance graph's network reads the decisions of a warehouse's cells
        return lane_features(warehouse_layout(12, 14, seed=0))
    if policy.meta.get("fleet_observation"):  # the kind its file names, as `agv fleet --policy` builds it
        fleet, planner, rows = FleetGrid(warehouse_layout(12, 14, seed=0), 6, seed=0), make_planner("pibt"), []
        acting = LearnedPlanner(policy)
        planner.reset(fleet, 0)
        acting.reset(fleet, 0)
        for _ in range(steps // 6):
            rows.append(acting.observations(fleet))
            fleet.step(planner.plan(fleet))
        return np.concatenate(rows)
    env = AGVEnv("random:10x10", mdp_config=MDPConfig(**policy.mdp), task="random")
    obs, _ = env.reset(seed=0)
    rows = [obs]
    for _ in range(steps):
        obs, _, terminated, truncated, _ = env.step(int(rng.integers(4)))
        rows.append(obs)
        if terminated or truncated:
            obs, _ = env.reset()
            rows.append(obs)
    return np.stack(rows)


@pytest.mark.parametrize("path", SHIPPED, ids=[p.stem for p in SHIPPED])
def test_shipped_policy_loads_into_the_plain_module_with_the_same_q_values(path):
    checkpoint = torch.load(path, weights_only=True)
    assert checkpoint["format"] == FORMAT
    policy = load_policy(path)
    obs = real_observations(policy)
    expected = policy.q_values(obs)
    pure_torch, with_plain_module, acting = doc_snippets()  # the page's own code, on this file
    scope: dict = {}
    exec(pure_torch.replace("policies/agv-generalist.pt", str(path)), scope)  # noqa: S102 - the docs' example
    with torch.no_grad():
        q_plain_torch = scope["q_values"](torch.from_numpy(obs)).numpy()
        loaded = {"checkpoint": checkpoint, "obs": torch.from_numpy(obs)}
        exec(with_plain_module, loaded)  # noqa: S102 - strict=True inside
        q = loaded["q"].numpy()
    assert q.shape == (len(obs), checkpoint["spec"]["n_actions"])
    assert np.abs(q - expected).max() <= 1e-6 and np.abs(q_plain_torch - expected).max() <= 1e-6  # the figure
    np.testing.assert_array_equal(q, expected)  # the project acts with this module: no difference at all
    np.testing.assert_array_equal(q_plain_torch, expected)
    mask = np.zeros(checkpoint["spec"]["n_actions"], dtype=np.int8)
    mask[-1] = 1  # only the last action allowed
    scope |= {"obs": obs[0], "info": {"action_mask": mask}}
    with torch.no_grad():
        exec(acting, scope)  # noqa: S102
    assert scope["action"] == len(mask) - 1


def test_converting_a_shipped_policy_again_changes_no_byte(tmp_path):
    from convert_policies import convert

    for path in SHIPPED:
        assert convert(path, tmp_path).read_bytes() == path.read_bytes(), path.name
