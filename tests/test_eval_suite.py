"""`agv eval --suite heldout`: the generalisation table from the command line, the same figures the library gives,
and its refusals."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from cli_helpers import agv, one_line

from agv_mujoco.agents import load_policy
from agv_mujoco.envs.mdp import MDPConfig
from agv_mujoco.experiments.heldout import contenders, evaluate_family

GENERALIST = Path(__file__).resolve().parents[1] / "policies" / "agv-generalist.pt"


def test_the_suite_prints_the_table_and_writes_what_the_library_measures(tmp_path, capsys):
    out = tmp_path / "heldout.json"
    code, printed, err = agv(capsys, "eval", "--suite", "heldout", "--policy", str(GENERALIST), "--families",
                             "maze", "--per-size", "1", "--tasks", "3", "--learned-only", "--json", str(out))
    assert code == 0 and err == "", err
    header, row = printed.splitlines()[:2]
    assert header.split() == ["family", "learned", "learned+loop", "memory"] and row.startswith("maze")
    results = json.loads(out.read_text())
    assert list(results) == ["maze"] and list(results["maze"]) == ["learned", "learned+loop memory"]
    policy = load_policy(GENERALIST)
    (_, actor, memory), _ = contenders(policy, MDPConfig(**policy.mdp))[:2]
    alone = evaluate_family(actor, "maze", 3, 0, memory, per_size=1)
    assert results["maze"]["learned"]["success_rate"] == alone["success_rate"]
    assert results["maze"]["learned"]["optimal_ratio"] == alone["optimal_ratio"]


@pytest.mark.parametrize("argv, message", [
    (["--suite", "heldout", "--map", "paper-10"], "--map: the held-out suite has its own layouts"),
    (["--suite", "heldout", "--mode", "softmax"], "--mode: the held-out suite has its own layouts"),
    (["--suite", "heldout", "--policy", "baseline:bug2"], "the held-out suite runs every baseline already"),
    (["--suite", "heldout", "--learned-only"], "--learned-only needs --policy"),
    (["--suite", "heldout", "--families", "mazes"], "--families: expected families from warehouse, random"),
    (["--suite", "heldout", "--per-size", "0"], "--per-size: must be at least 1"),
    (["--suite", "heldout", "--policy", "none.pt"], "--policy none.pt: no such file"),
    (["--suite", "everything"], "invalid choice: 'everything'"),
    (["--families", "maze", "--policy", str(GENERALIST)], "--families is an option of the held-out suite"),
    (["--map", "paper-10"], "--policy is needed"),
])
def test_the_suite_refuses_what_it_cannot_honour_in_one_line(tmp_path, capsys, argv, message):
    code, _, err = agv(capsys, "eval", *argv, "--json", str(tmp_path / "out.json"))
    assert code == 2 and message in one_line(err), err
    assert not (tmp_path / "out.json").exists()
