"""`MujocoFleet`: every AGV of a fleet a real body in one MuJoCo warehouse, each driven by its own wheel controller.

The warehouse is the single-AGV builder's (`build_spec`: floor, shelf colliders, walls, camera, lights) with its AGV
taken out and N copies of ``agv.xml``'s AGV attached under name prefixes ``agv0_``, ``agv1_``, ... (MjSpec attach
carries each copy's joints, actuators and sensors along).  Each copy gets its own colour, and a goal disc of the same
colour shows where it is heading.

AGVs move at the same time: each runs a motion primitive (`WheelController.turning` / `driving`, the same code the
single-AGV world runs) that yields one wheel command per control period; `tick` collects every AGV's command and then
lets the physics run one period for all of them.  Contacts are read from MuJoCo's contact list each tick and counted
when they begin: AGV-AGV and AGV-shelf (walls included); wheel-floor contacts are the AGV standing.

The physics issue's disturbances apply per AGV through its `PhysicsConfig`: `actuator_latency` in its controller's
command queue, and with `odometry` each AGV steers on, and reports the cell of, its own dead-reckoning estimate
(`odometry.dead_reckoning`: wheel encoders, the chassis gyro for heading, and with `floor_codes` the downward camera
reading the code at every cell centre; its own noise streams), corrected whenever a primitive ends (the AGV at rest
in a cell) by its rangefinders against the map (`map_ranging.MapRanging`; on by default here, because the fleet's
execution layer plans on the map and a mapped-warehouse AGV re-localises against it: ``map_ranging=false`` turns
it off; with ``rangefinder_noise`` the readings carry that noise).  `pose` is what an AGV believes (what the execution
layer acts on); `true_pose` is the simulator's truth (contacts, views).
"""

from __future__ import annotations

# MuJoCo picks its GL backend when first imported; the world package chooses headless EGL when MUJOCO_GL is unset,
# so it must be imported before mujoco itself (the video renders from this fleet's model).
from agv_mujoco.worlds.mujoco.builder import AGV_CLEARANCE, agv_model_path, agv_radius, build_spec, cell_at, cell_centre

# isort: split
import math
from collections.abc import Sequence

import mujoco
import numpy as np

from agv_mujoco.maps.dynamic import DynamicConfig
from agv_mujoco.maps.layout import Cell, Layout
from agv_mujoco.worlds.dynamic.events import ContactLedger, StepEvents
from agv_mujoco.worlds.dynamic.geometry import distances
from agv_mujoco.worlds.dynamic.traffic import Traffic
from agv_mujoco.worlds.mujoco.config import PhysicsConfig
from agv_mujoco.worlds.mujoco.controller import PhaseResult, Primitive, WheelController, wrap
from agv_mujoco.worlds.mujoco.disturbances import RangeNoise
from agv_mujoco.worlds.mujoco.floor_codes import add_to_spec as add_floor_codes
from agv_mujoco.worlds.mujoco.map_ranging import MapRanging, range_sites
from agv_mujoco.worlds.mujoco.movers import Movers, add_movers
from agv_mujoco.worlds.mujoco.odometry import commissioned_track, dead_reckoning
from agv_mujoco.worlds.mujoco.rangefinders import Rangefinders

AXIS_YAW = (math.pi / 2, -math.pi / 2, math.pi, 0.0)
"""World direction of each action (up, down, left, right) as a yaw angle."""

FLEET_COLOURS = (
    (0.90, 0.60, 0.10), (0.12, 0.47, 0.71), (0.17, 0.63, 0.17), (0.84, 0.15, 0.16), (0.58, 0.40, 0.74),
    (0.55, 0.34, 0.29), (0.89, 0.47, 0.76), (0.50, 0.50, 0.50), (0.74, 0.74, 0.13), (0.09, 0.75, 0.81),
)
"""One colour per AGV id (cycled past ten), shared by the scene, the video labels and the recording."""
SHELVES = 1 << 30
"""Owner id of the shelf and wall geoms in `MujocoFleet`'s contact accounting (above every AGV id)."""


def agv_prefix(agv: int) -> str:
    return f"agv{agv}_"


def agv_colour(agv: int) -> tuple[float, float, float]:
    return FLEET_COLOURS[agv % len(FLEET_COLOURS)]


