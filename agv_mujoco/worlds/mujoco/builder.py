"""The warehouse builder: `Layout` -> `mujoco.MjSpec` -> `MjModel`, with the AGV of ``agv.xml`` at the start cell.

The AGV file is the base of every world (its options, defaults, sensors and actuators stay exactly as written there);
the builder grows its floor to the map, puts on the world body one box collider per merged run of shelf cells and
the four boundary walls, puts the rack meshes (visual only) on a static ``scenery`` body, and adds the goal marker,
lights and a top camera fitted to the map.  The world body holds the obstacles and nothing else (the floor has a
body of its own): the contact sensor ``touch`` counts exactly the AGV's contacts with them, and MuJoCo's broadphase
sorts world geoms one by one, so the AGV is tested only against the shelves near it (a static body with all of them
was one map-sized box that always overlapped the AGV: 61k against 76k steps/s on a 50x50 warehouse,
docs/explanation/physics.md); a static body none of whose geoms can collide, like ``scenery``, it skips altogether.
Building and compiling a 30x30 map takes tens of milliseconds, so a new map per episode is cheap.
"""

from __future__ import annotations

import math
from importlib import resources
from pathlib import Path

import mujoco
import numpy as np

from agv_mujoco.core.atomic import atomic_write, atomic_write_text
from agv_mujoco.maps.layout import Cell, Layout
from agv_mujoco.worlds.base import MIN_CELL_SIZE
from agv_mujoco.worlds.mujoco.mjcf_document import MeshArrays
from agv_mujoco.worlds.mujoco.sensing import BODY_ORDER
from agv_mujoco.worlds.mujoco.shelves import SHELF_HEIGHT, merge_cells, tiled_racks

WALL_THICKNESS = 0.2
WALL_HEIGHT = 0.5

# Geom groups: one convention for every world, so that every ray (the rangefinders, a LiDAR) sees the same physical
# geometry and never the purely visual one.
PHYSICAL_GROUP = 0
"""Physical and drawn: the floor, the walls, every part of an AGV that touches something."""
VISUAL_GROUP = 1
"""Drawn only, never hit by a ray and never in contact: the rack meshes, the AGV's deck."""
MARKER_GROUP = 2
"""Drawn only: task markers (the goal disc)."""
COLLIDER_GROUP = 3
"""Physical but not drawn: the shelf colliders (MuJoCo draws groups 0-2 by default), hidden behind the racks."""
VISUAL_GROUPS = (VISUAL_GROUP, MARKER_GROUP)
"""Geoms that are only pictures: sensors never see them."""
PHYSICAL_GROUPS = (PHYSICAL_GROUP, COLLIDER_GROUP)
"""Geoms a sensor may hit: the floor, walls and AGV parts and the shelf colliders."""
FLOOR_CONTACT = 1
"""Collision bit of what rolls on the floor: the floor, the tyres and casters (MuJoCo's default contype 1)."""
OBSTACLE_CONTACT = 2
"""Collision bit of what can touch an obstacle: the shelf colliders, the walls and the AGV's chassis, whose outline
holds the wheels and casters (agv.xml), so they need no tests against obstacles, nor the chassis against the floor."""
RAY_GEOMGROUP = np.array([g in PHYSICAL_GROUPS for g in range(mujoco.mjNGROUP)], dtype=np.uint8)
"""The `geomgroup` mask for `mujoco.mj_ray` / `mj_multiRay`: physical geometry only."""
AGV_CLEARANCE = 0.03
"""Metres kept between the turning AGV and a neighbouring shelf; sets the smallest cell size a world accepts."""
TOP_CAMERA_FOVY = 45.0
TOP_CAMERA_ASPECT = 4 / 3
"""The top camera frames the whole map for this width/height ratio (the 320x240 and 640x480 frames)."""

_MATERIALS = {
    "shelf_frame": (0.15, 0.3, 0.6, 1.0),
    "shelf_boards": (0.9, 0.45, 0.1, 1.0),
    "shelf_goods": (0.72, 0.55, 0.35, 1.0),
    "wall": (0.55, 0.56, 0.58, 1.0),
    "goal": (0.1, 0.8, 0.2, 0.6),
}


def agv_model_path() -> Path:
    """``agv.xml`` as shipped inside the package (``models/agv.xml`` in the source tree links to the same file)."""
    return Path(str(resources.files("agv_mujoco") / "assets" / "agv.xml"))


def cell_centre(layout: Layout, cell: Cell) -> tuple[float, float]:
    """World (x, y) of a cell's centre: x grows with the column, y upward against the row."""
    return layout.centre(cell)


def cell_at(layout: Layout, x: float, y: float) -> Cell:
    """The cell containing world point (x, y); may lie outside the map."""
    s = layout.cell_size
    return layout.rows - 1 - math.floor(y / s), math.floor(x / s)


