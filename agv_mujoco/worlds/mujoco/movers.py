"""`DynamicMujocoWorld`: the physical warehouse with people and forklifts, bodies moved kinematically (mocap).

Each person is a mocap body with a cylinder collider of the footprint radius (`dynamic.geometry`) from the floor
to 1.7 m and a head; each forklift a box collider of the footprint rectangle, 1.2 m high, with a mast and an overhead
guard drawn on top. Colliders are in the physical geom group, so the rangefinders and the LiDAR see them like
shelves; their collision bit (`MOVER_CONTACT`) meets only the AGV's chassis (whose affinity gains that bit), so a
person or forklift pushes the AGV but passes through shelves and each other (their motion model keeps them apart).

Their poses come from the episode's `Traffic` at every control tick: during move k the obstacles' time runs from
step k to k + 1 as the move's time runs to one step (`Traffic.step_seconds`), holding at k + 1 if the move takes
longer (a turn), and a refused move or a `WAIT` holds the AGV still for one step while they move. Contacts are
read from MuJoCo's contact list at each tick and counted by the same `events.ContactLedger` rule as the grid.
"""

from __future__ import annotations

import math
from typing import Any

import mujoco
import numpy as np

from agv_mujoco.maps.dynamic import DynamicConfig
from agv_mujoco.maps.layout import WAIT, Cell, Layout
from agv_mujoco.worlds.base import MoveResult
from agv_mujoco.worlds.dynamic.events import ContactLedger, StepEvents
from agv_mujoco.worlds.dynamic.geometry import FORKLIFT, PERSON, distances, half_extents
from agv_mujoco.worlds.dynamic.traffic import Traffic
from agv_mujoco.worlds.mujoco.builder import PHYSICAL_GROUP, VISUAL_GROUP
from agv_mujoco.worlds.mujoco.controller import PhaseResult
from agv_mujoco.worlds.mujoco.world import MujocoWorld

MOVER_CONTACT = 4
"""Collision bit of the people and forklifts; the AGV chassis's affinity includes it when they are on."""
PERSON_HEIGHT = 1.7
FORKLIFT_HEIGHT = 1.2
PARKED = (-100.0, -100.0)
"""Where a body with no route in this episode waits (a forklift on a map without a lane), far outside the walls."""
COLOURS = {"person": (0.85, 0.12, 0.65, 1.0), "head": (0.85, 0.68, 0.55, 1.0), "forklift": (0.9, 0.1, 0.08, 1.0),
           "mast": (0.12, 0.12, 0.14, 1.0)}
"""People in magenta with a head, forklifts red with a black mast and overhead guard: apart from the orange and
blue racks, the grey AGV and the green goal at a glance."""


def mover_names(config: DynamicConfig) -> list[str]:
    """The body names, people first: ``person_0``, ..., ``forklift_0``, ..."""
    return [f"person_{i}" for i in range(config.people)] + [f"forklift_{i}" for i in range(config.forklifts)]


