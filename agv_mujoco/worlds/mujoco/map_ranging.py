"""Map-based re-localisation: the AGV's four rangefinders read against the known map when it arrives at a cell.

A warehouse AGV without floor codes does not run on dead reckoning alone for long: its fleet software knows the
map (it plans on it), so the range from the AGV to a shelf face or wall that the map puts along a sensor's ray is
known, and the measured range corrects the estimate along that axis: the lateral coordinate in an aisle between
shelves, the longitudinal one facing a shelf end or a wall. This is what `MapRanging.correct` does, with the same
rangefinders (rangefinders.py, real ray casts against the physical geometry) that sense the neighbour cells. The
sensors are not made better: the encoders and the gyro keep their noise, the rangefinders theirs
(``rangefinder_noise``); only the estimator uses more of what the AGV measures.

For each ray, with the estimated pose:

1. its world direction must lie within `AXIS_TOLERANCE_DEG` of a grid axis (the primitives hold the heading within
   2 degrees of one, so at rest in a cell every ray qualifies);
2. the map gives the first face along that axis from the sensor: a shelf cell's side or the wall at the map's edge
   (shelf colliders fill their cells exactly and the walls' inner faces lie on the map's edge, builder.py). The face
   must be *unambiguous*: every parallel ray within the pose uncertainty (`gate`, plus the lateral spread of a
   heading error of `HEADING_UNCERTAINTY_DEG` over the range) meets the same face, or a ray that may pass the end
   of a shelf could be matched to the face behind it; and it must lie within the sensor's range limit;
3. the reading must be within `gate` of the expected range. A shorter reading is something not on the map in the
   way, i.e. another AGV: an AGV stands in a free cell, so the side of it a ray meets is at least its own depth
   (0.36 m) before any face, well beyond the 0.2 m gate; a miss or a longer reading means the face is not where
   the estimate says, so it is not trusted either. Rejected readings change nothing. One exception lets an
   estimate that drifted past the gate come back: when both opposing rays of an axis (left and right in an aisle)
   agree on the same offset within `AGREEMENT`, nothing can be in the way of both, and up to `AGREEING_GATE` is
   accepted. (This AGV's rangefinders ride 2 cm above the other AGVs' chassis, agv.xml, so in the simulation
   they look over them; the gate is what keeps a sensor at chassis height, or an unmapped obstacle such as a
   pallet, from corrupting the estimate.)

The sensor coordinate along the axis is then the face's coordinate less the measured range (projected with the
estimated heading), and the estimate moves by the difference; two opposing rays on one axis give the mean of their
two corrections.

**Heading.** One ray per side cannot measure the heading at rest, but driving does: an estimate whose heading is
off by e puts the AGV e * D to the side after a straight drive of D metres, which the next lateral correction
measures. So the lateral corrections along one straight drive (it may have turned in place at its start, not after:
`TURN_SLACK`; along one axis within `STRAIGHT_TOLERANCE`) are summed, cell after cell, and once the drive is at
least `MIN_BASELINE` metres long their sum over its length is the heading error, which is corrected too (at most
`MAX_HEADING_FIX_DEG`; a larger one is not trusted); the next drive starts there.

**Gyro scale.** The gyro's residual scale-factor error (0.2 % std, `PhysicsConfig.gyro_scale_error`; up to 0.4 %
drawn on some AGVs of the figures) adds 0.4-0.7 degrees per quarter turn on such an AGV, 1-3 degrees over a fleet
run's hundreds of turns, i.e. 2-5 cm of lateral drift per metre: more than the gate after a few cells without a
lateral face (measured, docs/explanation/fleet.md). So the ranging also calibrates the scale, as an AGV's localisation
filter does: the heading error a correction finds, over the signed turning since the previous heading correction (at
least `MIN_CALIBRATION_TURN_DEG`), is the scale-factor error, and the estimate's `yaw_scale` takes `SCALE_GAIN` of
it (within `MAX_SCALE_CORRECTION`). The gyro and its noise are unchanged; the estimator learns its scale.

**Noise.** With exact rangefinders (``rangefinder_noise`` 0, the default) a reading is taken at face value:
position, heading and scale are corrected in full. With noisy ones that would put their noise into the estimate
(2 cm on a lateral reading is 0.8 degrees of "heading" over a 1.5 m drive), so each correction is weighted as a
scalar Kalman filter would: the position by its drift since the last correction (`POSITION_FLOOR`, growing by
`POSITION_DRIFT` per metre) against the readings' variance, the heading by its own variance (grown by turning at
`SCALE_UNCERTAINTY`, shrunk by each correction) against that of the two lateral readings over the drive.

Where it runs: in the fleet (`fleet/physics.py`) whenever an AGV's primitive ends, i.e. at rest in a cell, on by
default there (``PhysicsConfig.map_ranging`` None means "the world's default"): the fleet's execution layer plans
on the map, and this is what a mapped-warehouse AGV does. In the single-AGV world (`MujocoWorld`) after each move,
off by default: its figures (docs/explanation/transfer.md) are measured without it, and the single-AGV policy does not
know the map; docs/explanation/fleet.md has the comparison with it on.
"""

