"""The AGV's own memory of an episode: the map its LiDAR has drawn so far and the cells it has stood on.

The "memory" observation kind (`MDPConfig.observation`) shows the AGV a k x k window of this memory around itself
instead of only what the current scan shows.  Why: a memoryless window policy fails by 2-cycles wherever the way
out lies outside its view (a rack longer than the window, a U-trap's cup, a maze's dead end); remembering what it
has seen, and where it has already been, is what lets one policy tell its second visit of a cell from its first.

What it is built from, and nothing else:
- every LiDAR scan of the episode, read by `scan.read_hits` (hits at cell faces, nothing that range noise could
  change) and turned into cell evidence by `scan.local_window` over the whole footprint of the scan (range
  `lidar_range`): per cell, how many scans ended a beam in it (hits) and how many passed a beam through it (free
  passes).  A cell reads as an obstacle when its hits outnumber its free passes, free when it has free passes and
  no more hits, unknown when no beam has reached it;
- the AGV's own cell at each step, to place each scan in the memory and to count visits: the cell of its own pose
  estimate (`World.cell`: the grid's cell, or its belief with the grid's pose error model; on the physical AGV the
  cell of the estimate of `PhysicsConfig.localisation`), each scan registered from the estimated pose.  The same
  localisation Bug2 and the mapping planner use, the one a warehouse AGV has;
- the goal cell, which the AGV is sent to.

With moving obstacles (`DynamicConfig.memory_decay` < 1) the evidence decays: before a scan is added, the hits
and free passes of every cell it reads (a beam ended in it or passed through it) are multiplied by the decay, so
the latest readings decide (at 0.5 a cell a person walked out of reads free again at the next scan that sees it),
while a cell out of view keeps what was last seen there. Without moving obstacles the counts are plain integers,
as before.

It never reads the map: cells off the map are learnt as obstacles the way every wall is, from the beams that end
in them.  Arrays are sized from the map's shape plus the scan's reach only so that no index check is needed.
"""

from __future__ import annotations

import math

import numpy as np

from agv_mujoco.maps.scan import WINDOW_FREE, WINDOW_GOAL, WINDOW_OBSTACLE, WINDOW_UNKNOWN, HitReading, local_window

MEMORY_CHANNELS = 2
"""The memory window's channels: the remembered map, then the visits."""

OVERVIEW_CHANNELS = 3
"""The overview's channels (`MDPConfig.memory_overview`): per block, the fractions of its cells remembered as
obstacles, remembered as free, and stood on."""

MOTION_DECAY = 0.5
"""The motion channel (`MDPConfig.memory_motion`) of a cell found newly occupied reads 1, then 0.5, 0.25, ... at
the scans after: a body's trail fades within a few steps, its latest cells brightest."""

DEFAULT_VISIT_DECAY = 0.5
"""`MDPConfig.visit_decay` unless a run sets it: the visit channel reads 0.5 once, 0.75 twice, ..."""


def scan_reach(max_range: float) -> int:
    """How many cells from its own a scan of `max_range` cells can mark (the half side of its footprint)."""
    return math.ceil(max_range)


