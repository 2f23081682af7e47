"""The League of Robot Runners' lifelong tasks (LoRR 2023 start kit, its MovingAI-map instances), on any map.

The 2023 problem generator places the agents by ``random.sample`` of the traversable cells and writes a task list by
``random.choices`` of the MovingAI scenario cells (every free cell of a benchmark map appears in its scenarios);
the start kit's ``roundrobin`` assignment (its ``InfAssignSystem``, one task revealed at a time) gives agent k its
j-th task at ``tasks[(j·N + k) mod len(tasks)]`` and hands the next one out the step after it arrives.  A task may
be the agent's own cell; it is then finished by staying.  Here the draws come from numpy's seeded generator rather
than Python's ``random`` (so a seed gives the same tasks on every machine), with the same distributions.
"""

from __future__ import annotations

import numpy as np

from agv_mujoco.fleet.tasks import GoalSequences, connected_free_cells
from agv_mujoco.maps.layout import Layout

DEFAULT_TASKS = 100_000
"""Tasks in the list: the LoRR 2023 generator's default count (``--nt``) was 1,000 to 100,000; the list only needs
more entries than the fleet can finish, since it cycles."""


def lorr_tasks(layout: Layout, n: int, seed: int, steps: int, task_count: int = DEFAULT_TASKS) -> GoalSequences:
    """Starts and round-robin goal lists for `n` agents, each list long enough for `steps` steps."""
    cells = connected_free_cells(layout)
    if n > len(cells) - 1:
        raise ValueError(f"{n} agents do not fit on {layout.name or 'the map'} ({len(cells)} free cells)")
    rng = np.random.default_rng(seed)
    starts = rng.choice(cells, size=n, replace=False)
    tasks = cells[rng.integers(len(cells), size=task_count)]
    cols = layout.cols
    rc = np.stack(np.divmod(tasks, cols), axis=1)
    sequences = []
    for agent in range(n):
        here = np.array(divmod(int(starts[agent]), cols))
        sequence, spent, j = [], 0, 0
        while spent <= steps:
            k = (j * n + agent) % task_count
            spent += max(1, int(np.abs(rc[k] - here).sum()))
            sequence.append(int(tasks[k]))
            here, j = rc[k], j + 1
        sequences.append(sequence)
    return GoalSequences(starts.astype(np.int64), sequences,
                         source=f"League of Robot Runners 2023 round-robin tasks, seed {seed}, {n} agents")