from __future__ import annotations

import math
from typing import Protocol

import mujoco

from agv_mujoco.maps.layout import Layout
from agv_mujoco.worlds.mujoco.sensing import BODY_ORDER

AXIS_TOLERANCE_DEG = 5.0
"""A ray is used only when its estimated direction is within this of a grid axis."""
HEADING_UNCERTAINTY_DEG = 1.0
"""Heading error the ambiguity test allows for (and the heading's prior std with noisy rangefinders): the heading
corrections below keep the estimate within about a degree; the lateral spread it causes grows with the range."""
GATE = 0.2
"""Largest accepted difference (m) between a measured and an expected range; also the position uncertainty the
ambiguity test allows for. Below the 0.36 m that another AGV in the way shortens a reading by at least."""
AGREEMENT = 0.02
"""Two opposing rays on one axis whose residuals agree within this (m) see the same offset from both sides, which
no AGV in the way can cause (it blocks one side): they are trusted up to `AGREEING_GATE`. Widened by three times
the std of the two readings' difference with noisy rangefinders."""
AGREEING_GATE = 0.45
"""Largest correction (m) two agreeing opposing rays may make: under half a cell, so the cell stays the same."""
MIN_BASELINE = 1.5
"""Shortest straight drive (m) whose lateral correction also corrects the heading: over 1.5 m a millimetre of
lateral error is 0.04 degrees."""
STRAIGHT_TOLERANCE = 0.05
"""A drive counts as straight along one axis when it moved at most this share of its length along the other."""
TURN_SLACK = 0.05
"""A heading correction needs the drive since the lateral anchor to be one straight line: the AGV may have turned in
place at the anchor (which changes the heading error: the gyro's scale factor; the drive then measures the new
one), but not after it had moved more than this (m) from there."""
SCALE_UNCERTAINTY = 0.005
"""Std of the gyro's scale-factor error the noise weighting assumes (0.5 %, over twice the specified 0.2 %): the
heading's variance grows by its square times the turning."""
POSITION_FLOOR = 0.005
"""Std (m) of the estimate's position error just after a correction, as the noise weighting assumes ..."""
POSITION_DRIFT = 0.02
"""... growing by this much per metre travelled (2 %: a heading error of a degree)."""
MIN_CALIBRATION_TURN_DEG = 80.0
"""Signed turning (deg) between two heading corrections above which the second also calibrates the gyro's scale."""
SCALE_GAIN = 0.5
"""Share of the measured scale-factor error corrected at once: a heading error also holds a little bias drift."""
MAX_SCALE_CORRECTION = 0.02
"""Largest scale-factor correction (2 %, ten times the gyro's specified 0.2 % std)."""
MAX_HEADING_FIX_DEG = 5.0
"""Largest heading correction (deg) trusted; the gyro is never off by more over a run."""


class Correctable(Protocol):
    """A pose estimate the ranging can move (odometry.WheelOdometry)."""

    x: float
    y: float
    yaw: float
    path: float
    path_at_turn: float
    turned: float
    yaw_scale: float
    range_fixes: int


def range_sites(model: mujoco.MjModel, prefix: str = "") -> list[tuple[float, float]]:
    """Body-frame (x, y) of the four rangefinder sites, body order front, left, back, right (agv.xml puts them on
    the chassis body, whose origin is the pose the odometry estimates)."""
    return [tuple(float(v) for v in model.site(f"{prefix}range_{side}").pos[:2]) for side in BODY_ORDER]


