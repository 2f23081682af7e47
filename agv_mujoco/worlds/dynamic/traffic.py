"""`Traffic`: one episode's people and forklifts, moved by their motion models on the AGV's clock.

- **Pedestrians** are agents of an ORCA crowd (optimal reciprocal collision avoidance, van den Berg et al. 2011, the
  model CrowdNav moves its humans with; `pyrvo`'s bindings of the RVO2 library), with the shelves and the map's
  walls as ORCA obstacles. Each walks at `DynamicConfig.speed` towards the next cell centre of its path to its next
  pick location (`routes`), braking so as not to overshoot a centre, stands there `dwell` seconds, and walks on to
  another drawn from the episode's generator. ORCA can wedge an agent against a shelf corner: one that has not moved
  for `STUCK_SECONDS` steps back to the centre of the cell it is in first. They avoid each other and the
  forklifts; with `reactive` they avoid the AGV too (it is one more agent, placed where the AGV is at every update),
  otherwise they do not see it.
- **Forklifts** shuttle along their lane (`routes.forklift_lane`) at `forklift_speed`, accelerating and braking at
  `FORKLIFT_ACCEL` and waiting `FORKLIFT_PAUSE` seconds at each end. They are kinematic and never yield: ORCA
  agents whose position and velocity are imposed, so the people step aside for them and they for nobody.

Time is counted in AGV steps (`tau`; one step = `DynamicConfig.step_seconds`, by default one nominal cell move of
the physical AGV), and the crowd updates `SUBSTEPS` times a step (0.24 s on 1 m cells, CrowdNav's 0.25 s). Poses
between updates are interpolated, so the grid world (which asks at whole steps and at the substeps of a move) and
the physical world (which asks at every control tick) see one trajectory. Without `reactive` that trajectory
depends on the seed alone: both worlds see the same people and forklifts in the same places.
"""

from __future__ import annotations

import math

import numpy as np

from agv_mujoco.maps.dynamic import DynamicConfig, step_duration
from agv_mujoco.maps.layout import Cell, Layout
from agv_mujoco.worlds.dynamic.geometry import AGV_RADIUS, FORKLIFT, PERSON, PERSON_RADIUS, half_extents
from agv_mujoco.worlds.dynamic.routes import forklift_lane, pick_cells, true_runs, walking_path

SUBSTEPS = 6
"""Crowd updates per AGV step."""
FORKLIFT_ACCEL = 1.0
"""Forklift acceleration and braking (m/s^2)."""
FORKLIFT_PAUSE = 2.0
"""Seconds a forklift stands at each end of its lane (loading, unloading)."""
STUCK_SECONDS = 1.0
"""A pedestrian slower than 5 cm/s this long while it wants to walk steps back to its cell's centre first."""
WAYPOINT_REACHED = 0.2
"""A pedestrian heads for the next cell centre of its path once this close (m) to the current one."""
ORCA = {"neighbour_dist": 4.0, "max_neighbours": 10, "time_horizon": 2.0, "time_horizon_obstacles": 1.0}
"""ORCA's parameters: whom an agent considers (m, count) and how far ahead it avoids other agents and obstacles (s)."""


