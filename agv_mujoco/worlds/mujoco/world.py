"""`MujocoWorld`: the `World` interface over the physical warehouse, so the env and every agent run on it unchanged.

A move asks the rangefinders first: towards a sensed obstacle the AGV does not move at all (the grid world's rule),
otherwise it turns in place to the travel axis (skipped when aligned; with `reverse` it may drive backwards rather
than turn around) and drives to the neighbour cell centre.  The cell it reports is read from the chassis pose, so a
primitive that timed out shows up as what physically happened, never as a silent success.

Localisation (`PhysicsConfig.localisation`, docs/explanation/localisation.md): the cell the world reports, the
heading that rotates the rangefinders into world order, the pose the LiDAR's hits are registered from and the pose
the primitives steer on all come from the AGV's own estimate; only the physics, the contact count, `true_cell`,
the ground-truth telemetry (`telemetry`, `last_scan`) and the video use the true pose.  With ``truth`` the estimate
is the true pose.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from typing import Any

import mujoco
import numpy as np

from agv_mujoco.maps.layout import Cell, Layout
from agv_mujoco.maps.planning import ACTION_DELTAS
from agv_mujoco.maps.scan import Scan
from agv_mujoco.maps.scan_matching import ScanMatcher
from agv_mujoco.worlds.base import Belief, MoveResult, Sensed, World, locate
from agv_mujoco.worlds.mujoco.builder import (
    build_spec,
    cell_at,
    cell_centre,
    check_cell_size,
    rack_meshes,
    rangefinder_offsets,
)
from agv_mujoco.worlds.mujoco.config import PhysicsConfig
from agv_mujoco.worlds.mujoco.controller import PhaseResult, WheelController, wrap
from agv_mujoco.worlds.mujoco.disturbances import RangeNoise, apply_to_spec
from agv_mujoco.worlds.mujoco.floor_codes import add_to_spec
from agv_mujoco.worlds.mujoco.frames import FrameRenderer, Ray
from agv_mujoco.worlds.mujoco.lidar import Lidar
from agv_mujoco.worlds.mujoco.map_ranging import MapRanging, range_sites
from agv_mujoco.worlds.mujoco.mjcf_document import mjcf_text
from agv_mujoco.worlds.mujoco.odometry import WheelOdometry, commissioned_track, dead_reckoning
from agv_mujoco.worlds.mujoco.rangefinders import Rangefinders
from agv_mujoco.worlds.mujoco.sensing import neighbour_values

AXIS_YAW = (math.pi / 2, -math.pi / 2, math.pi, 0.0)
"""World direction of each action (up, down, left, right) as a yaw angle."""

PRIOR_POSITION_STD = 0.005
PRIOR_POSITION_DRIFT = 0.01
"""The scan matcher's prior: the dead-reckoning estimate's position std (m) after a match, growing by this share of
the distance driven since (encoder noise, a heading error of a degree or two)."""
PRIOR_HEADING_STD_DEG = 0.5
PRIOR_HEADING_DRIFT = 0.01
"""... and its heading std (deg), growing by this share of the turning since (the gyro's scale error and bias)."""
MATCH_GATE = 5.0
"""A scan match that moves the estimate by more than this many prior stds is refused (`MujocoWorld._match_scan`)."""


class MujocoWorld(World):
    """The physical warehouse world.

    Args:
        config: physics settings; keyword `options` override its fields (``MujocoWorld(timestep=0.001)``), which is
            how ``make_world("mujoco", **options)`` and the env's ``world_options`` reach it.
        camera: the camera `render` uses: "chase" (follows the AGV) or "top" (the whole map).

    After `reset`, `model`, `data` and `spec` are the compiled warehouse, its state and the spec it came from.
    """

    name = "mujoco"

    def __init__(self, config: PhysicsConfig | None = None, camera: str = "chase", **options: Any) -> None:
        base = config or PhysicsConfig()
        fields = {f.name for f in dataclasses.fields(PhysicsConfig)}
        unknown = sorted(set(options) - fields)
        if unknown:
            raise ValueError(f"unknown physics options {unknown}; PhysicsConfig has {sorted(fields)}")
        self.config = dataclasses.replace(base, **options)
        self.camera = camera
        self.layout: Layout | None = None
        self.spec: mujoco.MjSpec | None = None
        self.model: mujoco.MjModel | None = None
        self.data: mujoco.MjData | None = None
        self.controller: WheelController | None = None
        self._renderers: dict[tuple[int, int], Any] = {}
        self._body_yaw = 0.0
        self._noise: RangeNoise | None = None
        self._lidar: Lidar | None = None
        self._sweeper: Lidar | None = None
        self._matcher: ScanMatcher | None = None
        self.last_scan: Scan | None = None
        """The last LiDAR scan as it physically happened (true origin and directions), for ground-truth logs."""
        self.scan_matches = 0
        """Scan matches that moved the estimate since the last reset (odometry+scan)."""
        self.rejected_matches = 0
        """Scan matches refused since the last reset: a correction far beyond the dead reckoning's drift."""
        self._matched_at = (0.0, 0.0)

    # -- building -----------------------------------------------------------------------------------------------
    def _same_map(self, layout: Layout) -> bool:
        old = self.layout
        return (old is not None and old.cell_size == layout.cell_size and old.shape == layout.shape
                and np.array_equal(old.obstacles, layout.obstacles))

    def _build(self, layout: Layout) -> None:
        self.close()
        check_cell_size(layout.cell_size, self.config.rangefinder_range)
        self.spec = build_spec(layout, self.config.timestep)
        apply_to_spec(self.spec, self.config)
        if self.config.reads_floor_codes:
            add_to_spec(self.spec, layout)
        self._extend_spec(self.spec, layout)
        self.model = self.spec.compile()
        self.data = mujoco.MjData(self.model)
        self.controller = WheelController(self.model, self.data, self.config)
        self._rangefinders = Rangefinders(self.model, self.data, self.config.rangefinder_range)
        # Threshold per sensor: cell size less the sensor's offset from the chassis centre along its ray (sensing.py).
        self._thresholds = [layout.cell_size - offset for offset in rangefinder_offsets(self.spec)]
        self._ranges_time: float | None = None
        self._ranges: list[float] = []
        self._track: float | None = None
        """The odometry's commissioned effective track (odometry.py), measured once per built model."""
        self._root_qpos = int(self.model.joint("agv_root").qposadr[0])
        self._ride_height = float(self.model.body("agv").pos[2])
        left, right = (int(self.model.sensor(f"wheel_{side}_vel").adr[0]) for side in ("left", "right"))
        # MjData's arrays are views valid for its lifetime; `data.ctrl` builds a new one per access (motion_sample).
        # The wheel commands and the encoders as one view each, (left, right), so a sample reads each pair with
        # one `tolist`: a stride of right - left picks both encoders wherever the model put them.
        self._wheel_commands = self.data.ctrl[:2]
        self._encoders = self.data.sensordata[left::right - left][:2]
        self.motion_sample = self.motion_sampler(tuple)

    def _extend_spec(self, spec: mujoco.MjSpec, layout: Layout) -> None:
        """Add to the warehouse before it compiles: nothing here; the world with moving obstacles adds their bodies
        (movers.py)."""

    def reset(self, layout: Layout, start: Cell, rng: np.random.Generator) -> None:
        if not self._same_map(layout):
            self._build(layout)
        self.layout = layout
        # A new task on the same map keeps the compiled model: only the goal marker (a mocap body) moves.
        goal_xy = cell_centre(layout, layout.goal)
        self.spec.body("goal").pos = [*goal_xy, 0.0]
        self.spec.body("agv").pos = [*cell_centre(layout, start), self._ride_height]
        self.model.body_pos[self.model.body("goal").id, :2] = goal_xy
        cfg = self.config
        lidar_noise = sweep_noise = None
        if cfg.rangefinder_noise > 0:  # its own streams, drawn from the reset rng only when noise is on
            seed = int(rng.integers(2 ** 63))
            self._noise = RangeNoise(cfg.rangefinder_noise, np.random.default_rng(seed))
            lidar_noise = RangeNoise(cfg.rangefinder_noise, np.random.default_rng([seed, 1]))
            sweep_noise = RangeNoise(cfg.rangefinder_noise, np.random.default_rng([seed, 2]))
        self._lidar = Lidar(self.model, self.data, lidar_noise)
        self.last_scan = None
        self._ranging = self._matcher = self._sweeper = None
        if cfg.map_ranging_on(world_default=False):  # off by default here: the single-AGV figures are without it
            self._ranging = MapRanging(layout, range_sites(self.model), cfg.rangefinder_range,
                                       noise=cfg.rangefinder_noise)
        if cfg.scan_matching:
            self._sweeper = Lidar(self.model, self.data, sweep_noise)
            site = self.model.site_pos[self._sweeper.site]
            self._matcher = ScanMatcher(layout.cols * layout.cell_size, layout.rows * layout.cell_size,
                                        cfg.scan_match_range, (float(site[0]), float(site[1])),
                                        cfg.rangefinder_noise / math.sqrt(cfg.scan_match_sweeps))
        if cfg.dead_reckoning:  # as the noise: its own streams, drawn only when odometry is on
            self.controller.estimate = self._odometry(layout, int(rng.integers(2 ** 63)))
        heading = cfg.start_heading_deg
        if heading is None:
            heading = 90.0 * int(rng.integers(4))
        self.place(start, heading)

    def _odometry(self, layout: Layout, seed: int) -> WheelOdometry:
        """The dead-reckoning estimate the odometry options ask for (odometry.py), its sensors' noise drawn from
        `seed`: encoders always, the gyro for heading or the commissioned encoder track, floor codes if on."""
        cfg, ctl = self.config, self.controller
        if not cfg.odometry_gyro and self._track is None:
            self._track = commissioned_track(self.model, lambda d: WheelController(self.model, d, cfg))
        return dead_reckoning(self.model, self.data, layout, cfg, ctl.wheel_radius, self._track or ctl.track, seed)

    def place(self, cell: Cell, heading_deg: float) -> None:
        """Put the AGV at rest on a cell centre with a heading (0 faces +x): tests and resets start from here."""
        if self.layout is None:
            raise RuntimeError("reset the world with a layout before placing the AGV")
        if not self.layout.is_free(cell):
            raise ValueError(f"cannot place the AGV on {cell}: not a free cell of the map")
        mujoco.mj_resetData(self.model, self.data)
        x, y = cell_centre(self.layout, cell)
        half = math.radians(heading_deg) / 2
        a = self._root_qpos
        self.data.qpos[a:a + 7] = [x, y, self._ride_height, math.cos(half), 0.0, 0.0, math.sin(half)]
        mujoco.mj_forward(self.model, self.data)
        self._ranges_time = None
        self._body_yaw = math.radians(heading_deg)
        self.controller.reset_counters()
        if self.controller.estimate is not None:
            self.controller.estimate.reset(x, y, self._body_yaw)
        if self._matcher is not None:  # the first sweep, from the known start pose, starts the episode's map
            self._matcher.reset()
            self.scan_matches = self.rejected_matches = 0
            self._matched_at = (0.0, 0.0)
            self._matcher.insert((x, y, self._body_yaw), *self._sweep())

    # -- the World interface ------------------------------------------------------------------------------------
    @property
    def cell(self) -> Cell:
        """The cell the AGV believes it is in (the cell of its estimate), clamped to the map (`belief` says when)."""
        return self._belief()[0]

    @property
    def belief(self) -> Belief:
        """Where the estimate's own cell lies: "ok", "off_map" (then `cell` is the nearest map cell) or
        "in_shelf" (`worlds.base.locate`)."""
        return self._belief()[1]

    def _belief(self) -> tuple[Cell, Belief]:
        x, y, _ = self.controller.believed_pose()
        return locate(self.layout, cell_at(self.layout, x, y))

    @property
    def true_cell(self) -> Cell:
        x, y, _ = self.controller.pose()
        return cell_at(self.layout, x, y)

    def ranges(self) -> list[float]:
        """The four rangefinder distances (m) in body order front, left, back, right; -1 when nothing is hit
        within `rangefinder_range`. With `rangefinder_noise`, the noisy measurements. Cast once per simulated instant
        (rangefinders.py), however often they are read at that instant."""
        now = float(self.data.time)
        if now != self._ranges_time:
            self._ranges_time, self._ranges = now, self._rangefinders.read()
        ranges = list(self._ranges)
        return self._noise(ranges, float(self.data.time)) if self._noise is not None else ranges

    def rays(self) -> list[Ray]:
        """The four rangefinder rays as last read, for drawing (frames.Marks)."""
        return [Ray(tuple(o), tuple(e), hit) for o, e, hit in self._rangefinders.rays(self.ranges())]

    def sense(self) -> Sensed:
        _, _, yaw = self.controller.believed_pose()
        return neighbour_values(self.ranges(), self._thresholds, yaw, self.cell, self.layout.goal)

    def scan(self, beams: int, max_range: float) -> Scan:
        """The LiDAR scan as the AGV registers it, from its estimate (lidar.py); `last_scan` keeps the physical one."""
        _, _, yaw = self.controller.pose()
        estimate = self.controller.estimate
        registered, self.last_scan = self._lidar.scan(beams, max_range, yaw,
                                                      None if estimate is None else estimate.pose())
        return registered

    def _sweep(self) -> tuple[np.ndarray, np.ndarray]:
        """The scan matcher's sweep (body-frame angles, ranges), taken at rest: with `scan_match_sweeps` > 1 the
        AGV stands (zero wheel commands, the physics and the estimate running) while the LiDAR takes that many,
        `scan_match_sweep_hz` apart, averaged beam by beam; a beam that missed in any of them is a miss (a far wall
        at the edge of the range would otherwise average a miss into a false hit)."""
        cfg = self.config

        def take() -> tuple[np.ndarray, np.ndarray]:
            return self._sweeper.sweep(cfg.scan_match_beams, cfg.scan_match_range, self.controller.pose()[2])

        angles, ranges = take()
        if cfg.scan_match_sweeps == 1:
            return angles, ranges
        sweeps = [ranges]
        ticks = max(1, round(cfg.control_hz / cfg.scan_match_sweep_hz))
        for _ in range(cfg.scan_match_sweeps - 1):
            for _ in range(ticks):
                self.controller.tick(0.0, 0.0)
            sweeps.append(take()[1])
        stacked = np.array(sweeps)
        missed = (stacked >= cfg.scan_match_range).any(axis=0)
        return angles, np.where(missed, cfg.scan_match_range, stacked.mean(axis=0))

    def _match_scan(self) -> None:
        """At rest after a move: correct the estimate by matching a sweep against the episode's scans, then add the
        sweep to them from the corrected pose (odometry+scan; scan_matching.py).  The prior's spread grows with the
        travel and the turning since the last match: the dead reckoning's drift.  A correction far beyond that spread
        (`MATCH_GATE` of them) is a wrong match in a repetitive place, not drift: the estimate keeps its dead
        reckoning and the sweep is not mapped."""
        estimate = self.controller.estimate
        angles, ranges = self._sweep()
        path, turned = estimate.path - self._matched_at[0], abs(estimate.turned - self._matched_at[1])
        spread = (PRIOR_POSITION_STD + PRIOR_POSITION_DRIFT * path,
                  math.radians(PRIOR_HEADING_STD_DEG) + PRIOR_HEADING_DRIFT * turned)
        prior = estimate.pose()
        match = self._matcher.match(prior, angles, ranges, spread)
        shift = math.hypot(match.pose[0] - prior[0], match.pose[1] - prior[1])
        if shift > MATCH_GATE * spread[0] or abs(wrap(match.pose[2] - prior[2])) > MATCH_GATE * spread[1]:
            self.rejected_matches += 1
            return
        if match.pose != prior:
            estimate.x, estimate.y, estimate.yaw = match.pose
            self.scan_matches += 1
        self._matched_at = (estimate.path, estimate.turned)
        self._matcher.insert(estimate.pose(), angles, ranges)

    def move(self, action: int) -> MoveResult:
        start_time, touches_before = self.data.time, self.controller.touches
        here = self.cell
        if self.sense()[action] == -1:
            return MoveResult(here, True, self._details(here, start_time, touches_before, PhaseResult()))
        phases = self.drive_to_neighbour(action)
        if self._ranging is not None:  # at rest in the new cell: correct the estimate against the map
            self._ranging.correct(self.controller.estimate, self.ranges())
        if self._matcher is not None:  # ... or against what the AGV has scanned so far
            self._match_scan()
        cell = self.cell
        return MoveResult(cell, False, self._details(cell, start_time, touches_before, phases))

    def drive_to_neighbour(self, action: int) -> PhaseResult:
        """The motion of a move without its sensing: turn to the travel axis if needed, drive to the neighbour
        cell's centre. `move` calls it once the way is clear; scripts/bench/bench_physics.py times it bare."""
        ctl = self.controller
        here = self.cell
        _, _, yaw = ctl.believed_pose()
        axis = AXIS_YAW[action]
        body_yaw = axis
        if self.config.reverse and abs(wrap(axis + math.pi - yaw)) < abs(wrap(axis - yaw)):
            body_yaw = wrap(axis + math.pi)
        self._body_yaw = body_yaw
        turn = PhaseResult()
        if abs(wrap(body_yaw - yaw)) >= math.radians(self.config.heading_tolerance_deg):
            turn = ctl.turn(body_yaw)
        dr, dc = ACTION_DELTAS[action]
        tx, ty = cell_centre(self.layout, (here[0] + dr, here[1] + dc))
        drive = PhaseResult(timeout=True) if turn.timeout else ctl.drive(tx, ty, axis, body_yaw)
        return PhaseResult(turn.steps + drive.steps, turn.timeout or drive.timeout)

    def _details(self, cell: Cell, start_time: float, touches_before: int, phases: PhaseResult) -> dict[str, Any]:
        """The physical figures of one move, for the env's `info` (documented in docs/explanation/physics.md)."""
        x, y, yaw = self.controller.pose()
        cx, cy = cell_centre(self.layout, cell)
        details = {
            "sim_time": float(self.data.time),
            "move_time": float(self.data.time - start_time),
            "physics_steps": phases.steps,
            "pose_error": (math.hypot(x - cx, y - cy), abs(math.degrees(wrap(yaw - self._body_yaw)))),
            "contacts": self.controller.touches - touches_before,
            "contacts_total": self.controller.touches,
            "timeout": phases.timeout,
        }
        if self.controller.estimate is not None:  # how far the odometry estimate has drifted from the truth
            ex, ey, eyaw = self.controller.estimate.pose()
            details["odometry_error"] = (math.hypot(ex - x, ey - y), abs(math.degrees(wrap(eyaw - yaw))))
            details["odometry_fixes"] = self.controller.estimate.fix_count
        if self._matcher is not None:
            details["scan_matches"], details["rejected_matches"] = self.scan_matches, self.rejected_matches
        return details

    # -- views for recorders and renderers ----------------------------------------------------------------------
    def motion_sample(self) -> tuple[float, float, float, float, float, float, float, float]:
        """The AGV mid-move, as one flat tuple for recorders that sample it at 10 Hz from the tick hooks: (sim time
        (s), x, y, yaw (m, rad), left and right wheel speed commands, left and right wheel encoders (rad/s)).  A tuple
        rather than `telemetry`'s dict: 1,240 samples per 8 physical episodes, and neither the dict nor its lists
        are needed to write them (scripts/bench/bench_mcap.py).  Each built model replaces this method by
        ``motion_sampler(tuple)``, bound to its state."""
        return self.motion_sampler(tuple)()

    def motion_sampler(self, keep: Callable[[tuple[float, ...]], Any]) -> Callable[[], Any]:
        """A function that takes one `motion_sample` and hands it to `keep`, with the state's views and the pose
        read bound once.  A recorder calls it from inside the physics loop, ~1,300 times per 8 physical episodes,
        where the caches are cold and each Python frame and lookup costs several times what it costs elsewhere: one
        frame and one tuple per sample (scripts/bench/bench_mcap.py).  Valid until the world is rebuilt."""
        data, pose = self.data, self.controller.pose
        commands, encoders = self._wheel_commands.tolist, self._encoders.tolist
        return lambda: keep((data.time, *pose(), *commands(), *encoders()))

    def telemetry(self) -> dict[str, Any]:
        """A snapshot for recorders: the true pose (m, rad) and, when the AGV estimates its own, `estimate` (x, y,
        yaw) and `localisation`; the raw rangefinder distances in body order front, left, back,
        right (m, -1 = nothing hit), wheel speed commands and the wheel encoders (rad/s, left then right), sim
        time (s). Sensor values are those of the last control tick, which is when recorders sample; mid-move samples
        use `motion_sample`, which casts no rays."""
        sim_time, x, y, yaw, left, right, left_speed, right_speed = self.motion_sample()
        snapshot = {"sim_time": sim_time, "x": x, "y": y, "yaw": yaw, "wheel_commands": [left, right],
                    "wheel_velocities": [left_speed, right_speed], "rangefinders": self.ranges()}
        if self.last_scan is not None:
            snapshot["lidar"] = self._lidar_telemetry()
        if self.controller.estimate is not None:  # what the AGV believes (an odometry topic), beside the truth
            snapshot["estimate"] = list(self.controller.estimate.pose())
            snapshot["localisation"] = self.config.localisation_mode
        return snapshot

    def _lidar_telemetry(self) -> dict[str, Any]:
        """The last LiDAR sweep in the sensor's own frame (a LaserScan): site pose, body-frame angles, ranges (m)."""
        scan = self.last_scan
        site = self.model.site("lidar")
        return {"frame": "lidar", "origin": [*scan.origin, float(self.data.site_xpos[site.id][2])],
                "heading": scan.heading, "angles": scan.body_angles().tolist(), "ranges": scan.ranges.tolist(),
                "max_range": scan.max_range}

    def mjcf_xml(self) -> str:
        """The current world as one self-contained MJCF document (`mjcf_document.mjcf_text`), its racks' numbers
        from the arrays they were built from (`builder.rack_meshes` of its map)."""
        return mjcf_text(self.spec, rack_meshes(self.layout))

    def render(self, width: int, height: int) -> np.ndarray | None:
        if self.model is None:
            return None
        renderer = self._renderers.get((width, height))
        if renderer is None:
            renderer = self._renderers[(width, height)] = FrameRenderer(self.model, width, height)
        return renderer.render(self.data, self.camera)

    def close(self) -> None:
        for renderer in self._renderers.values():
            renderer.close()
        self._renderers.clear()