def build_fleet_spec(layout: Layout, starts: Sequence[Cell], config: PhysicsConfig) -> mujoco.MjSpec:
    """The warehouse of `layout` with one AGV per start cell (facing +x), AGV i's elements prefixed ``agv{i}_``; the
    floor codes drawn when `config` asks for them, the sensors computed only when odometry reads the gyro."""
    spec = build_spec(layout, config.timestep)
    for element in (*spec.sensors, *spec.actuators, *spec.excludes):
        spec.delete(element)
    spec.delete(spec.body("agv"))
    spec.delete(spec.body("goal"))
    for i, cell in enumerate(starts):
        child = mujoco.MjSpec.from_file(str(agv_model_path()))
        # The deck is what the top camera sees: it carries the colour, the chassis a darker shade of it.
        for geom, shade in (("deck", 1.0), ("chassis", 0.6)):
            child.geom(geom).material = ""
            child.geom(geom).rgba = [*(shade * c for c in agv_colour(i)), 1.0]
        # The frame sits on the floor: the attached body keeps its own pos, which is already the ride height (a
        # frame at the ride height dropped every AGV from twice it, wheels spinning in the air at the first move).
        frame = spec.worldbody.add_frame(pos=[*cell_centre(layout, cell), 0.0])
        frame.attach_body(child.body("agv"), agv_prefix(i), "")
        marker = spec.worldbody.add_body(name=f"goal_{i}", mocap=True, pos=[*cell_centre(layout, cell), 0.0])
        marker.add_geom(name=f"goal_{i}_marker", type=mujoco.mjtGeom.mjGEOM_CYLINDER,
                        size=[0.3 * layout.cell_size, 0.002, 0], pos=[0, 0, 0.003 + 0.0005 * i],
                        rgba=[*agv_colour(i), 0.55], contype=0, conaffinity=0)
    spec.modelname = f"fleet_{len(starts)}_{spec.modelname}"
    if not config.dead_reckoning:  # then nothing reads a sensor: the execution layer uses the true poses
        spec.option.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_SENSOR)
    elif config.reads_floor_codes:
        add_floor_codes(spec, layout)
    return spec


