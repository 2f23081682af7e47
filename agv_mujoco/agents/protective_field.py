"""The protective field: the safety layer a real AGV's planner runs under, reduced to its rule on the grid.

An industrial AGV carries a safety laser scanner whose protective field (ISO 3691-4) stops the vehicle while
something is inside it, whatever the planner above it wants. Here the field acts on what the AGV senses and
nothing else: the LiDAR scans (`World.last_scan`, the scan the observation was built from), split by
`SensedFloor` into the static map and the moving obstacles now, and the AGV's TRUE CELL (localisation) and the
map's bounds to place them. It knows no body's future and sees no body the scan did not hit.

Two rules, both around the moving obstacles sensed now (cells hit by the latest scan that an earlier scan saw
free), `radius` cells centre to centre:

- ``halt``: WAIT while any of them is within `radius` of the AGV's cell (the stop-and-wait baseline's rule);
- ``directional``: refuse only a move whose destination cell is within `radius` of one (WAIT instead), so the AGV
  may still step away from a body that comes at it.

`stop_wait` is A* on the sensed static map under the ``halt`` field; `GuardedPolicy` puts any planner (a trained
policy) under either field, so the two differ only in the planner below the field.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Literal

import numpy as np

from agv_mujoco.agents.baselines import Baseline
from agv_mujoco.envs.mdp import scan_in_cells
from agv_mujoco.envs.memory import scan_reach
from agv_mujoco.maps.layout import WAIT
from agv_mujoco.maps.planning import ACTION_DELTAS
from agv_mujoco.maps.scan import WINDOW_FREE, WINDOW_OBSTACLE, local_window, read_hits

if TYPE_CHECKING:
    from agv_mujoco.envs.agv_env import AGVEnv

FieldRule = Literal["halt", "directional"]
FIELD_RULES: tuple[FieldRule, ...] = ("halt", "directional")
STOP_RADIUS = 2.0
"""The protective field's reach (cells, centre to centre): stop_wait's, and the default of every guarded planner."""
FIELD_USES = "the true cell (localisation), the LiDAR scan and the map's bounds"
"""What the field reads beyond the observation, for every table that shows a planner under it."""


class SensedFloor:
    """The static map and the moving obstacles of one episode, from the AGV's scans.

    - the **static** map: cells the LiDAR has hit and never seen free (shelves, walls, a person who never moved);
    - the **moving** obstacles now: cells hit by the latest scan that an earlier scan saw free.
    """

    def __init__(self, shape: tuple[int, int]) -> None:
        self.shape = shape
        self.hit = np.zeros(shape, dtype=bool)
        self.seen_free = np.zeros(shape, dtype=bool)
        self.occupied = np.zeros(shape, dtype=bool)
        """The latest reading of every cell ever in view: True where it was last seen occupied."""
        self.moving = np.zeros(shape, dtype=bool)

    def update(self, env: AGVEnv) -> None:
        scan = env.world.last_scan
        layout = env.layout
        cell = env.world.cell
        origin, ranges, max_range = scan_in_cells(scan, layout.cell_size, layout.centre(cell))
        reach = scan_reach(max_range)
        window = local_window(origin, read_hits(origin, scan.angles, ranges, max_range), scan.angles,
                              2 * reach + 1, None)
        rows, cols = self.shape
        r0, c0 = cell[0] - reach, cell[1] - reach
        wr0, wc0 = max(0, -r0), max(0, -c0)
        region = (slice(max(0, r0), min(rows, r0 + 2 * reach + 1)), slice(max(0, c0), min(cols, c0 + 2 * reach + 1)))
        view = window[wr0:wr0 + region[0].stop - region[0].start, wc0:wc0 + region[1].stop - region[1].start]
        hit_now, free_now = view == WINDOW_OBSTACLE, view == WINDOW_FREE
        self.moving[:] = False
        self.moving[region] = hit_now & self.seen_free[region]
        self.hit[region] |= hit_now
        self.seen_free[region] |= free_now
        self.occupied[region] = np.where(hit_now, True, np.where(free_now, False, self.occupied[region]))

    @property
    def static(self) -> np.ndarray:
        return self.hit & ~self.seen_free


class ProtectiveField:
    """One episode's protective field (module doc): `start_episode(env)` after each reset, `sense(env)` once per
    step before `guard`, which turns the planner's action into the one the AGV may take."""

    def __init__(self, rule: FieldRule = "halt", radius: float = STOP_RADIUS) -> None:
        if rule not in FIELD_RULES:
            raise ValueError(f"unknown protective field rule {rule!r}; choose one of {', '.join(FIELD_RULES)}")
        if not radius > 0:
            raise ValueError(f"the protective field's radius must be positive, got {radius}")
        self.rule, self.radius = rule, float(radius)
        self.floor: SensedFloor | None = None

    def start_episode(self, env: AGVEnv) -> None:
        self.floor = SensedFloor(env.layout.shape)

    def sense(self, env: AGVEnv) -> None:
        self.floor.update(env)

    def intruded(self, cell: tuple[int, int]) -> bool:
        """True when a moving obstacle sensed now is within the radius of `cell`."""
        rows, cols = np.nonzero(self.floor.moving)
        return bool(len(rows)) and float(np.hypot(rows - cell[0], cols - cell[1]).min()) <= self.radius

    def guard(self, cell: tuple[int, int], action: int) -> int:
        """`action` where the field lets it through, else WAIT (a wait is always let through)."""
        if action == WAIT:
            return WAIT
        if self.rule == "halt":
            return WAIT if self.intruded(cell) else action
        dr, dc = ACTION_DELTAS[action]
        return WAIT if self.intruded((cell[0] + dr, cell[1] + dc)) else action


class GuardedPolicy(Baseline):
    """A planner (a trained `Policy`, or anything with its `act`) driving under a `ProtectiveField`.

    It is a `Baseline` to the evaluation (told about each episode through `start_episode`, run episode by
    episode), because the field reads the env's scans and the AGV's cell. The planner below sees its own
    observation only, as it does unguarded; the field replaces a refused move by a wait. Needs a world with moving
    obstacles (the wait) and a LiDAR."""

    def __init__(self, planner: Any, field: ProtectiveField) -> None:
        if planner.mdp.get("observation") == "paper":
            raise ValueError("the protective field reads the LiDAR: the planner's observation has no scan "
                             "(use lidar, local or memory)")
        self.planner, self.field = planner, field
        self.mdp = planner.mdp  # the env is built with the planner's own MDP (its observation, its cap)
        self.tau = getattr(planner, "tau", None)
        self.name = f"{getattr(planner, 'name', 'policy')} under the {field.rule} field (radius {field.radius:g})"
        self.env: AGVEnv | None = None

    @property
    def uses(self) -> str:
        return f"the planner's own observation; the field: {FIELD_USES}"

    def start_episode(self, env: AGVEnv) -> None:
        if env.action_space.n <= WAIT:
            raise ValueError("the protective field halts the AGV with a wait: it needs moving obstacles (--dynamic)")
        super().start_episode(env)
        self.field.start_episode(env)

    def act(self, obs: np.ndarray, mode: str = "greedy", rng: np.random.Generator | None = None,
            tau: float | None = None, action_mask: np.ndarray | None = None) -> int:
        self.field.sense(self.env)
        action = int(self.planner.act(obs, mode, rng, tau, action_mask))
        return self.field.guard(self.cell, action)