def add_movers(spec: mujoco.MjSpec, layout: Layout, config: DynamicConfig, chassis: list[str]) -> None:
    """The people's and forklifts' mocap bodies (parked), and `MOVER_CONTACT` in the affinity of the `chassis`
    geoms that must touch them (none: the bodies are seen by rays and drawn, but push nothing)."""
    for name, rgba in COLOURS.items():
        spec.add_material(name=f"mover_{name}", rgba=rgba)
    kinds = np.array([PERSON] * config.people + [FORKLIFT] * config.forklifts)
    bit = MOVER_CONTACT if chassis else 0
    half = half_extents(kinds, layout.cell_size)
    for name, kind, (hl, hw) in zip(mover_names(config), kinds, half, strict=True):
        body = spec.worldbody.add_body(name=name, mocap=True, pos=[*PARKED, 0.0])
        if kind == PERSON:
            body.add_geom(name=f"{name}_body", type=mujoco.mjtGeom.mjGEOM_CYLINDER, size=[hl, PERSON_HEIGHT / 2, 0],
                          pos=[0, 0, PERSON_HEIGHT / 2], material="mover_person", contype=bit,
                          conaffinity=0, group=PHYSICAL_GROUP)
            body.add_geom(name=f"{name}_head", type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[0.12, 0, 0],
                          pos=[0, 0, PERSON_HEIGHT + 0.1], material="mover_head", contype=0, conaffinity=0,
                          group=VISUAL_GROUP)
        else:
            body.add_geom(name=f"{name}_body", type=mujoco.mjtGeom.mjGEOM_BOX, size=[hl, hw, FORKLIFT_HEIGHT / 2],
                          pos=[0, 0, FORKLIFT_HEIGHT / 2 + 0.02], material="mover_forklift", contype=bit,
                          conaffinity=0, group=PHYSICAL_GROUP)
            body.add_geom(name=f"{name}_mast", type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.05, hw, 0.6],
                          pos=[hl * 0.4, 0, FORKLIFT_HEIGHT + 0.6], material="mover_mast", contype=0, conaffinity=0,
                          group=VISUAL_GROUP)
            body.add_geom(name=f"{name}_guard", type=mujoco.mjtGeom.mjGEOM_BOX, size=[hl * 0.35, hw, 0.03],
                          pos=[-hl * 0.2, 0, FORKLIFT_HEIGHT + 0.9], material="mover_mast", contype=0,
                          conaffinity=0, group=VISUAL_GROUP)
    for name in chassis:
        geom = spec.geom(name)
        geom.conaffinity = int(geom.conaffinity) | MOVER_CONTACT


class Movers:
    """The mocap bodies of one compiled model and the contacts they make with one AGV (its `agv_body` subtree)."""

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData, config: DynamicConfig, agv_body: str) -> None:
        self.model, self.data = model, data
        names = mover_names(config)
        self.mocap = np.array([int(model.body_mocapid[model.body(name).id]) for name in names], dtype=np.int64)
        self.geom_mover = np.full(model.ngeom, -1, dtype=np.int64)
        for i, name in enumerate(names):
            self.geom_mover[model.geom(f"{name}_body").id] = i
        root = model.body(agv_body).id
        self.agv_geom = np.array([model.body_rootid[b] == root for b in model.geom_bodyid], dtype=bool)
        self.count = len(names)

    def place(self, xy: np.ndarray, yaw: np.ndarray) -> None:
        """Bodies 0..len(xy)-1 at these poses; the others stay parked."""
        n = len(xy)
        pos = np.zeros((self.count, 3))
        pos[:, :2] = PARKED
        pos[:n, :2] = xy
        quat = np.zeros((self.count, 4))
        quat[:, 0] = 1.0
        quat[:n, 0], quat[:n, 3] = np.cos(yaw / 2), np.sin(yaw / 2)
        self.data.mocap_pos[self.mocap] = pos
        self.data.mocap_quat[self.mocap] = quat

    def touching(self) -> np.ndarray:
        """(count,) whether each body is in contact with the AGV now."""
        out = np.zeros(self.count, dtype=bool)
        n = self.data.ncon
        if n:
            geoms = self.data.contact.geom[:n]
            mover = self.geom_mover[geoms]
            agv = self.agv_geom[geoms]
            hit = np.concatenate([mover[:, 0][agv[:, 1] & (mover[:, 0] >= 0)],
                                  mover[:, 1][agv[:, 0] & (mover[:, 1] >= 0)]])
            out[hit] = True
        return out


