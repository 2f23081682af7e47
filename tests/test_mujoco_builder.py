"""The warehouse builder: colliders cover exactly the shelf cells, the AGV file loads alone, the export reloads."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from strategies import layouts

from agv_mujoco.maps.generators import random_layout
from agv_mujoco.maps.layout import Layout
from agv_mujoco.worlds.mujoco.builder import (
    agv_model_path,
    build_spec,
    cell_at,
    cell_centre,
    export_mjcf,
)
from agv_mujoco.worlds.mujoco.shelves import merge_cells, tiled_racks

# isort: split
import mujoco  # after agv_mujoco.worlds.mujoco, which picks the headless GL backend

pytestmark = pytest.mark.mujoco


@given(st.lists(st.lists(st.booleans(), min_size=1, max_size=9), min_size=1, max_size=9).filter(
    lambda rows: len({len(r) for r in rows}) == 1))
def test_merged_rectangles_cover_exactly_the_true_cells_once(rows):
    grid = np.array(rows, dtype=bool)
    covered = np.zeros(grid.shape, dtype=int)
    for rect in merge_cells(grid):
        covered[rect.row0:rect.row1, rect.col0:rect.col1] += 1
    assert (covered == grid).all()


def _collider_cells(model: mujoco.MjModel, layout: Layout) -> np.ndarray:
    """Which cells the compiled shelf boxes cover, read back from the model's geoms."""
    covered = np.zeros(layout.shape, dtype=int)
    s = layout.cell_size
    for g in range(model.ngeom):
        if not (model.geom(g).name or "").startswith("shelf_collider"):
            continue
        (x, y, _), (hx, hy, _) = model.geom_pos[g], model.geom_size[g]
        c0, c1 = round((x - hx) / s), round((x + hx) / s)
        r0, r1 = layout.rows - round((y + hy) / s), layout.rows - round((y - hy) / s)
        covered[r0:r1, c0:c1] += 1
    return covered


@settings(max_examples=15, deadline=None)
@given(layouts(min_side=2, max_side=10), st.sampled_from([1.0, 1.5]))
def test_shelf_colliders_cover_every_obstacle_cell_and_no_free_cell(layout, cell_size):
    layout = Layout(layout.obstacles, layout.start, layout.goal, cell_size)
    model = build_spec(layout).compile()
    assert (_collider_cells(model, layout) == layout.obstacles).all()
    # The world body holds the obstacles and nothing else that collides: the touch sensor counts contacts with it.
    obstacles = [model.geom(g).name for g in range(model.ngeom) if model.geom_bodyid[g] == 0 and model.geom_contype[g]]
    assert all(model.geom(name).type == mujoco.mjtGeom.mjGEOM_BOX for name in obstacles)
    assert {n for n in obstacles if not n.startswith("shelf_collider_")} == {"wall_north", "wall_south", "wall_east",
                                                                           "wall_west"}


def test_racks_are_visual_meshes_with_one_rack_per_shelf_cell():
    layout = random_layout(8, 8, 0.3, seed=3)
    model = build_spec(layout).compile()
    for part in ("frame", "boards", "goods"):
        g = model.geom(f"racks_{part}")
        assert g.type == mujoco.mjtGeom.mjGEOM_MESH and g.contype == 0 and g.conaffinity == 0
    verts, _ = tiled_racks(layout.obstacles, layout.cell_size)["frame"]
    centres = {cell_at(layout, x, y) for x, y in verts[:, :2]}
    assert centres == {tuple(map(int, c)) for c in np.argwhere(layout.obstacles)}


def test_agv_file_loads_on_its_own_and_has_its_parts():
    model = mujoco.MjModel.from_xml_path(str(agv_model_path()))
    assert model.nu == 2 and {model.actuator(i).name for i in range(2)} == {"wheel_left", "wheel_right"}
    assert model.joint("wheel_left").type == mujoco.mjtJoint.mjJNT_HINGE
    assert [model.sensor(i).name for i in range(model.nsensor)] == ["touch", "wheel_left_vel", "wheel_right_vel",
                                                                   "imu_gyro"]
    assert {"range_front", "range_left", "range_back", "range_right"} <= {model.site(i).name
                                                                          for i in range(model.nsite)}
    for caster in ("caster_front", "caster_back"):
        assert model.geom(caster).condim == 1
    assert 30 < model.body_subtreemass[model.body("agv").id] < 60


