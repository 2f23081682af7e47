"""The paper's MDP in one place: the 6-D state (Eq. 2), the reward (Eq. 3), termination and truncation.

Both worlds only report what happened (the AGV's cell, the four sensed neighbour values, whether the last move was
blocked); everything the learner sees is computed here, so a policy trained on the grid sees the same MDP on the
physical AGV.  Each ambiguity of the paper is a field of `MDPConfig`;
`docs/explanation/mdp.md` gives the reading and the reason.

Coordinates for Eq. 2 are the world frame (docs/explanation/architecture.md): x grows with the column, y grows
upwards (against the row).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from typing import Any, Literal

import numpy as np

from agv_mujoco.core.typed_config import NonNegativeFloat, PositiveFloat, PositiveInt, check_fields
from agv_mujoco.envs.memory import DEFAULT_VISIT_DECAY, MEMORY_CHANNELS, OVERVIEW_CHANNELS, EpisodeMemory
from agv_mujoco.maps.layout import OBSTACLE, Cell, Layout
from agv_mujoco.maps.scan import Scan, local_window, read_hits

OBS_DIM = 6
GOAL_DIMS = 3
"""Goal features of the sensing kinds: the unit vector towards the goal (x, y) and d / (d + GOAL_SCALE), d in cells."""
GOAL_SCALE = 10.0
ObservationKind = Literal["paper", "lidar", "local", "memory"]
OBSERVATION_KINDS: tuple[str, ...] = ("paper", "lidar", "local", "memory")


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
    so for any goal (see `OBSERVATION_EXTENSIONS`)."""

    observation: ObservationKind = "paper"
    """What the learner sees. "paper": Eq. 2 (the default; the reproduction). "lidar": Eq. 2, the goal features and
    the LiDAR ranges / range.  "local": Eq. 2, the goal features and a `local_size` x `local_size` occupancy window
    built from the scan (`agv_mujoco.maps.scan.local_window`; world-aligned, row 0 north).  "memory": Eq. 2, the goal
    features and the same window of the AGV's own memory of the episode (`agv_mujoco.envs.memory`): the map its scans
    have drawn so far, then how often it has stood on each cell (2 x k x k).  Every kind starts with Eq. 2
    (docs/explanation/generalist.md gives the layout); the blocked moves come beside it, as the envs'
    ``info["action_mask"]`` (`action_mask`)."""
    distance: Literal["manhattan", "geodesic"] = "manhattan"
    """What r1 rewards getting closer in: the Manhattan distance (the paper) or the shortest-path distance on the map
    (the reward of navigation benchmarks such as Habitat's PointNav), which does not pay for walking into a dead end
    that points at the goal.  A training signal only: what the AGV observes is the same either way."""
    revisit_reward: float = 0.0
    """Beyond the paper, off by default ("memory" kind only): added x (1 - visit_decay^n) on entering a cell the AGV
    has stood on n times before in the episode (its own memory's visit channel, not the map).  Why: a greedy policy
    that loops pays for it in a quantity its observation shows, so it learns to read that channel."""
    visit_decay: float = DEFAULT_VISIT_DECAY
    """("memory" kind) A cell stood on n times reads 1 - visit_decay^n in the visit channel, and `revisit_reward`
    charges that much: 0.5 once, 0.75 twice, 0.97 after five visits at the default 0.5, always below 1 so the
    observation stays in [-1, 1].  A decay nearer 1 keeps telling counts apart for longer (0.9: 0.1, 0.19, ...,
    0.65 after ten visits), so a charge that keeps growing with every revisit can break a cycle that a saturated
    one cannot (docs/explanation/generalist.md, "Why the visit decay 0.8")."""
    lidar_beams: PositiveInt = 32
    """LiDAR beams over 360 degrees (sensing kinds only)."""
    lidar_range: PositiveFloat = 8.0
    """LiDAR range in cells (metres = cells x cell size); at least the local window's corner distance."""
    local_size: PositiveInt = 9
    """Side of the local window in cells (odd, so the AGV sits in its centre)."""
    memory_overview: int = 0
    """Beyond the window, off by default ("memory" kind only): an odd block side b >= 3 adds an overview of the
    memory, `local_size` x `local_size` blocks of b x b cells centred on the AGV (27 x 27 cells for 9 and 3), three
    channels: per block the fractions of cells remembered as obstacles, as free, and stood on
    (`EpisodeMemory.overview_window`).  What the window cannot show: where, beyond its 4 cells, the remembered map
    is open or unexplored."""
    memory_motion: bool = False
    """Off by default ("memory" kind only): a third window channel for moving obstacles, the cells a scan found
    occupied where the memory had them free (a person or forklift that walked in), 1 at that scan and fading by
    `memory.MOTION_DECAY` at each later one, so one observation shows where the people are and the trail they
    left: which way they walk. Without it a moving body looks like any shelf."""
    pose_error: NonNegativeFloat = 0.0
    """The grid world's pose error model, off by default (`worlds.grid.GridWorld`): std (cells) of the believed
    position's error per axis, redrawn after every move from a stream seeded by the episode's reset, so a policy
    can be trained on the localisation errors it will meet.  The belief moves what the AGV decides on (its cell,
    its memory, Eq. 2); moves and the reward stay the truth.  Grid worlds only: the physical world's errors are its
    own (`PhysicsConfig.localisation`)."""
    heading_error_deg: NonNegativeFloat = 0.0
    """... and std (deg) of the believed heading's error, which turns the LiDAR's beams (off by default)."""

    def __post_init__(self) -> None:
        check_fields(self)  # each field's declared type and range; the rules across fields follow
        if self.observation not in OBSERVATION_KINDS:
            raise ValueError(f"observation must be one of {', '.join(OBSERVATION_KINDS)}, got {self.observation!r}")
        if self.lidar_beams < 4:
            raise ValueError(f"lidar_beams must be at least 4, got {self.lidar_beams}")
        if self.local_size < 3 or self.local_size % 2 == 0:
            raise ValueError(f"local_size must be an odd number >= 3, got {self.local_size}")
        corner = (self.local_size // 2 + 0.5) * 2 ** 0.5
        if self.observation in ("local", "memory") and self.lidar_range < corner:
            raise ValueError(f"lidar_range {self.lidar_range} cells does not reach the corners of a "
                             f"{self.local_size}x{self.local_size} window ({corner:.2f} cells)")
        if self.memory_overview != 0 and (self.observation != "memory" or self.memory_overview < 3
                                          or self.memory_overview % 2 == 0):
            raise ValueError(f"memory_overview must be 0 or an odd block side >= 3 with observation='memory', got "
                             f"{self.memory_overview} with observation={self.observation!r}")
        if self.memory_motion and self.observation != "memory":
            raise ValueError(f"memory_motion needs observation='memory', got observation={self.observation!r}")
        decay_unused = self.visit_decay != DEFAULT_VISIT_DECAY and self.observation != "memory"
        if not 0.0 < self.visit_decay < 1.0 or decay_unused:
            raise ValueError(f"visit_decay must be in (0, 1) with observation='memory', got {self.visit_decay} with "
                             f"observation={self.observation!r}")
        if self.revisit_reward != 0 and self.observation != "memory":
            raise ValueError("revisit_reward needs observation='memory' (the visits are the AGV's memory)")
        if not self.lidar_range > 0:
            raise ValueError(f"lidar_range must be positive, got {self.lidar_range}")

    @property
    def grid_errors(self) -> dict[str, float]:
        """The grid world's options for the pose error model (empty when it is off)."""
        if self.pose_error == 0 and self.heading_error_deg == 0:
            return {}
        return {"pose_error": self.pose_error, "heading_error_deg": self.heading_error_deg}

    @property
    def senses_scan(self) -> bool:
        """Whether this observation needs a LiDAR scan from the world."""
        return self.observation != "paper"

    @property
    def remembers(self) -> bool:
        """Whether this observation needs the episode's memory (`new_memory`), kept by the env across steps."""
        return self.observation == "memory"

    def to_dict(self) -> dict:
        return asdict(self)


@dataclass(frozen=True)
class RewardTerms:
    """The four terms of Eq. 3, rho and the reward: floats for one env, arrays of shape (N,) for a vector env."""

    r1: float | np.ndarray
    r2: float | np.ndarray
    r3: float | np.ndarray
    r4: float | np.ndarray
    rho: float | np.ndarray
    total: float | np.ndarray
    revisit: float | np.ndarray = 0.0
    """`MDPConfig.revisit_reward` x the visit value of the entered cell (0 unless configured); part of `total`."""

    def to_dict(self) -> dict[str, float | np.ndarray]:
        return asdict(self)


@dataclass(frozen=True)
class ObstacleRewardTerms(RewardTerms):
    """`RewardTerms` with moving obstacles on: r5, the fifth term of the sum in Eq. 3 (docs/explanation/dynamic.md),
    `DynamicConfig.contact_reward` per contact the AGV began by moving into an obstacle plus
    `DynamicConfig.near_miss_reward` per near-miss zone it entered. Only a world with moving obstacles has it, so the
    paper's reward, and every figure measured without them, is what it was."""

    r5: float = 0.0


def with_obstacle_penalty(terms: RewardTerms, agv_contacts: int, near_misses: int, contact_reward: float,
                          near_miss_reward: float, config: MDPConfig) -> ObstacleRewardTerms:
    """`terms` (one env's) with r5 added to the sum before rho scales it: R = rho (r1 + r2 + r3 + r4 + r5)."""
    r5 = contact_reward * agv_contacts + near_miss_reward * near_misses
    scaled = {"divide": r5 / terms.rho, "multiply": r5 * terms.rho, "none": r5}[config.rho]
    return ObstacleRewardTerms(**{**asdict(terms), "total": terms.total + scaled}, r5=r5)


def default_max_steps(rows: int, cols: int) -> int:
    """Episode cap: 300 on 10x10 and 1200 on 30x30 (Tables 1 and 3), linear in the area between and beyond.

    The line through (100, 300) and (900, 1200) is 187.5 + 1.125 x area; it is floored at 50 steps so tiny maps
    still leave room to explore.
    """
    return max(50, round(187.5 + 1.125 * rows * cols))


def episode_cap(layout: Layout, config: MDPConfig) -> int:
    return config.max_steps if config.max_steps is not None else default_max_steps(layout.rows, layout.cols)


# Every function below takes one env's values (Python numbers, cells as (row, col) tuples) or N envs' values at
# once (NumPy arrays of shape (N,), cells as (rows, cols) pairs of such arrays) and runs the same expressions on
# either: `AGVEnv` and `GridVectorEnv` share one definition of the MDP, not two copies that could drift apart.
Value = int | float | bool | np.ndarray
Pair = tuple[Value, Value]
"""A cell (row, col) or a map shape (rows, cols), for one env or N."""


def _where(condition: Value, if_true: Value, if_false: Value) -> Value:
    """`if_true if condition else if_false`, elementwise when `condition` is an array."""
    if isinstance(condition, np.ndarray):
        return np.where(condition, if_true, if_false)
    return if_true if condition else if_false


def _sign(x: Value) -> Value:
    """-1, 0 or 1 as an int (or an int array): Python's bools subtract, NumPy's do not, ints do in both."""
    return (x > 0) * 1 - (x < 0) * 1


def _columns_to_observation(columns: list[Value]) -> np.ndarray:
    """Feature columns -> one float32 observation (D,) or a batch (N, D)."""
    if isinstance(columns[0], np.ndarray):
        return np.stack(columns, axis=-1).astype(np.float32)
    return np.array(columns, dtype=np.float32)


def _eq2_features(cell: Pair, goal: Pair, shape: Pair, sensed: Sequence[Value]) -> list[Value]:
    """Eq. 2: s = (Px, Py, E0, E1, E2, E3) with Px = sign(xA - xF), Py = sign(yA - yF).

    `sensed` holds the four neighbour values in action order (up, down, left, right): -1 obstacle or outside, 0 free,
    1 goal, as a world reports them.
    """
    dx = cell[1] - goal[1]
    dy = goal[0] - cell[0]  # y grows upwards, against the row
    return [_sign(dx), _sign(dy), *sensed]


def _world_coordinates(cell: Pair, shape: Pair) -> Pair:
    """A cell's (x, y) in world coordinates scaled to [0, 1] by the map's side minus one."""
    rows, cols = shape
    sx, sy = 1.0 / _where(cols > 1, cols - 1, 1), 1.0 / _where(rows > 1, rows - 1, 1)
    return cell[1] * sx, (rows - 1 - cell[0]) * sy


def _offset_features(cell: Pair, goal: Pair, shape: Pair, sensed: Sequence[Value]) -> list[Value]:
    (xa, ya), (xf, yf) = _world_coordinates(cell, shape), _world_coordinates(goal, shape)
    return [xa - xf, ya - yf]


def _position_features(cell: Pair, goal: Pair, shape: Pair, sensed: Sequence[Value]) -> list[Value]:
    return [*_world_coordinates(cell, shape), *_world_coordinates(goal, shape)]


@dataclass(frozen=True)
class ObservationFeatures:
    """One block of the observation: its width and the function that computes its columns from what the world
    reported (cell, goal, map shape, sensed neighbours), for one env or N (see the note above `_where`)."""

    dim: int
    columns: Callable[[Pair, Pair, Pair, Sequence[Value]], list[Value]]


OBSERVATION_EXTENSIONS: dict[str, ObservationFeatures] = {
    "none": ObservationFeatures(0, lambda cell, goal, shape, sensed: []),
    "offset": ObservationFeatures(2, _offset_features),
    "position": ObservationFeatures(4, _position_features),
}
"""`MDPConfig.observation_extension` -> the features appended to the observation.  A feature computed from the
cell, the goal and the map shape is one entry here (and its name in the `Literal` of `MDPConfig`): `AGVEnv`,
`GridVectorEnv` and the observation spaces all read this table, and the vector env gets it vectorised for free.
Features that need a sensor scan are `MDPConfig.observation` kinds, computed per env by `sensing_features`."""

EQ2_FEATURES = ObservationFeatures(OBS_DIM, _eq2_features)


def observation_dim(config: MDPConfig) -> int:
    return EQ2_FEATURES.dim + sensing_dim(config) + OBSERVATION_EXTENSIONS[config.observation_extension].dim


def sensing_dim(config: MDPConfig) -> int:
    """Width of the sensing block (goal features and scan) of the sensing kinds; 0 for "paper"."""
    return {"paper": 0, "lidar": GOAL_DIMS + config.lidar_beams, "local": GOAL_DIMS + config.local_size ** 2,
            "memory": GOAL_DIMS + (MEMORY_CHANNELS + config.memory_motion
                                   + (OVERVIEW_CHANNELS if config.memory_overview else 0)) * config.local_size ** 2
            }[config.observation]


def new_memory(shape: tuple[int, int], config: MDPConfig, evidence_decay: float = 1.0) -> EpisodeMemory | None:
    """A fresh memory for an episode on a map of `shape` when `config` observes one (the "memory" kind), else None;
    `evidence_decay` < 1 (moving obstacles: `DynamicConfig.memory_decay`) lets its cells be free again."""
    return (EpisodeMemory(shape, config.local_size, config.lidar_range, config.memory_overview,
                          config.visit_decay, evidence_decay, config.memory_motion)
            if config.remembers else None)


def goal_features(cell: Cell, goal: Cell) -> np.ndarray:
    """(ux, uy, d / (d + GOAL_SCALE)): where the goal lies and how far, in a form that does not depend on the map
    size, so one network drives 10x10 and 50x50 maps alike; zeros at the goal."""
    dx, dy = goal[1] - cell[1], cell[0] - goal[0]
    d = float(np.hypot(dx, dy))
    if d == 0:
        return np.zeros(GOAL_DIMS, dtype=np.float32)
    return np.array([dx / d, dy / d, d / (d + GOAL_SCALE)], dtype=np.float32)


def scan_in_cells(scan: Scan, cell_size: float, cell_centre: tuple[float, float]
                  ) -> tuple[tuple[float, float], np.ndarray, float]:
    """A scan in cell units as the window kinds read it: the sensor's offset from `cell_centre` (the world position
    of its cell's centre, metres), the ranges and the range."""
    # Inside the cell, as the window kinds need: the origin lies outside only when a belief off the map was clamped
    # to the nearest map cell (worlds.base.locate).
    inside = 0.5 - 1e-6
    origin = (min(max((scan.origin[0] - cell_centre[0]) / cell_size, -inside), inside),
              min(max((scan.origin[1] - cell_centre[1]) / cell_size, -inside), inside))
    return origin, np.asarray(scan.ranges, dtype=np.float64) / cell_size, scan.max_range / cell_size


def sensing_features(cell: Cell, goal: Cell, scan: Scan, cell_size: float, cell_centre: tuple[float, float],
                     config: MDPConfig, memory: EpisodeMemory | None = None, step: int = 0) -> np.ndarray:
    """The sensing block of one env: the goal features and the scan as `config.observation` asks: ranges / range
    ("lidar"), the flattened local window ("local"), or the scan added to the episode's `memory` at `step` and the
    memory's window ("memory"); the window kinds read the hits at cell faces, leaving out what noise could change
    (`read_hits`).
    `scan` is in metres, `cell_centre` the AGV cell's centre in the world frame (metres), so the physical AGV's
    few-centimetre offset from it is accounted for."""
    origin, ranges, max_range = scan_in_cells(scan, cell_size, cell_centre)
    if config.observation == "lidar":
        payload = (np.minimum(ranges, max_range) / max_range).astype(np.float32)
        return np.concatenate([goal_features(cell, goal), payload])
    reading = read_hits(origin, scan.angles, ranges, max_range)
    if config.observation == "memory":
        if memory is None:
            raise ValueError("observation='memory' needs the episode's memory (mdp.new_memory), kept across steps")
        memory.record(step, cell, origin, scan.angles, reading, max_range)
        payload = memory.window(cell, goal).ravel()
        if config.memory_overview:
            payload = np.concatenate([payload, memory.overview_window(cell).ravel()])
    else:
        offset = (goal[0] - cell[0], goal[1] - cell[1])
        payload = local_window(origin, reading, scan.angles, config.local_size, offset).ravel()
    return np.concatenate([goal_features(cell, goal), payload])


def observation(cell: Pair, goal: Pair, shape: Pair, sensed: Sequence[Value], config: MDPConfig,
                sensing: np.ndarray | None = None) -> np.ndarray:
    """The state the learner sees, float32, (D,) for one env or (N, D) for N: Eq. 2, then the sensing block of the
    "lidar" / "local" kinds (`sensing`, from `sensing_features`: (P,) or (N, P)), then the features of
    `config.observation_extension`."""
    extension = OBSERVATION_EXTENSIONS[config.observation_extension]
    columns = [*EQ2_FEATURES.columns(cell, goal, shape, sensed), *extension.columns(cell, goal, shape, sensed)]
    if not config.senses_scan:
        return _columns_to_observation(columns)
    if sensing is None:
        raise ValueError(f"observation={config.observation!r} needs the sensing block (a LiDAR scan)")
    obs = _columns_to_observation(columns)
    return np.concatenate([obs[..., :OBS_DIM], sensing, obs[..., OBS_DIM:]], axis=-1)


def action_mask(sensed: Sequence[Value]) -> np.ndarray:
    """The moves not sensed as blocked, in action order, int8 (1 allowed, 0 blocked: gymnasium's convention, so
    ``env.action_space.sample(mask=info["action_mask"])`` works, and PettingZoo's): (4,) from one env's four
    neighbour values, (N, 4) from N envs' (four (N,) arrays, as `VectorGridWorld.sense` gives them).  What the envs
    put in ``info["action_mask"]`` and `action_masks()`, so a learner masks blocked moves by what the world sensed,
    whatever the observation's layout; it is what the paper's state shows as E_i != -1."""
    if not isinstance(sensed[0], np.ndarray):  # one env's four values: stacking them cost ~30 % of a grid step
        return np.array([value != OBSTACLE for value in sensed], dtype=np.int8)
    return (np.stack(sensed, axis=-1) != OBSTACLE).view(np.int8)


def manhattan(a: Pair, b: Pair) -> Value:
    return abs(a[0] - b[0]) + abs(a[1] - b[1])


def same_cell(a: Pair, b: Pair) -> Value:
    return (a[0] == b[0]) & (a[1] == b[1])


def reward(previous: Pair, current: Pair, goal: Pair, blocked: Value, step: Value, shape: Pair,
           config: MDPConfig, goal_distances: Any = None, visited: Value = 0.0) -> RewardTerms:
    """Eq. 3: R = rho (r1 + r2 + r3 + r4) with rho = h + d; `step` is the 1-based index of this step and `shape` the
    map's (rows, cols).  `goal_distances[cell]` is the shortest-path distance to the goal (`planning.distance_field`
    from the goal, or the vector env's per-env gather), needed when `config.distance` is "geodesic".  `visited` is
    the entered cell's visit value before this step (`EpisodeMemory.visit_value`), for `config.revisit_reward`."""
    if config.distance == "geodesic":
        gained = goal_distances[previous] - goal_distances[current]
    else:
        gained = manhattan(previous, goal) - manhattan(current, goal)
    r1 = _where(gained > 0, config.closer_reward * gained, config.not_closer_reward)
    r2 = _where(same_cell(current, goal), config.goal_reward, config.not_goal_reward)
    r3 = _where(blocked, config.collision_reward, 0.0)
    r4 = config.step_reward * (step if config.step_penalty == "linear" else step ** 0)  # step ** 0: 1, or N ones
    rho = (shape[0] + shape[1]) * 1.0
    raw = r1 + r2 + r3 + r4
    total = {"divide": raw / rho, "multiply": raw * rho, "none": raw}[config.rho]
    revisit = config.revisit_reward * visited * step ** 0  # as r4: a float for one env, (N,) for N
    return RewardTerms(r1, r2, r3, r4, rho, total + revisit, revisit)


def terminated(current: Pair, goal: Pair, blocked: Value, config: MDPConfig) -> Value:
    """The episode ends on the goal, and on a collision when blocked moves do not leave the AGV in place."""
    return same_cell(current, goal) | (blocked & (not config.blocked_stays))


def truncated(step: Value, cap: Value, terminated: Value) -> Value:
    """Cut at the cap, unless the episode terminated on that very step."""
    return _where(terminated, False, step >= cap)
