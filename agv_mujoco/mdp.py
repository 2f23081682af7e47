"""The paper's MDP in one place: the 6-D state (Eq. 2), the reward (Eq. 3), termination and truncation.

Both worlds only report what happened (the AGV's cell, the four sensed neighbour values, whether the last move was
blocked); everything the learner sees is computed here, so a policy trained on the grid sees the same MDP on the
physical AGV.  Each ambiguity of the paper is a field of `MDPConfig`; `docs/mdp.md` gives the reading and the reason.

Coordinates for Eq. 2 are the world frame of DESIGN.md: x grows with the column, y grows upwards (against the row).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Literal

import numpy as np

from agv_mujoco.layout import Cell, Layout
from agv_mujoco.scan import Scan, local_window
from agv_mujoco.typed_config import PositiveFloat, PositiveInt

OBS_DIM = 6
N_ACTIONS = 4
GOAL_DIMS = 3
"""Goal features of the sensing kinds: the unit vector towards the goal (x, y) and d / (d + GOAL_SCALE), d in cells."""
GOAL_SCALE = 10.0
ObservationKind = Literal["paper", "lidar", "local"]


@dataclass(frozen=True)
class MDPConfig:
    """Reward and episode settings; defaults are the paper's values (Eq. 3, Tables 1 and 3) with our readings."""

    closer_reward: float = 1.0
    """r1 per cell of Manhattan distance gained (the paper: 'a reward value set based on the reduced distance')."""
    not_closer_reward: float = -1.0
    """r1 when the distance does not shrink."""
    goal_reward: float = 50.0
    """r2 on reaching the goal."""
    not_goal_reward: float = -1.0
    """r2 on every other step."""
    collision_reward: float = -5.0
    """r3 when the move was blocked by an obstacle or the map boundary."""
    step_reward: float = -0.1
    """r4 per step."""
    step_penalty: Literal["constant", "linear"] = "constant"
    """'constant': r4 = step_reward each step; 'linear': r4 = step_reward x step index (Eq. 3 read literally)."""
    rho: Literal["divide", "multiply", "none"] = "divide"
    """How rho = h + d scales the sum of the four terms."""
    blocked_stays: bool = True
    """A blocked move leaves the AGV where it was (paper, Section 2.2). False ends the episode on a collision."""
    max_steps: PositiveInt | None = None
    """Episode cap; None derives it from the map size with `default_max_steps`."""
    observation_extension: Literal["none", "offset", "position"] = "none"
    """Beyond the paper, off by default: features appended to the 6-D state, because that state aliases (distinct
    cells look the same, so a greedy policy loops).  "offset": (xA - xF, yA - yF) / (side - 1), which tells apart
    every cell of one map for a fixed goal; "position": the AGV's and the goal's coordinates / (side - 1), which does
    so for any goal (see `extended_observation`)."""

    observation: ObservationKind = "paper"
    """What the learner sees. "paper": Eq. 2 (the default; the reproduction). "lidar": Eq. 2, the goal features and
    the LiDAR ranges / range.  "local": Eq. 2, the goal features and a `local_size` x `local_size` occupancy window
    built from the scan (`agv_mujoco.scan.local_window`; world-aligned, row 0 north).  Every kind starts with Eq. 2,
    so masking blocked moves (obs[2:6]) works on all of them; docs/generalisation.md gives the layout."""
    distance: Literal["manhattan", "geodesic"] = "manhattan"
    """What r1 rewards getting closer in: the Manhattan distance (the paper) or the shortest-path distance on the map
    (the reward of navigation benchmarks such as Habitat's PointNav), which does not pay for walking into a dead end
    that points at the goal.  A training signal only: what the AGV observes is the same either way."""
    lidar_beams: PositiveInt = 32
    """LiDAR beams over 360 degrees (sensing kinds only)."""
    lidar_range: PositiveFloat = 8.0
    """LiDAR range in cells (metres = cells x cell size); at least the local window's corner distance."""
    local_size: PositiveInt = 9
    """Side of the local window in cells (odd, so the AGV sits in its centre)."""

    def __post_init__(self) -> None:
        if self.observation not in ("paper", "lidar", "local"):
            raise ValueError(f"observation must be 'paper', 'lidar' or 'local', got {self.observation!r}")
        if self.lidar_beams < 4:
            raise ValueError(f"lidar_beams must be at least 4, got {self.lidar_beams}")
        if self.local_size < 3 or self.local_size % 2 == 0:
            raise ValueError(f"local_size must be an odd number >= 3, got {self.local_size}")
        corner = (self.local_size // 2 + 0.5) * 2 ** 0.5
        if self.observation == "local" and self.lidar_range < corner:
            raise ValueError(f"lidar_range {self.lidar_range} cells does not reach the corners of a "
                             f"{self.local_size}x{self.local_size} window ({corner:.2f} cells)")
        if not self.lidar_range > 0:
            raise ValueError(f"lidar_range must be positive, got {self.lidar_range}")

    @property
    def senses_scan(self) -> bool:
        """Whether this observation needs a LiDAR scan from the world."""
        return self.observation != "paper"

    def to_dict(self) -> dict:
        return asdict(self)


@dataclass(frozen=True)
class RewardTerms:
    r1: float
    r2: float
    r3: float
    r4: float
    rho: float
    total: float

    def to_dict(self) -> dict[str, float]:
        return asdict(self)


def default_max_steps(rows: int, cols: int) -> int:
    """Episode cap: 300 on 10x10 and 1200 on 30x30 (Tables 1 and 3), linear in the area between and beyond.

    The line through (100, 300) and (900, 1200) is 187.5 + 1.125 x area; it is floored at 50 steps so tiny maps
    still leave room to explore.
    """
    return max(50, round(187.5 + 1.125 * rows * cols))


def episode_cap(layout: Layout, config: MDPConfig) -> int:
    return config.max_steps if config.max_steps is not None else default_max_steps(layout.rows, layout.cols)


def observation(cell: Cell, goal: Cell, sensed: tuple[int, int, int, int] | np.ndarray) -> np.ndarray:
    """Eq. 2: s = (Px, Py, E0, E1, E2, E3) with Px = sign(xA - xF), Py = sign(yA - yF).

    `sensed` holds the four neighbour values in action order (up, down, left, right): -1 obstacle or outside, 0 free,
    1 goal, as a world reports them.
    """
    dx = cell[1] - goal[1]
    dy = goal[0] - cell[0]  # y grows upwards, against the row
    return np.array([(dx > 0) - (dx < 0), (dy > 0) - (dy < 0), *sensed], dtype=np.float32)


EXTENSION_DIMS = {"none": 0, "offset": 2, "position": 4}


def observation_dim(config: MDPConfig) -> int:
    payload = {"paper": 0, "lidar": GOAL_DIMS + config.lidar_beams,
               "local": GOAL_DIMS + config.local_size ** 2}[config.observation]
    return OBS_DIM + payload + EXTENSION_DIMS[config.observation_extension]


def goal_features(cell: Cell, goal: Cell) -> np.ndarray:
    """(ux, uy, d / (d + GOAL_SCALE)): where the goal lies and how far, in a form that does not depend on the map
    size, so one network drives 10x10 and 50x50 maps alike; zeros at the goal."""
    dx, dy = goal[1] - cell[1], cell[0] - goal[0]
    d = float(np.hypot(dx, dy))
    if d == 0:
        return np.zeros(GOAL_DIMS, dtype=np.float32)
    return np.array([dx / d, dy / d, d / (d + GOAL_SCALE)], dtype=np.float32)


def sensing_observation(obs: np.ndarray, cell: Cell, goal: Cell, scan: Scan, cell_size: float,
                        cell_centre: tuple[float, float], config: MDPConfig) -> np.ndarray:
    """Eq. 2 (`obs`) followed by the goal features and the scan as `config.observation` asks: ranges / range
    ("lidar") or the flattened local window ("local").  `scan` is in metres, `cell_centre` the AGV cell's centre in
    the world frame (metres), so the physical AGV's few-centimetre offset from it is accounted for."""
    ranges = np.asarray(scan.ranges, dtype=np.float64) / cell_size
    max_range = scan.max_range / cell_size
    if config.observation == "lidar":
        payload = (np.minimum(ranges, max_range) / max_range).astype(np.float32)
    else:
        origin = ((scan.origin[0] - cell_centre[0]) / cell_size, (scan.origin[1] - cell_centre[1]) / cell_size)
        offset = (goal[0] - cell[0], goal[1] - cell[1])
        payload = local_window(origin, scan.angles, ranges, max_range, config.local_size, offset).ravel()
    return np.concatenate([obs, goal_features(cell, goal), payload])


def extended_observation(obs: np.ndarray, cell: Cell, goal: Cell, rows: int, cols: int,
                         config: MDPConfig) -> np.ndarray:
    """`obs` (Eq. 2) with the features of `config.observation_extension` appended, in world coordinates."""
    if config.observation_extension == "none":
        return obs
    sx, sy = 1.0 / max(cols - 1, 1), 1.0 / max(rows - 1, 1)
    xa, ya, xf, yf = cell[1] * sx, (rows - 1 - cell[0]) * sy, goal[1] * sx, (rows - 1 - goal[0]) * sy
    extra = [xa - xf, ya - yf] if config.observation_extension == "offset" else [xa, ya, xf, yf]
    return np.concatenate([obs, np.asarray(extra, dtype=np.float32)])


def manhattan(a: Cell, b: Cell) -> int:
    return abs(a[0] - b[0]) + abs(a[1] - b[1])


def reward(
    previous: Cell, current: Cell, goal: Cell, blocked: bool, step: int, layout: Layout, config: MDPConfig,
    goal_distances: np.ndarray | None = None,
) -> RewardTerms:
    """Eq. 3: R = rho (r1 + r2 + r3 + r4) with rho = h + d; `step` is the 1-based index of this step.
    `goal_distances` (`planning.distance_field` from the goal) is needed when `config.distance` is "geodesic"."""
    if config.distance == "geodesic":
        gained = int(goal_distances[previous]) - int(goal_distances[current])
    else:
        gained = manhattan(previous, goal) - manhattan(current, goal)
    r1 = config.closer_reward * gained if gained > 0 else config.not_closer_reward
    r2 = config.goal_reward if current == goal else config.not_goal_reward
    r3 = config.collision_reward if blocked else 0.0
    r4 = config.step_reward * (step if config.step_penalty == "linear" else 1)
    rho = float(layout.rows + layout.cols)
    raw = r1 + r2 + r3 + r4
    total = {"divide": raw / rho, "multiply": raw * rho, "none": raw}[config.rho]
    return RewardTerms(float(r1), float(r2), float(r3), float(r4), rho, float(total))


def terminated(current: Cell, goal: Cell, blocked: bool, config: MDPConfig) -> bool:
    """The episode ends on the goal, and on a collision when blocked moves do not leave the AGV in place."""
    return current == goal or (blocked and not config.blocked_stays)


def truncated(step: int, cap: int) -> bool:
    return step >= cap