class DynamicMujocoWorld(MujocoWorld):
    """A `MujocoWorld` whose aisles hold the moving obstacles of `dynamic`, drawn anew at every reset from the reset
    generator's first draw (as `DynamicGridWorld` draws it, so the two worlds move the same people)."""

    def __init__(self, dynamic: DynamicConfig, config: Any = None, camera: str = "chase", **options: Any) -> None:
        super().__init__(config, camera, **options)
        self.dynamic = dynamic
        self.traffic: Traffic | None = None
        self.steps = 0
        self._move_start: float | None = None
        self._events = StepEvents()
        self._moving = False

    def _extend_spec(self, spec: mujoco.MjSpec, layout: Layout) -> None:
        add_movers(spec, layout, self.dynamic, ["chassis"])

    def _build(self, layout: Layout) -> None:
        super()._build(layout)
        self.movers = Movers(self.model, self.data, self.dynamic, "agv")
        self.controller.tick_hooks.append(self._on_tick)

    def reset(self, layout: Layout, start: Cell, rng: np.random.Generator) -> None:
        seed = int(rng.integers(2 ** 63))
        super().reset(layout, start, rng)
        self.traffic = Traffic(layout, self.dynamic, seed, start)
        self.ledger = ContactLedger(self.traffic.bodies, self.dynamic.near_miss)
        self.steps = 0
        self._move_start = None
        self._show(0.0)

    def poses(self) -> tuple[np.ndarray, np.ndarray]:
        """Every body's (x, y) and yaw now (for recorders and drawings)."""
        return self.traffic.poses(self.steps)

    def _agv_state(self) -> tuple[float, float, float, float]:
        x, y, _ = self.controller.pose()
        adr = self.model.joint("agv_root").dofadr[0]
        return x, y, float(self.data.qvel[adr]), float(self.data.qvel[adr + 1])

    def _show(self, tau: float) -> tuple[np.ndarray, np.ndarray]:
        """Put the bodies where the traffic is at `tau`, in a forward pass, so sensors read them at once."""
        xy, yaw = self.traffic.poses(tau, self._agv_state())
        self.movers.place(xy, yaw)
        mujoco.mj_forward(self.model, self.data)
        self._ranges_time = None  # the same instant, other geometry: cast the rangefinders again
        return xy, yaw

    def _on_tick(self) -> None:
        if self._move_start is None:
            return
        elapsed = float(self.data.time) - self._move_start
        tau = self.steps + min(1.0, elapsed / self.traffic.step_seconds)
        agv = self._agv_state()
        xy, yaw = self.traffic.poses(tau, agv)
        self.movers.place(xy, yaw)  # they act from the next physics step on
        gap = distances(agv[:2], self.traffic.kinds, xy, yaw, self.traffic.half)
        self.ledger.observe(self._events, gap, self.movers.touching()[: self.traffic.bodies], self._moving)

    def move(self, action: int) -> MoveResult:
        self._events = StepEvents()
        here_xy = self.controller.pose()[:2]
        self._move_start = start = float(self.data.time)
        touches = self.controller.touches
        if action == WAIT:
            self._moving = False
            result = None
        else:
            self._moving = self.sense()[action] != -1
            result = super().move(action)
        ticks = math.ceil(self.traffic.step_seconds / (self.config.steps_per_tick * self.model.opt.timestep) - 1e-9)
        while float(self.data.time) - self._move_start < self.traffic.step_seconds - 1e-9 and ticks > 0:
            self.controller.tick(0.0, 0.0)  # stand (or stay at the new cell) while the step's time runs out
            ticks -= 1
        self._move_start = None
        if result is None:  # a wait: the physical figures of standing one step
            cell = self.cell
            result = MoveResult(cell, False, {**self._details(cell, start, touches, PhaseResult()), "waited": True})
        self.steps += 1
        xy, yaw = self._show(self.steps)
        x, y, _ = self.controller.pose()
        self._events.driven = math.hypot(x - here_xy[0], y - here_xy[1])
        self.ledger.observe(self._events, distances((x, y), self.traffic.kinds, xy, yaw, self.traffic.half),
                            self.movers.touching()[: self.traffic.bodies], self._moving)
        return MoveResult(result.cell, result.blocked, {**result.details, "dynamic": self._events})
