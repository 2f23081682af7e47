"""Disturbances beyond the paper, for robustness experiments (`agv transfer`, scripts/figures/transfer_sweep.py).

Each is a `PhysicsConfig` field that is off by default, so the nominal world is untouched:

- ``rangefinder_noise``: Gaussian noise (m) on every rangefinder hit.  One draw per physics instant: every read at
  the same simulated time (the env's observation, the move's own check, a recorder's telemetry) sees the same
  measurement, so logging a run does not change it.
- ``floor_friction``: the tyre-floor sliding friction.  MuJoCo takes the larger coefficient of the two geoms in
  contact, so both the floor and the tyres get it; the frictionless casters (priority 1) are unaffected.
- ``wheel_torque_limit``: the wheel servos' torque cap (N m), i.e. a weaker motor or a heavier load.
- ``payload_mass``: a load (kg) on the deck: a box of the deck's footprint, 0.1 m tall, that adds its mass and
  inertia to the chassis (no contacts, drawn as visual geometry, so no ray sees it).
- ``actuator_latency``: seconds a wheel command takes to reach the motors (the controller holds commands back that
  many control ticks, controller.py).
"""

from __future__ import annotations

import mujoco
import numpy as np

from agv_mujoco.worlds.mujoco.builder import VISUAL_GROUP
from agv_mujoco.worlds.mujoco.config import PhysicsConfig

TYRE_GEOMS = ("wheel_left", "wheel_right")
WHEEL_ACTUATORS = ("wheel_left", "wheel_right")


def apply_to_spec(spec: mujoco.MjSpec, config: PhysicsConfig) -> None:
    """Set the friction and torque disturbances on an uncompiled warehouse spec (a no-op when they are off)."""
    if config.floor_friction is not None:
        for name in ("floor", *TYRE_GEOMS):
            spec.geom(name).friction[0] = config.floor_friction
    if config.payload_mass > 0:
        deck = spec.geom("deck")
        height = 0.05
        spec.body("agv").add_geom(name="payload", type=mujoco.mjtGeom.mjGEOM_BOX, mass=config.payload_mass,
                                  size=[deck.size[0], deck.size[1], height],
                                  pos=[deck.pos[0], deck.pos[1], deck.pos[2] + deck.size[2] + height],
                                  contype=0, conaffinity=0, group=VISUAL_GROUP, rgba=[0.6, 0.45, 0.25, 1])
    if config.wheel_torque_limit is not None:
        for name in WHEEL_ACTUATORS:
            spec.actuator(name).forcerange = [-config.wheel_torque_limit, config.wheel_torque_limit]


class RangeNoise:
    """Adds N(0, std^2) to rangefinder hits (a miss, -1, stays a miss), one draw per simulated instant."""

    def __init__(self, std: float, rng: np.random.Generator) -> None:
        self.std = std
        self.rng = rng
        self._time: float | None = None
        self._offsets = np.zeros(0)

    def __call__(self, ranges: list[float], sim_time: float) -> list[float]:
        if sim_time != self._time:
            self._time = sim_time
            self._offsets = self.rng.normal(0.0, self.std, len(ranges))
        return [r if r < 0 else max(0.0, r + float(o)) for r, o in zip(ranges, self._offsets, strict=True)]
