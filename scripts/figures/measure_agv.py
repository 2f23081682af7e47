"""What each part of the AGV model does, measured against the variant without it, in one run: tyre shape and
contact dimension, compliant against rigid casters.  For every variant: the yaw rate the AGV reaches turning in place
against the rate its wheel speeds imply (1.00 = no scrub), the share of the weight on the drive wheels at rest, the
tyre contacts and the bare step rate.

    python scripts/figures/measure_agv.py
"""

from __future__ import annotations

import time

import numpy as np

from agv_mujoco.cli import run_script
from agv_mujoco.cli.common import OneLineParser
from agv_mujoco.maps.layout import Layout
from agv_mujoco.worlds.mujoco import MujocoWorld
from agv_mujoco.worlds.mujoco import world as world_module

# isort: split
import mujoco  # after agv_mujoco.worlds.mujoco, which picks the headless GL backend

OPEN = Layout.from_text("....\n.S..\n...G\n")
VARIANTS = {
    "as shipped: ellipsoid tyres, condim 4, compliant casters": {},
    "ellipsoid tyres, condim 6 (rolling friction too), compliant casters": {"condim": 6},
    "ellipsoid tyres, condim 3, compliant casters": {"condim": 3},
    "cylinder tyres, condim 3, compliant casters": {"tyre": "cylinder", "condim": 3},
    "cylinder tyres, condim 4, compliant casters": {"tyre": "cylinder"},
    "ellipsoid tyres, condim 4, rigid casters": {"rigid_casters": True},
    "cylinder tyres, condim 3, rigid casters (the old tyres and casters)": {"tyre": "cylinder", "condim": 3,
                                                                           "rigid_casters": True},
}


def variant_spec(base, tyre: str = "ellipsoid", condim: int = 4, rigid_casters: bool = False):
    """A build_spec that edits the shipped AGV into the variant."""

    def build(layout, timestep=None):
        spec = base(layout, timestep)
        for name in ("wheel_left", "wheel_right"):
            geom = spec.geom(name)
            geom.condim = condim
            if tyre == "cylinder":
                geom.type, geom.size = mujoco.mjtGeom.mjGEOM_CYLINDER, [0.075, 0.02, 0]
        if rigid_casters:
            for name in ("caster_front", "caster_back"):
                spec.geom(name).solref = [0.02, 1.0]  # MuJoCo's default contact stiffness
        return spec

    return build


def measure(options: dict) -> dict:
    base = world_module.build_spec
    world_module.build_spec = variant_spec(base, **options)
    try:
        world = MujocoWorld()
        world.reset(OPEN, OPEN.start, np.random.default_rng(0))
    finally:
        world_module.build_spec = base
    m, d, ctl = world.model, world.data, world.controller
    mujoco.mj_step(m, d, 400)
    force, wheels, total, tyre_contacts = np.zeros(6), 0.0, 0.0, 0
    for i in range(d.ncon):
        mujoco.mj_contactForce(m, d, i, force)
        names = [m.geom(g).name for g in d.contact[i].geom]
        total += force[0]
        if any(n.startswith("wheel") for n in names):
            wheels += force[0]
            tyre_contacts += 1
    fidelity = []
    for rate in (1.0, 3.0):
        world.place(OPEN.start, 0.0)
        for _ in range(50):
            ctl.tick(0.0, rate)
        left = d.qvel[m.joint("wheel_left").dofadr[0]]
        right = d.qvel[m.joint("wheel_right").dofadr[0]]
        fidelity.append(d.qvel[5] / (ctl.wheel_radius * (right - left) / ctl.track))
    rates = []
    for _ in range(3):  # best of 3: a shared machine's load only ever slows a sample down
        t = time.process_time()
        mujoco.mj_step(m, d, 10000)
        rates.append(10000 / (time.process_time() - t))
    return {"fidelity": fidelity, "wheel_share": wheels / total, "tyre_contacts": tyre_contacts, "steps": max(rates)}


def main() -> int:
    OneLineParser(prog="measure_agv.py", description=__doc__.split("\n\n")[0]).parse_args()
    print("| AGV variant | turn in place: yaw rate / wheel-implied at 1 and 3 rad/s | weight on drive wheels | "
          "tyre contacts | mj_step, turning (steps/s) |")
    print("| --- | --- | --- | --- | --- |")
    for name, options in VARIANTS.items():
        r = measure(options)
        print(f"| {name} | {r['fidelity'][0]:.3f} / {r['fidelity'][1]:.3f} | {100 * r['wheel_share']:.0f} % | "
              f"{r['tyre_contacts']} | {r['steps']:,.0f} |", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(run_script(main))