class Traffic:
    """The moving obstacles of one episode on `layout`, drawn from `seed`, the AGV starting at `agv_start`.

    `kinds` (B,) says which body is a person (`geometry.PERSON`) or a forklift, `half` (B, 2) their half extents;
    `poses(tau, agv)` gives every body's (x, y) and yaw at AGV time `tau` (steps, float), `agv` being the AGV's
    (x, y) and velocity, read only by a reactive crowd.
    """

    def __init__(self, layout: Layout, config: DynamicConfig, seed: int, agv_start: Cell) -> None:
        import pyrvo

        self.layout, self.config = layout, config
        self.rng = np.random.default_rng(seed)
        self.step_seconds = config.step_seconds or step_duration(layout.cell_size)
        self.dt = self.step_seconds / SUBSTEPS
        self._picks = pick_cells(layout)
        lanes = [forklift_lane(layout, self.rng, agv_start) for _ in range(config.forklifts)]
        self._lanes = [lane for lane in lanes if lane is not None]
        self.kinds = np.array([PERSON] * config.people + [FORKLIFT] * len(self._lanes), dtype=np.int64)
        self.half = half_extents(self.kinds, layout.cell_size)
        self._sim = pyrvo.RVOSimulator(self.dt, ORCA["neighbour_dist"], ORCA["max_neighbours"],
                                       ORCA["time_horizon"], ORCA["time_horizon_obstacles"], PERSON_RADIUS,
                                       config.speed)
        _add_obstacles(self._sim, layout)
        self._people = [self._new_person(agv_start, i) for i in range(config.people)]
        self._forklifts = [self._new_forklift(lane, agv_start) for lane in self._lanes]
        self._agv = None
        if config.reactive:
            x, y = layout.centre(agv_start)
            self._agv = self._sim.add_agent((x, y))
            self._sim.set_agent_radius(self._agv, AGV_RADIUS)
        xy = np.array([p.position for p in self._people] + [f.position() for f in self._forklifts]).reshape(-1, 2)
        yaw = np.array([0.0] * len(self._people) + [f.yaw for f in self._forklifts])
        self._xy, self._yaw = [xy], [yaw]

    # -- set-up --------------------------------------------------------------------------------------------------
    def _new_person(self, agv_start: Cell, index: int) -> _Person:
        far = [c for c in self._picks if abs(c[0] - agv_start[0]) + abs(c[1] - agv_start[1]) >= 3] or self._picks
        cell = far[int(self.rng.integers(len(far)))]
        x, y = self.layout.centre(cell)
        agent = self._sim.add_agent((x, y))
        person = _Person(agent, cell, (x, y))
        person.dwell = float(self.rng.uniform(0, self.config.dwell))  # not all start walking at once
        return person

    def _new_forklift(self, lane: tuple[Cell, Cell], agv_start: Cell) -> _Forklift:
        a, b = (self.layout.centre(c) for c in lane)
        start = self.layout.centre(agv_start)
        if math.dist(a, start) < math.dist(b, start):  # start at the end away from the AGV
            a, b = b, a
        agent = self._sim.add_agent(a)
        half = half_extents(np.array([FORKLIFT]), self.layout.cell_size)[0]
        self._sim.set_agent_radius(agent, float(math.hypot(*half)))
        return _Forklift(agent, a, b)

    # -- time ----------------------------------------------------------------------------------------------------
    @property
    def bodies(self) -> int:
        return len(self.kinds)

    def poses(self, tau: float, agv: tuple[float, float, float, float] | None = None) -> tuple[np.ndarray, np.ndarray]:
        """((B, 2) positions, (B,) yaws) at AGV time `tau` (steps), simulating up to it; `agv` = (x, y, vx, vy)."""
        j = tau * SUBSTEPS
        upto = math.ceil(j - 1e-9)
        while len(self._xy) <= upto:
            self._advance(agv)
        i = min(int(math.floor(j + 1e-9)), upto)
        if i == upto:
            return self._xy[i], self._yaw[i]
        f = j - i
        xy = self._xy[i] + f * (self._xy[upto] - self._xy[i])
        yaw = self._yaw[i] + f * _wrap(self._yaw[upto] - self._yaw[i])
        return xy, yaw

    def _advance(self, agv: tuple[float, float, float, float] | None) -> None:
        sim, dt = self._sim, self.dt
        for person in self._people:
            sim.set_agent_pref_velocity(person.agent, self._person_velocity(person))
        for forklift in self._forklifts:
            forklift.advance(dt, self.config.forklift_speed)
            sim.set_agent_position(forklift.agent, forklift.position())
            sim.set_agent_velocity(forklift.agent, forklift.velocity())
            sim.set_agent_pref_velocity(forklift.agent, forklift.velocity())
        if self._agv is not None and agv is not None:
            sim.set_agent_position(self._agv, (agv[0], agv[1]))
            sim.set_agent_velocity(self._agv, (agv[2], agv[3]))
            sim.set_agent_pref_velocity(self._agv, (agv[2], agv[3]))
        sim.do_step()
        xy, yaw = [], []
        previous = self._yaw[-1]
        for i, person in enumerate(self._people):
            p = sim.get_agent_position(person.agent)
            v = sim.get_agent_velocity(person.agent)
            person.position = (p.x, p.y)
            xy.append(person.position)
            yaw.append(math.atan2(v.y, v.x) if math.hypot(v.x, v.y) > 0.05 else float(previous[i]))
        for forklift in self._forklifts:  # imposed: ORCA moved nothing of it
            xy.append(forklift.position())
            yaw.append(forklift.yaw)
        self._xy.append(np.array(xy, dtype=float).reshape(-1, 2))
        self._yaw.append(np.array(yaw, dtype=float))

    def _person_velocity(self, person: _Person) -> tuple[float, float]:
        if person.dwell > 0:
            person.dwell -= self.dt
            if person.dwell <= 0:
                self._next_pick(person)
            return 0.0, 0.0
        while person.path:
            tx, ty = person.path[0]
            dx, dy = tx - person.position[0], ty - person.position[1]
            d = math.hypot(dx, dy)
            last = len(person.path) == 1
            if d < (0.05 if last else WAYPOINT_REACHED):
                person.path.pop(0)
                continue
            v = self._sim.get_agent_velocity(person.agent)
            person.stuck = person.stuck + self.dt if math.hypot(v.x, v.y) < 0.05 else 0.0
            if person.stuck >= STUCK_SECONDS:
                person.stuck = 0.0
                here = _cell_at(self.layout, person.position)
                if self.layout.inside(here) and self.layout.is_free(here):
                    person.path.insert(0, self.layout.centre(here))
                    continue
            speed = min(self.config.speed, d / self.dt)  # arrive at each centre, never past it
            return speed * dx / d, speed * dy / d
        person.dwell = self.config.dwell
        return 0.0, 0.0

    def _next_pick(self, person: _Person) -> None:
        here = _cell_at(self.layout, person.position)
        if not (self.layout.inside(here) and self.layout.is_free(here)):
            here = person.cell
        goal = self._picks[int(self.rng.integers(len(self._picks)))]
        person.cell = goal
        person.path = [self.layout.centre(c) for c in walking_path(self.layout, here, goal)[1:]]