def agv_radius(spec: mujoco.MjSpec) -> float:
    """Radius of the circle the AGV sweeps turning in place: the farthest point, in the floor plane, of any of its
    colliding geoms (chassis, wheels, casters) from its centre.  Each geom's bounding box is turned into the AGV's
    frame by the geom's own orientation: a wheel is an ellipsoid whose 0.02 m half width lies along its z axis,
    which its body turns sideways, so it reaches 0.17 m out, inside the chassis's 0.18 m."""
    model = spec.compile()
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    root = model.body("agv").id
    centre = data.xpos[root]
    radius = 0.0
    for geom in range(model.ngeom):
        body = model.geom_bodyid[geom]
        while body not in (0, root):
            body = model.body_parentid[body]
        if body != root or not (model.geom_contype[geom] or model.geom_conaffinity[geom]):
            continue
        rotation = data.geom_xmat[geom].reshape(3, 3)
        box_centre, half = model.geom_aabb[geom][:3], model.geom_aabb[geom][3:]
        x, y = data.geom_xpos[geom][:2] + (rotation @ box_centre)[:2] - centre[:2]
        extent = np.abs(rotation) @ half
        radius = max(radius, math.hypot(abs(x) + extent[0], abs(y) + extent[1]))
    return radius


def min_cell_size(spec: mujoco.MjSpec) -> float:
    """The smallest cell the AGV of `spec` turns in place in with `AGV_CLEARANCE` to the shelves around it (the
    shipped AGV's, rounded up to the centimetre, is `MIN_CELL_SIZE`)."""
    return 2 * (agv_radius(spec) + AGV_CLEARANCE)


def rangefinder_offsets(spec: mujoco.MjSpec) -> list[float]:
    """Distance of each rangefinder site from the chassis centre, body order front, left, back, right."""
    return [math.hypot(*spec.site(f"range_{side}").pos[:2]) for side in BODY_ORDER]


def check_cell_size(cell_size: float, rangefinder_range: float | None = None,
                    spec: mujoco.MjSpec | None = None) -> None:
    """Refuse (ValueError) a cell the AGV cannot turn in place in, or, given the rangefinders' range limit, one
    so large that a shelf in the next cell could not be told from one beyond it (sensing.py's threshold, the cell
    size less the sensor offset, must lie within range)."""
    spec = spec or mujoco.MjSpec.from_file(str(agv_model_path()))
    if cell_size < MIN_CELL_SIZE:
        raise ValueError(f"cell size {cell_size:g} m is too small for the AGV to turn in place; "
                         f"the MuJoCo world needs at least {MIN_CELL_SIZE:.2f} m")
    if rangefinder_range is not None:
        largest = rangefinder_range + min(rangefinder_offsets(spec))
        if cell_size >= largest:
            raise ValueError(f"cell size {cell_size:g} m is too large for the rangefinders' {rangefinder_range:g} m "
                             f"range (physics setting rangefinder_range): cells must be under {largest:.2f} m")


def build_spec(layout: Layout, timestep: float | None = None) -> mujoco.MjSpec:
    """The full warehouse for `layout` as an uncompiled spec, AGV at the start cell facing +x; `timestep` overrides
    agv.xml's."""
    spec = mujoco.MjSpec.from_file(str(agv_model_path()))
    check_cell_size(layout.cell_size, spec=spec)
    spec.modelname = f"warehouse_{layout.name or 'map'}_{layout.rows}x{layout.cols}"
    if timestep is not None:
        spec.option.timestep = timestep
    width, height = layout.cols * layout.cell_size, layout.rows * layout.cell_size
    for name, rgba in _MATERIALS.items():
        spec.add_material(name=name, rgba=rgba)

    floor = spec.geom("floor")
    floor.pos = [width / 2, height / 2, 0]
    floor.size = [width / 2 + 1.0, height / 2 + 1.0, 2.0]  # z: grid spacing of the drawn plane; fine grids cost
    # The checker texture holds 2x2 squares: one repeat per two cells makes one square per cell.
    spec.material("floor").texrepeat = [0.5 / layout.cell_size, 0.5 / layout.cell_size]

    # Pictures go on a static body of their own: MuJoCo's broadphase tests every world-body geom on its own, even one
    # that collides with nothing, but skips a body none of whose geoms can collide (docs/explanation/physics.md, Speed).
    scenery = spec.worldbody.add_body(name="scenery")
    _add_shelves(spec, spec.worldbody, scenery, layout)
    _add_walls(spec.worldbody, width, height)

    goal = spec.worldbody.add_body(name="goal", mocap=True, pos=[*cell_centre(layout, layout.goal), 0])
    goal.add_geom(name="goal_marker", type=mujoco.mjtGeom.mjGEOM_CYLINDER,
                  size=[0.35 * layout.cell_size, 0.002, 0], pos=[0, 0, 0.002], material="goal",
                  contype=0, conaffinity=0, group=MARKER_GROUP)

    spec.worldbody.add_light(name="fill", pos=[width / 2, height / 2, 6.0], dir=[0, 0, -1], cutoff=80,
                             type=mujoco.mjtLightType.mjLIGHT_SPOT, diffuse=[0.35, 0.35, 0.35], castshadow=0)
    half_fov = math.radians(TOP_CAMERA_FOVY / 2)
    z = 1.08 * max(height / 2, width / 2 / TOP_CAMERA_ASPECT) / math.tan(half_fov) + SHELF_HEIGHT
    spec.worldbody.add_camera(name="top", pos=[width / 2, height / 2, z], quat=[1, 0, 0, 0], fovy=TOP_CAMERA_FOVY)

    agv = spec.body("agv")
    agv.pos = [*cell_centre(layout, layout.start), agv.pos[2]]
    return spec


