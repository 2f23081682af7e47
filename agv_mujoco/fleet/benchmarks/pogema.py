"""POGEMA 1.4's lifelong protocol, rebuilt so the fleet runs POGEMA's own tasks, and POGEMA as the referee.

What POGEMA (``pogema==1.4.0``, ``on_target="restart"``, the benchmark's ``collision_system="soft"``) does for a map
with possible start and goal cells (``@`` and ``$``, `agv_mujoco.maps.formats.pogema`), seed s and N agents:

1. **Starts**: ``rng = default_rng(s)``; the possible starts and the possible goals (each listed row by row) are
   shuffled in place by that rng, starts first; agent i starts on shuffled start i and its first goal is shuffled
   goal i.
2. **Goal generator**: ``default_rng(s).integers(2**31 - 1, size=N)`` seeds one ``default_rng`` per agent; when an
   agent stands on its goal after a step it is handed ``rng_i.choice(goals, 1)[0]`` from the *shuffled* goal list,
   drawn again while it equals the agent's cell.  That check compares a goal without POGEMA's border of
   ``obs_radius`` (5) cells with a position that has it, so it only ever refuses the goal 5 rows down and 5 columns
   right of the agent, and a goal can be the agent's own cell: the agent then arrives again by waiting one step.
   Since an agent stands on its goal when it draws, each agent's goals are a fixed sequence of the seed, whatever
   the planner does: `pogema_tasks` lists them up front.
3. **Counting**: ``avg_throughput`` = (agent-steps at which an agent stands on its current goal after the move) /
   ``max_episode_steps`` (256 in the benchmark); a fleet's task count over its steps is the same number.
4. **Moves** (``soft``): a move into an obstacle, into a cell another agent also enters, or into a cell whose agent
   stays is refused (the refusal cascades), swaps are refused, followers and closed rotations are executed.  For a
   joint move that needs no refusal this is the project's rule with rotations allowed (`FleetGrid` with
   ``allow_rotations=True``); `replay` checks every run in POGEMA itself.

`replay` runs POGEMA in its own interpreter (POGEMA 1.4 pins gymnasium 0.28 and numpy 1.x; this project needs
gymnasium >= 1.0): ``python3 -m venv .venv-pogema && .venv-pogema/bin/pip install pogema==1.4.0``.  The worker
(`agv_mujoco/fleet/benchmarks/pogema_worker.py`) imports nothing from this project.
"""

from __future__ import annotations

import json
import subprocess
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from agv_mujoco.fleet.tasks import GoalSequences
from agv_mujoco.maps.formats.pogema import PogemaMap

OBS_RADIUS = 5
"""POGEMA's default observation radius, which the benchmark keeps: the width of the border its goal check trips on."""
POGEMA_VERSION = "1.4.0"
WORKER = Path(__file__).with_name("pogema_worker.py")
DEFAULT_PYTHON = Path(".venv-pogema") / "bin" / "python"
TO_POGEMA = (1, 2, 3, 4, 0)
"""Our action -> POGEMA's: ours are up, down, left, right, wait; POGEMA's MOVES are idle, up, down, left, right."""


def pogema_tasks(pmap: PogemaMap, n: int, seed: int, steps: int, obs_radius: int = OBS_RADIUS) -> GoalSequences:
    """The starts and each agent's goals that POGEMA hands out for `seed`, enough for a run of `steps` steps: goals
    are listed until the steps they need at least (one per step for a goal on the agent's own cell) pass `steps`,
    so no agent can reach the end of its list."""
    if pmap.possible_starts is None or pmap.possible_goals is None:
        raise ValueError("the map marks no possible starts and goals (@ and $): POGEMA would draw any free cell")
    starts, goals = list(pmap.possible_starts), list(pmap.possible_goals)
    if n > len(starts) or n > len(goals):
        raise ValueError(f"{n} agents need {n} start and goal cells; the map has {len(starts)} and {len(goals)}")
    rng = np.random.default_rng(seed)
    rng.shuffle(starts)
    rng.shuffle(goals)
    pool = np.array(goals)
    agent_seeds = np.random.default_rng(seed).integers(np.iinfo(np.int32).max, size=n)
    cols = pmap.obstacles.shape[1]
    sequences = []
    for agent in range(n):
        draw = np.random.default_rng(agent_seeds[agent])
        here, goal = starts[agent], goals[agent]
        sequence = [goal]
        spent = max(1, abs(here[0] - goal[0]) + abs(here[1] - goal[1]))
        while spent <= steps:
            here = sequence[-1]
            refused = (here[0] + obs_radius, here[1] + obs_radius)
            goal = tuple(int(v) for v in draw.choice(pool, 1)[0])
            while goal == refused:
                goal = tuple(int(v) for v in draw.choice(pool, 1)[0])
            spent += max(1, abs(here[0] - goal[0]) + abs(here[1] - goal[1]))
            sequence.append(goal)
        sequences.append([r * cols + c for r, c in sequence])
    return GoalSequences(np.array([r * cols + c for r, c in starts[:n]], dtype=np.int64), sequences,
                         source=f"POGEMA {POGEMA_VERSION} lifelong protocol, seed {seed}, {n} agents")


@dataclass(frozen=True)
class Replay:
    """POGEMA's account of one action log: its avg_throughput, goals counted, and whether every agent was where our
    fleet had it after every step."""

    throughput: float
    goals: int
    same_positions: bool
    first_difference: int | None
    """First step (1-based) at which an agent's position differed, None when none did."""


def replay_spec(pmap: PogemaMap, seed: int, cells: np.ndarray, cols: int) -> dict:
    """What the worker needs to replay one run: the map, the seed and every step's actions (from the cells the
    fleet occupied, `cells` of shape (T + 1, N)), and our positions to compare after every step."""
    moves = np.diff(cells, axis=0)
    actions = np.select([moves == -cols, moves == cols, moves == -1, moves == 1], [0, 1, 2, 3], default=4)
    return {"map": pmap.to_text(), "seed": int(seed), "agents": int(cells.shape[1]), "steps": int(len(moves)),
            "actions": np.asarray(TO_POGEMA)[actions].tolist(),
            "positions": [[list(divmod(int(c), cols)) for c in row] for row in cells[1:]]}


def replay(specs: list[dict], python: str | Path = DEFAULT_PYTHON) -> list[Replay]:
    """Replay every run of `specs` (`replay_spec`) in POGEMA, one worker process for all of them."""
    return [Replay(r["throughput"], r["goals"], r["first_difference"] is None, r["first_difference"])
            for r in run_worker(specs, python)]


def run_worker(specs: list[dict], python: str | Path = DEFAULT_PYTHON) -> list[dict]:
    """The worker's raw answers (`pogema_worker.py`): also the starts, first goals and, for a spec with
    ``"trace": true``, every agent's goal after every step, as POGEMA had them."""
    python = Path(python)
    if not python.exists():
        raise FileNotFoundError(f"no POGEMA interpreter at {python}: python3 -m venv .venv-pogema && "
                                f".venv-pogema/bin/pip install pogema=={POGEMA_VERSION}")
    # -I: the worker's own folder (which holds this module, pogema.py) must not shadow the pogema package.
    done = subprocess.run([str(python), "-I", str(WORKER)], input=json.dumps(specs), capture_output=True, text=True,
                          check=False)
    if done.returncode != 0:
        raise RuntimeError(f"the POGEMA worker failed: {done.stderr.strip().splitlines()[-1:]}")
    return json.loads(done.stdout.strip().splitlines()[-1])
