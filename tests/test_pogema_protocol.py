"""POGEMA's lifelong protocol as the fleet runs it: the same starts, goal stream and counting as POGEMA 1.4 itself,
checked by replaying fleet runs in POGEMA's own package, in its own virtual environment (created here when absent,
as `scripts/bench/bench_fleet.py` documents: POGEMA pins gymnasium 0.28, which this project cannot import)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from agv_mujoco.fleet import make_planner, run_grid
from agv_mujoco.fleet.benchmarks.pogema import POGEMA_VERSION, pogema_tasks, replay_spec, run_worker
from agv_mujoco.maps.formats.pogema import PogemaMap

ROOT = Path(__file__).resolve().parents[1]
SMALL = """
!!!!!!!!!!
@@!$$$$!@@
@@!####!@@
@@!$$$$!@@
!!!!!!!!!!
@@!$$$$!@@
@@!####!@@
@@!$$$$!@@
!!!!!!!!!!
"""


@pytest.fixture(scope="module")
def pogema_python() -> Path:
    """POGEMA's interpreter: the repository's .venv-pogema, made with the registry's pogema when it is missing."""
    python = ROOT / ".venv-pogema" / "bin" / "python"
    if not python.exists():
        subprocess.run([sys.executable, "-m", "venv", str(ROOT / ".venv-pogema")], check=True)
        subprocess.run([str(python), "-m", "pip", "install", "-q", f"pogema=={POGEMA_VERSION}"], check=True,
                       timeout=600)
    return python


@pytest.mark.slow
@pytest.mark.parametrize(("agents", "seed", "rotations"), [(6, 0, True), (12, 3, True), (12, 5, False)])
def test_starts_goal_stream_and_counting_match_pogema_itself(pogema_python, agents, seed, rotations) -> None:
    pmap = PogemaMap.parse(SMALL)
    layout = pmap.layout("small")
    steps = 60
    tasks = pogema_tasks(pmap, agents, seed, steps)
    run = run_grid(layout, agents, make_planner("pibt"), steps, tasks=tasks, keep_log=True, seed=seed,
                   allow_rotations=rotations)
    spec = {**replay_spec(pmap, seed, run.cells, layout.cols), "trace": True}
    [pogema] = run_worker([spec], pogema_python)
    cols = layout.cols
    assert pogema["starts"] == [list(divmod(int(c), cols)) for c in run.cells[0]]
    assert pogema["first_goals"] == [list(divmod(int(g), cols)) for g in run.goals[0]]
    # POGEMA's goals after step t are the goals our fleet heads for during step t + 1.
    ours = [[list(divmod(int(g), cols)) for g in row] for row in run.goals[1:]]
    assert pogema["goal_trace"][:-1] == ours
    assert pogema["first_difference"] is None
    assert pogema["goals"] == run.report["tasks_completed"] > 0
    assert pogema["throughput"] == run.report["tasks_completed"] / steps


def test_pogemas_goal_stream_is_a_fixed_sequence_of_the_seed() -> None:
    pmap = PogemaMap.parse(SMALL)
    a, b = pogema_tasks(pmap, 12, 7, 100), pogema_tasks(pmap, 12, 7, 100)
    assert np.array_equal(a.starts, b.starts) and a.sequences == b.sequences
    assert not np.array_equal(a.starts, pogema_tasks(pmap, 12, 8, 100).starts)
    starts = {tuple(divmod(int(c), 10)) for c in a.starts}
    assert starts <= set(pmap.possible_starts)
    assert {divmod(g, 10) for seq in a.sequences for g in seq} <= set(pmap.possible_goals)
    with pytest.raises(ValueError, match="no possible starts"):
        pogema_tasks(PogemaMap.parse("...\n..."), 1, 0, 10)