class MujocoFleet:
    """N physical AGVs on `layout`, started at rest on `starts` facing +x.

    Args:
        layout: the map.
        starts: one start cell per AGV.
        configs: one `PhysicsConfig` for all AGVs, or one per AGV (e.g. a slower AGV: a lower `max_speed`).
        seed: seeds the AGVs' odometry sensors' noise (streams per AGV), used only where odometry is on.
        dynamic: people and forklifts among them (`worlds.mujoco.movers` bodies moved from a `Traffic` drawn from
            `seed`, their time the simulated time over one move's duration). In the fleet they push no AGV (the
            execution layer keeps every AGV on its cells): the rays see them, and `mover_contacts` counts their
            outlines touching an AGV's (`worlds.dynamic.events`, the grid's rule).
    """

    def __init__(self, layout: Layout, starts: Sequence[Cell], configs: PhysicsConfig | Sequence[PhysicsConfig],
                 seed: int = 0, dynamic: DynamicConfig | None = None):
        self.layout = layout
        self.n = len(starts)
        self.configs = [configs] * self.n if isinstance(configs, PhysicsConfig) else list(configs)
        if len(self.configs) != self.n:
            raise ValueError(f"{len(self.configs)} physics configs for {self.n} AGVs")
        ticks = {c.steps_per_tick for c in self.configs} | {c.timestep for c in self.configs}
        if len(ticks) != 2:
            raise ValueError("every AGV of a fleet needs the same timestep and control rate")
        sensing = {(c.localisation_mode, c.map_ranging_on(world_default=True)) for c in self.configs}
        if len(sensing) != 1:
            raise ValueError("every AGV of a fleet needs the same localisation")
        if self.configs[0].scan_matching:
            raise ValueError("localisation odometry+scan is a single-AGV mode; a fleet localises by truth, "
                             "floor_codes, odometry or odometry+map")
        self.spec = build_fleet_spec(layout, starts, self.configs[0])
        if dynamic is not None:
            add_movers(self.spec, layout, dynamic, [])
        self.model = self.spec.compile()
        self.data = mujoco.MjData(self.model)
        mujoco.mj_forward(self.model, self.data)
        self.controllers = [WheelController(self.model, self.data, cfg, prefix=agv_prefix(i))
                            for i, cfg in enumerate(self.configs)]
        self._attach_odometry(seed)
        self._ranging = self._attach_ranging(seed)
        self._steps_per_tick = self.configs[0].steps_per_tick
        self.release_distance = agv_radius(mujoco.MjSpec.from_file(str(agv_model_path()))) + AGV_CLEARANCE
        """How far (m) an AGV's centre must be past a cell's boundary for its body to be out of that cell."""
        self._primitives: list[Primitive | None] = [None] * self.n
        self.results: list[PhaseResult | None] = [None] * self.n
        """The result of each AGV's last finished primitive (None while one runs)."""
        self._goals: list[Cell | None] = [None] * self.n
        self._goal_mocap = [int(self.model.body_mocapid[self.model.body(f"goal_{i}").id]) for i in range(self.n)]
        self._owner = self._geom_owners()
        self._touching: set[tuple[int, int]] = set()
        self.agv_contacts = 0
        """AGV-AGV contacts begun so far (sampled once per control tick)."""
        self.shelf_contacts = 0
        """AGV-shelf and AGV-wall contacts begun so far."""
        self.contact_log: list[tuple[float, int, int]] = []
        """(sim time, AGV id, other AGV id or SHELVES) of every contact begun."""
        self.tick_hooks: list = []
        """Called after every control tick (the video renderer samples frames here)."""
        self.traffic: Traffic | None = None
        self.mover_contacts = 0
        """AGV-person and AGV-forklift contacts begun so far."""
        if dynamic is not None:
            self.traffic = Traffic(layout, dynamic, int(np.random.default_rng([seed, 29]).integers(2 ** 63)),
                                   starts[0])
            self.movers = Movers(self.model, self.data, dynamic, agv_prefix(0) + "agv")
            self._ledger = ContactLedger(self.n * self.traffic.bodies, dynamic.near_miss)
            self.mover_events = StepEvents()
            self._move_obstacles()

    def _attach_odometry(self, seed: int) -> None:
        """Give every AGV whose config asks for it its own dead-reckoning estimate, started at its true start pose;
        encoder heading (gyro off) uses the track commissioned once on AGV 0, as the single-AGV world does."""
        if not self.configs[0].dead_reckoning:
            return
        track = None
        if not self.configs[0].odometry_gyro:
            track = commissioned_track(self.model, lambda d: WheelController(self.model, d, self.configs[0],
                                                                             prefix=agv_prefix(0)),
                                       prefix=agv_prefix(0))
        streams = np.random.SeedSequence([seed, 15]).generate_state(self.n).tolist()
        for i, ctl in enumerate(self.controllers):
            ctl.estimate = dead_reckoning(self.model, self.data, self.layout, self.configs[i], ctl.wheel_radius,
                                          track or ctl.track, int(streams[i]), prefix=agv_prefix(i))
            ctl.estimate.reset(*ctl.pose())

    def _attach_ranging(self, seed: int) -> list[tuple[Rangefinders, MapRanging, RangeNoise | None]] | None:
        """Per AGV its rangefinders, the map ranging that reads them and their noise, when odometry is on and map
        ranging not turned off (module doc)."""
        config = self.configs[0]
        if not config.map_ranging_on(world_default=True):
            return None
        streams = np.random.SeedSequence([seed, 16]).generate_state(self.n).tolist()
        ranging = []
        for i, cfg in enumerate(self.configs):
            noise = (RangeNoise(cfg.rangefinder_noise, np.random.default_rng(int(streams[i])))
                     if cfg.rangefinder_noise > 0 else None)
            ranging.append((Rangefinders(self.model, self.data, cfg.rangefinder_range, agv_prefix(i)),
                            MapRanging(self.layout, range_sites(self.model, agv_prefix(i)), cfg.rangefinder_range,
                                       noise=cfg.rangefinder_noise),
                            noise))
        return ranging

    def _relocalise(self, agv: int) -> None:
        """Correct AGV `agv`'s estimate from its rangefinders against the map (it has just come to rest)."""
        rays, ranging, noise = self._ranging[agv]
        ranges = rays.read()
        ranging.correct(self.controllers[agv].estimate, ranges if noise is None else noise(ranges, self.time))

    def range_fixes(self) -> tuple[int, int]:
        """(axes corrected, readings rejected) by the AGVs' map ranging so far; (0, 0) without it."""
        if self._ranging is None:
            return 0, 0
        return (sum(ctl.estimate.range_fixes for ctl in self.controllers),
                sum(ranging.rejected for _, ranging, _ in self._ranging))

    def odometry_fixes(self) -> int:
        """Floor-code fixes the AGVs' estimates took so far (0 without floor codes)."""
        return sum(ctl.estimate.fix_count for ctl in self.controllers if ctl.estimate is not None)

    def odometry_errors(self) -> list[float]:
        """Per AGV: metres between where it believes it is and where it is (0 without odometry)."""
        return [math.dist(self.pose(i)[:2], self.true_pose(i)[:2]) for i in range(self.n)]

    def _geom_owners(self) -> np.ndarray:
        """Per geom: the AGV id that owns it, SHELVES for the static shelves and walls (every world-body geom but
        the floor), -1 for the rest (the floor, markers)."""
        m = self.model
        root_of_agv = {m.body(agv_prefix(i) + "agv").id: i for i in range(self.n)}
        floor = m.geom("floor").id
        owner = np.full(m.ngeom, -1, dtype=np.int64)
        for g in range(m.ngeom):
            body = int(m.geom_bodyid[g])
            if body == 0:
                owner[g] = -1 if g == floor else SHELVES
            else:
                owner[g] = root_of_agv.get(int(m.body_rootid[body]), -1)
        return owner

    @property
    def time(self) -> float:
        return float(self.data.time)

    def pose(self, agv: int) -> tuple[float, float, float]:
        """Where AGV `agv` believes it is: its odometry estimate when it has one, else the true pose."""
        return self.controllers[agv].believed_pose()

    def true_pose(self, agv: int) -> tuple[float, float, float]:
        """Where AGV `agv` really is (the simulator's chassis pose)."""
        return self.controllers[agv].pose()

    def cell(self, agv: int) -> Cell:
        x, y, _ = self.pose(agv)
        return cell_at(self.layout, x, y)

    def show_goal(self, agv: int, cell: Cell) -> None:
        """Move AGV `agv`'s goal disc to `cell` (what the video and the recording show it heading for)."""
        self._goals[agv] = cell
        self.data.mocap_pos[self._goal_mocap[agv], :2] = cell_centre(self.layout, cell)

    def goal_cell(self, agv: int) -> Cell | None:
        return self._goals[agv]

    def busy(self, agv: int) -> bool:
        return self._primitives[agv] is not None

    def start_move(self, agv: int, target: Cell) -> None:
        """Begin AGV `agv`'s move to `target`, a cell in a straight line from its own: turn to the travel axis if
        needed (or drive in reverse when that is the shorter way, as `PhysicsConfig.reverse` allows), then drive to
        its centre without stopping on the way."""
        self._start(agv, self._cell_move(agv, self._action(agv, target), target))

    def start_move_to_centre(self, agv: int) -> None:
        """Bring AGV `agv` back onto the centre of the cell it is in (after a drive that timed out or stopped off
        its line, e.g. an odometry correction that revealed a sideways offset): turn to face the centre (or its
        back to it, whichever turn is shorter), drive straight to it."""
        self._start(agv, self._to_centre(agv))

    def _to_centre(self, agv: int) -> Primitive:
        x, y, yaw = self.pose(agv)
        cx, cy = cell_centre(self.layout, self.cell(agv))
        ctl = self.controllers[agv]
        if math.hypot(cx - x, cy - y) < self.configs[agv].position_tolerance:
            return PhaseResult()
        axis = math.atan2(cy - y, cx - x)
        body = axis if abs(wrap(axis - yaw)) <= math.pi / 2 else wrap(axis + math.pi)
        turn = yield from ctl.turning(body)
        if turn.timeout:
            return turn
        drive = yield from ctl.driving(cx, cy, axis, body)
        return PhaseResult(turn.steps + drive.steps, drive.timeout)

    def start_turn(self, agv: int, target: Cell) -> bool:
        """Begin turning AGV `agv` in place to face its move to `target`, without leaving its cell (safe while the
        cell ahead is still taken); False, and nothing started, when it already faces that way."""
        turn = self._turn(agv, self._action(agv, target))
        if turn is None:
            return False
        self._start(agv, turn)
        return True

    def _start(self, agv: int, primitive: Primitive) -> None:
        if self.busy(agv):
            raise RuntimeError(f"AGV {agv} is still moving")
        self._primitives[agv] = primitive
        self.results[agv] = None

    def _action(self, agv: int, target: Cell) -> int:
        here = self.cell(agv)
        dr, dc = target[0] - here[0], target[1] - here[1]
        if (dr == 0) == (dc == 0):
            raise ValueError(f"AGV {agv} at {here} cannot drive straight to {target}")
        return (0 if dr < 0 else 1) if dr else (2 if dc < 0 else 3)

    def _body_yaw(self, agv: int, action: int) -> float:
        """The chassis heading for `action`: its travel axis, or the reverse of it when that is the shorter turn."""
        _, _, yaw = self.pose(agv)
        axis = AXIS_YAW[action]
        if self.configs[agv].reverse and abs(wrap(axis + math.pi - yaw)) < abs(wrap(axis - yaw)):
            return wrap(axis + math.pi)
        return axis

    def _turn(self, agv: int, action: int) -> Primitive | None:
        ctl, body_yaw = self.controllers[agv], self._body_yaw(agv, action)
        _, _, yaw = self.pose(agv)
        if abs(wrap(body_yaw - yaw)) < math.radians(self.configs[agv].heading_tolerance_deg):
            return None
        return ctl.turning(body_yaw)

    def _cell_move(self, agv: int, action: int, target: Cell) -> Primitive:
        turning = self._turn(agv, action)
        turn = PhaseResult() if turning is None else (yield from turning)
        if turn.timeout:
            return turn
        body_yaw = self._body_yaw(agv, action)
        drive = yield from self.controllers[agv].driving(*cell_centre(self.layout, target), AXIS_YAW[action],
                                                         body_yaw)
        return PhaseResult(turn.steps + drive.steps, drive.timeout)

    def tick(self) -> list[int]:
        """One control period for the whole fleet; returns the AGVs whose primitive ended in it."""
        finished = []
        for agv, primitive in enumerate(self._primitives):
            ctl = self.controllers[agv]
            if primitive is None:
                ctl.stop()
                continue
            try:
                ctl.command(*next(primitive))
            except StopIteration as done:
                ctl.stop()
                self.results[agv] = done.value
                self._primitives[agv] = None
                finished.append(agv)
        mujoco.mj_step(self.model, self.data, self._steps_per_tick)
        for ctl in self.controllers:
            if ctl.estimate is not None:
                ctl.estimate.update()
        if self._ranging is not None:
            for agv in finished:
                self._relocalise(agv)
        self._count_contacts()
        if self.traffic is not None:
            self._move_obstacles()
        for hook in self.tick_hooks:
            hook()
        return finished

    def _move_obstacles(self) -> None:
        """The people and forklifts where the traffic has them now, and their contacts with the AGVs."""
        traffic = self.traffic
        xy, yaw = traffic.poses(self.time / traffic.step_seconds)
        self.movers.place(xy, yaw)
        agvs = np.array([self.true_pose(i)[:2] for i in range(self.n)])
        gap = distances(agvs, traffic.kinds, xy, yaw, traffic.half).ravel()
        moving = np.repeat([p is not None for p in self._primitives], traffic.bodies)
        before = self.mover_events.agv_contacts + self.mover_events.obstacle_contacts
        self._ledger.observe(self.mover_events, gap, gap <= 0, moving)
        self.mover_contacts += self.mover_events.agv_contacts + self.mover_events.obstacle_contacts - before

    def _count_contacts(self) -> None:
        d = self.data
        a, b = self._owner[d.contact.geom1], self._owner[d.contact.geom2]
        real = (a != b) & (a >= 0) & (b >= 0)
        low, high = np.minimum(a[real], b[real]), np.maximum(a[real], b[real])
        touching = set(zip(low.tolist(), high.tolist(), strict=True))
        for pair in touching - self._touching:
            self.contact_log.append((self.time, *pair))
            if pair[1] == SHELVES:
                self.shelf_contacts += 1
            else:
                self.agv_contacts += 1
        self._touching = touching