class EpisodeMemory:
    """Scan evidence and visit counts of one episode, in map cells (row, col), for one AGV.

    `record(step, cell, ...)` adds the scan taken at `step` from `cell` and counts the visit; a second call for the
    same step is ignored, so an env may rebuild an observation without counting it twice.  `window(cell, goal)`
    is the k x k x 2 view the observation carries.
    """

    def __init__(self, shape: tuple[int, int], size: int, max_range: float, overview: int = 0,
                 visit_decay: float = DEFAULT_VISIT_DECAY, evidence_decay: float = 1.0, motion: bool = False
                 ) -> None:
        self.size = size
        self.evidence_decay = evidence_decay
        """Factor on every cell's hits and free passes before a scan is added (1: plain counts; module doc)."""
        self.visit_decay = visit_decay
        """A cell stood on n times reads 1 - visit_decay ** n in the visit channel (`MDPConfig.visit_decay`)."""
        self.overview = overview
        self.margin = max(size * max(overview, 1) // 2, scan_reach(max_range))
        rows, cols = shape[0] + 2 * self.margin, shape[1] + 2 * self.margin
        evidence = np.int32 if evidence_decay == 1.0 else np.float64
        self.hits = np.zeros((rows, cols), dtype=evidence)
        self.frees = np.zeros((rows, cols), dtype=evidence)
        self.visits = np.zeros((rows, cols), dtype=np.int32)
        self.motion = np.zeros((rows, cols), dtype=np.float32) if motion else None
        """The motion channel (`MDPConfig.memory_motion`), None when off."""
        self._last_step: int | None = None

    def record(self, step: int, cell: tuple[int, int], origin: tuple[float, float], angles: np.ndarray,
               reading: HitReading, max_range: float) -> None:
        """Add one scan's evidence (`scan.read_hits`) in cell units (`origin`: the sensor's offset from the centre of
        `cell`, x right, y up; `max_range` the scan's range, which sets its footprint)."""
        if step == self._last_step:
            return
        rows, cols = self.hits.shape[0] - 2 * self.margin, self.hits.shape[1] - 2 * self.margin
        if not (0 <= cell[0] < rows and 0 <= cell[1] < cols):
            raise ValueError(f"cell {cell} lies outside the map the memory was made for; clamp the belief first "
                             "(worlds.base.locate)")
        self._last_step = step
        reach = scan_reach(max_range)
        footprint = local_window(origin, reading, angles, 2 * reach + 1, None)
        r0, c0 = cell[0] + self.margin - reach, cell[1] + self.margin - reach
        region = (slice(r0, r0 + 2 * reach + 1), slice(c0, c0 + 2 * reach + 1))
        if self.motion is not None:  # before this scan's evidence: was the cell it hits remembered free?
            self.motion *= MOTION_DECAY
            walked_in = (footprint == WINDOW_OBSTACLE) & self._remembered(region)[1]
            self.motion[region] = np.maximum(self.motion[region], walked_in)
        if self.evidence_decay != 1.0:  # each new reading of a cell first discounts its older ones
            seen = np.where(footprint != WINDOW_UNKNOWN, self.evidence_decay, 1.0)
            self.hits[region] *= seen
            self.frees[region] *= seen
        self.hits[region] += footprint == WINDOW_OBSTACLE
        self.frees[region] += footprint == WINDOW_FREE
        self.visits[cell[0] + self.margin, cell[1] + self.margin] += 1

    def visit_value(self, cell: tuple[int, int]) -> float:
        """The visit channel's value at `cell` now: 1 - visit_decay ** visits."""
        return 1.0 - self.visit_decay ** int(self.visits[cell[0] + self.margin, cell[1] + self.margin])

    def _square(self, cell: tuple[int, int], side: int) -> tuple[slice, slice]:
        """The array region of the `side` x `side` cells centred on `cell` (side odd)."""
        r0, c0 = cell[0] + self.margin - side // 2, cell[1] + self.margin - side // 2
        return slice(r0, r0 + side), slice(c0, c0 + side)

    def _remembered(self, region: tuple[slice, slice]) -> tuple[np.ndarray, np.ndarray]:
        """(obstacle, free) masks of `region`: an obstacle where hits outnumber free passes, free where a beam has
        passed and hits do not outnumber the passes; neither where no beam has reached."""
        hits, frees = self.hits[region], self.frees[region]
        obstacle = hits > frees
        return obstacle, (frees > 0) & ~obstacle

    def window(self, cell: tuple[int, int], goal: tuple[int, int]) -> np.ndarray:
        """(2, k, k) float32 around `cell`, world-aligned (row 0 north): the remembered map in the local window's
        values (obstacle -1, free 0.5, unknown 0, the goal 1) and the visit channel (1 - visit_decay ** visits);
        (3, k, k) with the motion channel."""
        half = self.size // 2
        region = self._square(cell, self.size)
        obstacle, free = self._remembered(region)
        remembered = np.where(obstacle, WINDOW_OBSTACLE, np.where(free, WINDOW_FREE, WINDOW_UNKNOWN)).astype(np.float32)
        dr, dc = goal[0] - cell[0], goal[1] - cell[1]
        if abs(dr) <= half and abs(dc) <= half:
            remembered[dr + half, dc + half] = WINDOW_GOAL
        visits = (1.0 - self.visit_decay ** self.visits[region]).astype(np.float32)
        if self.motion is None:
            return np.stack([remembered, visits])
        return np.stack([remembered, visits, self.motion[region]])

    def overview_window(self, cell: tuple[int, int]) -> np.ndarray:
        """(3, k, k) float32: the memory around `cell` at `overview` cells per block, k blocks a side centred on
        the AGV's block (so it sees k x overview cells a side, 27 x 27 for 9 x 3).  Per block, the fractions of
        its cells remembered as obstacles, remembered as free, and stood on.  Why: the k x k window ends 4 cells
        away, and the way out of a maze's dead end or a U-trap's cup often lies further; the overview shows where
        the remembered map is open, walled or unexplored, and where the AGV has already been, that far."""
        region = self._square(cell, self.size * self.overview)
        cells = np.stack([*self._remembered(region), self.visits[region] > 0])
        blocks = cells.reshape(OVERVIEW_CHANNELS, self.size, self.overview, self.size, self.overview)
        return blocks.mean(axis=(2, 4), dtype=np.float32)