def _add_shelves(spec: mujoco.MjSpec, body: mujoco.MjsBody, scenery: mujoco.MjsBody, layout: Layout) -> None:
    """Shelf colliders on `body` (the world body), rack meshes on the static `scenery` body."""
    s = layout.cell_size
    for name, (verts, faces) in rack_meshes(layout).items():
        spec.add_mesh(name=name, uservert=verts.ravel().tolist(), userface=faces.ravel().tolist())
        scenery.add_geom(name=name, type=mujoco.mjtGeom.mjGEOM_MESH, meshname=name,
                         material=f"shelf_{name.removeprefix('racks_')}", contype=0, conaffinity=0, group=VISUAL_GROUP)
    for i, rect in enumerate(merge_cells(layout.obstacles)):
        x0, y1 = cell_centre(layout, (rect.row0, rect.col0))
        x1, y0 = cell_centre(layout, (rect.row1 - 1, rect.col1 - 1))
        body.add_geom(name=f"shelf_collider_{i}", type=mujoco.mjtGeom.mjGEOM_BOX,
                      pos=[(x0 + x1) / 2, (y0 + y1) / 2, SHELF_HEIGHT / 2],
                      size=[(rect.col1 - rect.col0) * s / 2, (rect.row1 - rect.row0) * s / 2, SHELF_HEIGHT / 2],
                      group=COLLIDER_GROUP, rgba=[0.8, 0.2, 0.2, 0.3], contype=OBSTACLE_CONTACT,
                      conaffinity=OBSTACLE_CONTACT)


def rack_meshes(layout: Layout) -> dict[str, MeshArrays]:
    """The rack meshes of `layout`'s spec by name (``racks_frame``, ``racks_boards``, ``racks_goods``), as the spec
    is given them: what `mjcf_document.mjcf_text` formats itself (none on a map without shelves)."""
    if not layout.obstacles.any():
        return {}
    return {f"racks_{part}": mesh for part, mesh in tiled_racks(layout.obstacles, layout.cell_size).items()}


def _add_walls(body: mujoco.MjsBody, width: float, height: float) -> None:
    """Four walls just outside the map, so the border reads as an obstacle to the rangefinders like a shelf does."""
    t, h = WALL_THICKNESS / 2, WALL_HEIGHT / 2
    for name, pos, size in (
        ("wall_south", [width / 2, -t, h], [width / 2 + 2 * t, t, h]),
        ("wall_north", [width / 2, height + t, h], [width / 2 + 2 * t, t, h]),
        ("wall_west", [-t, height / 2, h], [t, height / 2, h]),
        ("wall_east", [width + t, height / 2, h], [t, height / 2, h]),
    ):
        body.add_geom(name=name, type=mujoco.mjtGeom.mjGEOM_BOX, pos=pos, size=size, material="wall",
                      contype=OBSTACLE_CONTACT, conaffinity=OBSTACLE_CONTACT)


def export_mjcf(layout: Layout, out_path: str | Path) -> list[Path]:
    """Write the warehouse of `layout` as a standalone MJCF that `mujoco.MjModel.from_xml_path` loads, its rack
    meshes as STL files in a folder beside it (``<stem>_meshes/``). Returns every file written, the XML first."""
    import trimesh

    from agv_mujoco.worlds.mujoco.config import PhysicsConfig

    check_cell_size(layout.cell_size, PhysicsConfig().rangefinder_range)  # the bounds MujocoWorld will check
    out_path = Path(out_path)
    mesh_dir = out_path.parent / f"{out_path.stem}_meshes"
    spec = build_spec(layout)
    written = [out_path]
    for mesh in spec.meshes:
        if not mesh.uservert:
            continue
        file = mesh_dir / f"{mesh.name}.stl"
        stl = trimesh.Trimesh(vertices=list(zip(*[iter(mesh.uservert)] * 3, strict=True)),
                              faces=list(zip(*[iter(mesh.userface)] * 3, strict=True)), process=False)
        with atomic_write(file, "wb") as fh:
            fh.write(stl.export(file_type="stl"))
        mesh.file = f"{mesh_dir.name}/{file.name}"
        mesh.uservert, mesh.userface = [], []
        written.append(file)
    spec.meshdir = ""
    spec.modelfiledir = str(out_path.parent)  # resolve the mesh files as the written XML will
    spec.compile()
    atomic_write_text(out_path, spec.to_xml())
    return written
