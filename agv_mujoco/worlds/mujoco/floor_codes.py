"""Floor codes: a 2-D code at every free cell centre and the downward camera that reads them (Kiva-style AGVs).

Warehouse AGVs that drive on a grid do not trust dead reckoning for long: a code printed on the floor at each cell
centre (a data matrix that encodes its cell and is aligned with the grid) is read by a camera under the chassis,
which measures the code's offset and rotation in its image, so the AGV knows its pose to millimetres each time it
passes over one. Here:

- the codes are in the physical world: square decals ``floor_code_size`` wide at every free cell centre, drawn as
  one visual mesh on the static ``scenery`` body (geom group 1, so no ray and no contact sees them; `add_to_spec`);
- the camera is the ``floor_camera`` site under the chassis centre (agv.xml), looking down. It reads a code when its
  centre is within ``floor_code_range`` of the code's centre (its field of view less the code), at every control
  tick (a global-shutter camera at 50 Hz: at 1.2 m/s the AGV moves 2.4 cm between frames, so it gets a few frames
  while crossing a 4 cm window);
- a reading is the camera's true offset from the code in its own frame plus N(0, ``floor_code_noise``^2) per axis,
  and its true heading relative to the code plus N(0, ``floor_code_heading_noise_deg``^2); the AGV turns it into a
  pose with the code's known place on the map. The code names its cell, so there is nothing to associate.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
import trimesh

from agv_mujoco.maps.layout import Layout
from agv_mujoco.worlds.mujoco.builder import VISUAL_GROUP, cell_at, cell_centre
from agv_mujoco.worlds.mujoco.config import PhysicsConfig

CODE_SIZE = 0.06
"""Side (m) of a printed code."""


def add_to_spec(spec: mujoco.MjSpec, layout: Layout) -> None:
    """Draw a code at every free cell centre of `layout`: one flat visual mesh on the world body."""
    rows, cols = np.nonzero(~layout.obstacles)
    if len(rows) == 0:
        return
    tile = trimesh.creation.box(extents=(CODE_SIZE, CODE_SIZE, 0.001))
    verts, faces = np.asarray(tile.vertices), np.asarray(tile.faces)
    centres = np.array([(*cell_centre(layout, (int(r), int(c))), 0.0006) for r, c in zip(rows, cols, strict=True)])
    spec.add_mesh(name="floor_codes", uservert=(verts[None] + centres[:, None]).reshape(-1).tolist(),
                  userface=(faces[None] + (np.arange(len(rows)) * len(verts))[:, None, None]).reshape(-1).tolist())
    spec.add_material(name="floor_code", rgba=[0.05, 0.05, 0.05, 1])
    spec.body("scenery").add_geom(name="floor_codes", type=mujoco.mjtGeom.mjGEOM_MESH, meshname="floor_codes",
                            material="floor_code", contype=0, conaffinity=0, group=VISUAL_GROUP)


class FloorCodeReader:
    """The downward camera of one AGV: `read` returns the pose measured from the code under it, or None."""

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData, layout: Layout, config: PhysicsConfig,
                 rng: np.random.Generator, prefix: str = "") -> None:
        self.data, self.layout, self.rng = data, layout, rng
        self._site = model.site(f"{prefix}floor_camera").id
        self._range = config.floor_code_range
        self._noise, self._heading_noise = config.floor_code_noise, math.radians(config.floor_code_heading_noise_deg)

    def read(self) -> tuple[float, float, float] | None:
        x, y = (float(v) for v in self.data.site_xpos[self._site][:2])
        cell = cell_at(self.layout, x, y)
        if not self.layout.is_free(cell):
            return None
        cx, cy = cell_centre(self.layout, cell)
        if math.hypot(x - cx, y - cy) > self._range:
            return None
        frame = self.data.site_xmat[self._site].reshape(3, 3)
        yaw = math.atan2(frame[1, 0], frame[0, 0])  # the camera's x axis is the chassis front
        # What the camera measures: the code's heading and its offset from the code, in the camera's own frame.
        c, s = math.cos(yaw), math.sin(yaw)
        ox, oy = c * (x - cx) + s * (y - cy), -s * (x - cx) + c * (y - cy)
        ox, oy = (v + self._noise * float(e) for v, e in zip((ox, oy), self.rng.standard_normal(2), strict=True))
        yaw_measured = math.remainder(yaw + self._heading_noise * float(self.rng.standard_normal()), 2 * math.pi)
        # The AGV's pose from the code's known place on the map and that measurement.
        c, s = math.cos(yaw_measured), math.sin(yaw_measured)
        return cx + c * ox - s * oy, cy + s * ox + c * oy, yaw_measured
