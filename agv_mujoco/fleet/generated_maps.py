"""The generated warehouses the learned fleet planners train and select on: never a benchmark map.

Both learners that must carry to maps they have not seen (the guidance graph for PIBT and the fleet policy trained
across maps) draw their training maps here, a warehouse of random size, racks, aisles and docks with an AGV count
at 6-15 % of its free cells and a task kind, and select their weights on `VALIDATION_MAPS`, generated with a seed
no training draw uses.  The public benchmarks' maps (POGEMA's wfi_warehouse, MovingAI's warehouses) are never among
them, so a figure on those maps is a figure on unseen ground.
"""

from __future__ import annotations

import numpy as np

from agv_mujoco.fleet.tasks import TaskKind
from agv_mujoco.maps.generators import warehouse_layout
from agv_mujoco.maps.layout import Layout, LayoutError

VALIDATION_MAPS = ((32, 40, (2, 4), 1, 2, 0.10, "shelves"), (28, 46, (3, 6), 2, 2, 0.12, "uniform"),
                   (36, 36, (1, 8), 1, 3, 0.08, "shelves"), (40, 48, (2, 10), 2, 1, 0.14, "uniform"))
"""(rows, cols, block, aisle, dock rows, AGV density, tasks) of the selection maps, drawn with seed 7919."""
VALIDATION_SEED = 7919


def draw_map(rng: np.random.Generator) -> tuple[Layout, int, TaskKind]:
    """A generated warehouse, its AGV count and task kind, all drawn from `rng`."""
    while True:
        rows, cols = int(rng.integers(24, 41)), int(rng.integers(30, 51))
        block = (int(rng.integers(1, 4)), int(rng.integers(3, 11)))
        try:
            layout = warehouse_layout(rows, cols, block=block, aisle=int(rng.integers(1, 4)),
                                      dock_rows=int(rng.integers(1, 4)), seed=int(rng.integers(2**31)))
        except (ValueError, LayoutError):
            continue
        if layout.obstacles.any():
            free = int((~layout.obstacles).sum())
            agvs = max(8, int(free * rng.uniform(0.06, 0.15)))
            return layout, agvs, ("shelves", "uniform")[int(rng.integers(2))]


def validation_maps() -> list[tuple[Layout, int, TaskKind]]:
    """The `VALIDATION_MAPS` as (layout, AGVs, task kind)."""
    out = []
    for rows, cols, block, aisle, docks, density, tasks in VALIDATION_MAPS:
        layout = warehouse_layout(rows, cols, block=block, aisle=aisle, dock_rows=docks, seed=VALIDATION_SEED)
        out.append((layout, int((~layout.obstacles).sum() * density), tasks))
    return out