def test_world_places_agv_on_the_start_cell_and_goal_marker_on_the_goal():
    layout = random_layout(6, 9, 0.2, seed=5)
    model = build_spec(layout).compile()
    assert cell_at(layout, *model.body("agv").pos[:2]) == layout.start
    assert cell_at(layout, *model.body("goal").pos[:2]) == layout.goal
    assert np.allclose(model.body("goal").pos[:2], cell_centre(layout, layout.goal))
    assert {model.camera(i).name for i in range(model.ncam)} == {"chase", "top"}


def test_cells_too_small_for_the_agv_to_turn_are_refused():
    layout = random_layout(4, 4, 0.0, seed=0, cell_size=0.5)
    with pytest.raises(ValueError, match="too small"):
        build_spec(layout)


def _names(model: mujoco.MjModel) -> tuple[list[str], list[str]]:
    return [model.body(i).name for i in range(model.nbody)], [model.geom(i).name for i in range(model.ngeom)]


def test_exported_mjcf_reloads_with_the_same_bodies_and_geoms(tmp_path):
    layout = random_layout(7, 6, 0.3, seed=11)
    written = export_mjcf(layout, tmp_path / "world.xml")
    assert written[0] == tmp_path / "world.xml" and all(p.exists() for p in written)
    reloaded = mujoco.MjModel.from_xml_path(str(written[0]))
    built = build_spec(layout).compile()
    assert _names(reloaded) == _names(built)
    assert np.allclose(reloaded.geom_pos, built.geom_pos) and np.allclose(reloaded.geom_size, built.geom_size)
    assert reloaded.nmeshvert == built.nmeshvert


def test_map_mjcf_command_writes_a_loadable_world(tmp_path, capsys):
    from agv_mujoco.cli import main

    out = tmp_path / "out" / "world.xml"
    assert main(["map", "mjcf", "paper-10", "--out", str(out)]) == 0
    assert "3 mesh files" in capsys.readouterr().out
    assert mujoco.MjModel.from_xml_path(str(out)).geom("wall_north").bodyid == 0
    assert main(["map", "mjcf", "no-such-map", "--out", str(out)]) == 2


@pytest.mark.parametrize("name", ["paper-10", "paper-10@1.37", "warehouse:9x13"])
def test_the_mjcf_text_of_a_world_is_mujocos_own_document_and_recompiles_to_it(name):
    """The attachment a recorder writes: the racks' numbers formatted from the arrays the spec was built from, the
    rest by MuJoCo, which together are MuJoCo's document byte for byte (cell sizes with long decimals included), and
    the document compiles to the same meshes (within the six digits MuJoCo writes); a mesh that is not the spec's is
    refused."""
    from agv_mujoco.maps.specs import resolve
    from agv_mujoco.worlds.mujoco.builder import rack_meshes
    from agv_mujoco.worlds.mujoco.mjcf_document import mjcf_text

    layout = resolve(name).sample(np.random.default_rng(0))
    racks = rack_meshes(layout)
    spec = build_spec(layout)
    model = spec.compile()
    text = mjcf_text(spec, racks)
    assert set(racks) == {"racks_frame", "racks_boards", "racks_goods"}
    assert text == spec.to_xml() == mjcf_text(spec)
    reloaded = mujoco.MjModel.from_xml_string(text)
    assert np.allclose(reloaded.mesh_vert, model.mesh_vert, atol=1e-4)
    assert np.array_equal(reloaded.mesh_face, model.mesh_face)
    verts, faces = racks["racks_frame"]
    with pytest.raises(ValueError, match="racks_frame"):
        mjcf_text(spec, {"racks_frame": (verts[:-1], faces)})