class _Person:
    def __init__(self, agent: int, cell: Cell, position: tuple[float, float]) -> None:
        self.agent, self.cell, self.position = agent, cell, position
        self.path: list[tuple[float, float]] = []
        self.dwell = 0.0
        self.stuck = 0.0


class _Forklift:
    """Back and forth between `a` and `b` on a trapezoidal speed profile, pausing at each end."""

    def __init__(self, agent: int, a: tuple[float, float], b: tuple[float, float]) -> None:
        self.agent = agent
        self.a, self.b = np.array(a, dtype=float), np.array(b, dtype=float)
        self.length = float(np.linalg.norm(self.b - self.a))
        self.s, self.v, self.direction, self.pause = 0.0, 0.0, 1.0, FORKLIFT_PAUSE / 2
        axis = self.b - self.a
        self.yaw = math.atan2(axis[1], axis[0])

    def position(self) -> tuple[float, float]:
        p = self.a + (self.b - self.a) * (self.s / self.length)
        return float(p[0]), float(p[1])

    def velocity(self) -> tuple[float, float]:
        u = (self.b - self.a) / self.length
        return float(u[0] * self.v * self.direction), float(u[1] * self.v * self.direction)

    def advance(self, dt: float, top: float) -> None:
        if self.pause > 0:
            self.pause -= dt
            return
        target = self.length if self.direction > 0 else 0.0
        left = abs(target - self.s)
        self.v = min(top, self.v + FORKLIFT_ACCEL * dt, math.sqrt(2 * FORKLIFT_ACCEL * left))
        step = min(self.v * dt, left)
        self.s += self.direction * step
        if step >= left - 1e-9:
            self.s, self.v, self.pause, self.direction = target, 0.0, FORKLIFT_PAUSE, -self.direction


def _add_obstacles(sim, layout: Layout) -> None:
    """The shelves (one rectangle per horizontal run of shelf cells) and the walls around the map, as ORCA
    obstacles (vertices counter-clockwise; the outer wall clockwise, so its inside is free)."""
    s, rows = layout.cell_size, layout.rows
    for r, line in enumerate(layout.obstacles):
        for c, end in true_runs(line):
            x0, x1, y0, y1 = c * s, (end + 1) * s, (rows - r - 1) * s, (rows - r) * s
            sim.add_obstacle([(x0, y0), (x1, y0), (x1, y1), (x0, y1)])
    w, h = layout.cols * s, rows * s
    sim.add_obstacle([(0.0, 0.0), (0.0, h), (w, h), (w, 0.0)])
    sim.process_obstacles()


def _cell_at(layout: Layout, xy: tuple[float, float]) -> Cell:
    s = layout.cell_size
    return layout.rows - 1 - math.floor(xy[1] / s), math.floor(xy[0] / s)


def _wrap(angle: np.ndarray) -> np.ndarray:
    return (angle + np.pi) % (2 * np.pi) - np.pi