class MapRanging:
    """Corrects a pose estimate from the four rangefinder readings and the map (module doc)."""

    def __init__(self, layout: Layout, sites: list[tuple[float, float]], max_range: float, gate: float = GATE,
                 noise: float = 0.0) -> None:
        """`noise` is the rangefinders' noise std (m) as specified (``rangefinder_noise``): with it, corrections are
        weighted against the estimate's own uncertainty (module doc, Noise)."""
        self.layout, self.sites, self.max_range, self.gate, self.noise = layout, sites, max_range, gate, noise
        self._fixed_path: list[float | None] = [None, None]
        """Per axis: the estimate's `path` at that coordinate's last correction."""
        self._heading_var = math.radians(HEADING_UNCERTAINTY_DEG) ** 2
        """Variance (rad^2) of the estimate's heading error, grown by turning, shrunk by heading corrections."""
        self._turned_seen: float | None = None
        self.rejected = 0
        """Readings that had a face to compare with but fell outside the gate (another AGV in the way, mostly)."""
        self._anchors: list[tuple[float, float, float, float] | None] = [None, None]
        """Per axis (x, y): where a straight drive began (the estimate just after a correction of that coordinate),
        the estimate's `path` then, and the sum of that coordinate's corrections since."""
        self._turned_at_fix: float | None = None
        """The estimate's `turned` at the last heading correction."""

    def expected_face(self, axis: int, normal: float, lateral: float) -> float | None:
        """The coordinate of the first face along grid `axis` (0 +x, 1 +y, 2 -x, 3 -y) from the point at `normal`
        (the coordinate along the axis) and `lateral` (the other one), or None when the point is not in a free cell."""
        layout, s = self.layout, self.layout.cell_size
        x, y = (normal, lateral) if axis % 2 == 0 else (lateral, normal)
        row, col = layout.rows - 1 - math.floor(y / s), math.floor(x / s)
        if not layout.is_free((row, col)):
            return None
        dr, dc = ((0, 1), (-1, 0), (0, -1), (1, 0))[axis]
        while layout.is_free((row + dr, col + dc)):
            row, col = row + dr, col + dc
        # The face is the far side of the last free cell along the axis: its boundary with a shelf or the map edge.
        if axis == 0:
            return (col + 1) * s
        if axis == 2:
            return col * s
        return (layout.rows - row) * s if axis == 1 else (layout.rows - row - 1) * s

    def _residual(self, axis: int, sx: float, sy: float, error: float, reading: float) -> float | None:
        """Measured minus estimated sensor coordinate (m, along the axis's positive direction) for one reading; None
        when the map has no unambiguous face within range along the ray, inf for a miss where it has one."""
        positive = 1.0 if axis < 2 else -1.0
        normal, lateral = (sx, sy) if axis % 2 == 0 else (sy, sx)
        face = self.expected_face(axis, normal, lateral)
        if face is None:
            return None
        expected = positive * (face - normal)
        if expected > self.max_range:
            return None
        spread = self.gate + expected * math.tan(math.radians(HEADING_UNCERTAINTY_DEG))
        if any(self.expected_face(axis, normal, lateral + side * spread) != face for side in (-1.0, 1.0)):
            return None  # the ray may pass a shelf's end: the face it meets is not certain
        if reading < 0:
            return math.inf
        return positive * (expected - reading * math.cos(error))

    def correct(self, estimate: Correctable, ranges: list[float]) -> int:
        """Move `estimate` by what `ranges` (body order, -1 a miss) say against the map; returns the number of axes
        (0-2) corrected."""
        c, s = math.cos(estimate.yaw), math.sin(estimate.yaw)
        residuals: dict[int, list[float]] = {0: [], 1: []}
        for j, ((ox, oy), reading) in enumerate(zip(self.sites, ranges, strict=True)):
            direction = estimate.yaw + j * math.pi / 2
            axis = round(direction / (math.pi / 2)) % 4
            error = math.remainder(direction - axis * math.pi / 2, 2 * math.pi)
            if abs(error) > math.radians(AXIS_TOLERANCE_DEG):
                continue
            sx, sy = estimate.x + c * ox - s * oy, estimate.y + s * ox + c * oy
            residual = self._residual(axis, sx, sy, error, reading)
            if residual is not None:
                residuals[axis % 2].append(residual)
        if self._turned_seen is not None:  # turning since the last call: the gyro's scale error grows the heading's
            self._heading_var += (SCALE_UNCERTAINTY * (estimate.turned - self._turned_seen)) ** 2
        self._turned_seen = estimate.turned
        agreement = AGREEMENT + 3.0 * math.sqrt(2.0) * self.noise
        corrected = 0
        for k in (0, 1):
            accepted = [r for r in residuals[k] if abs(r) <= self.gate]
            if not accepted and len(residuals[k]) == 2 and abs(residuals[k][0] - residuals[k][1]) <= agreement:
                accepted = [r for r in residuals[k] if abs(r) <= AGREEING_GATE]  # both sides: no AGV in the way
            self.rejected += len(residuals[k]) - len(accepted)
            if not accepted:
                continue
            residual = sum(accepted) / len(accepted)
            shift = residual * self._position_gain(estimate, k, len(accepted))
            keep_anchor = self._track_heading(estimate, k, residual, shift)
            if k == 0:
                estimate.x += shift
            else:
                estimate.y += shift
            self._fixed_path[k] = estimate.path
            if not keep_anchor:
                self._anchors[k] = (estimate.x, estimate.y, estimate.path, 0.0)
            corrected += 1
        estimate.range_fixes += corrected
        return corrected

    def _position_gain(self, estimate: Correctable, axis: int, readings: int) -> float:
        """Share of a measured offset to correct: 1 with exact rangefinders, else the Kalman gain of the estimate's
        drift since the axis's last correction against the readings' noise (module doc, Noise)."""
        noise_var = self.noise * self.noise / readings
        if noise_var == 0.0:
            return 1.0
        last = self._fixed_path[axis]
        if last is None:
            return 1.0
        drift_var = (POSITION_FLOOR + POSITION_DRIFT * (estimate.path - last)) ** 2
        return drift_var / (drift_var + noise_var)

    def _track_heading(self, estimate: Correctable, axis: int, residual: float, shift: float) -> bool:
        """Account a lateral offset `residual` (m along coordinate `axis`, of which `shift` is about to be
        corrected) to the straight drive since the axis's anchor, and correct the heading once that drive is
        `MIN_BASELINE` long (module doc). Returns whether the anchor stays (a straight drive still too short);
        otherwise the caller sets a new one."""
        anchor = self._anchors[axis]
        if anchor is None or estimate.path_at_turn > anchor[2] + TURN_SLACK:
            return False  # no anchor, or the AGV turned after it left it: not one straight drive
        dx, dy = estimate.x - anchor[0], estimate.y - anchor[1]
        travel, across = (dy, dx) if axis == 0 else (dx, dy)
        if abs(across) > STRAIGHT_TOLERANCE * max(abs(travel), MIN_BASELINE):
            return False
        total = anchor[3] + residual  # the corrections since the anchor and what is left: the drive's whole drift
        if abs(travel) < MIN_BASELINE:
            self._anchors[axis] = (*anchor[:3], anchor[3] + shift)
            return True
        # The estimate went e * travel to the left of the true drive (heading e too far anticlockwise); the
        # corrections bring it back: e = -total . left(d) / |d|^2, left(d) = (-dy, dx).
        error = (total * dy if axis == 0 else -total * dx) / (dx * dx + dy * dy)
        if abs(error) > math.radians(MAX_HEADING_FIX_DEG):
            return False
        noise_var = 2.0 * self.noise * self.noise / (dx * dx + dy * dy)  # two readings, one at each end
        if noise_var > 0.0:
            gain = self._heading_var / (self._heading_var + noise_var)
            error *= gain
            self._heading_var *= 1.0 - gain
        estimate.yaw = math.remainder(estimate.yaw - error, 2 * math.pi)
        if self._turned_at_fix is not None:  # the error grew over the turns since the last fix: the gyro's scale
            turned = estimate.turned - self._turned_at_fix
            if abs(turned) >= math.radians(MIN_CALIBRATION_TURN_DEG):
                scale = estimate.yaw_scale / (1.0 + SCALE_GAIN * error / turned)
                estimate.yaw_scale = min(max(scale, 1.0 - MAX_SCALE_CORRECTION), 1.0 + MAX_SCALE_CORRECTION)
        self._turned_at_fix = estimate.turned
        return False
