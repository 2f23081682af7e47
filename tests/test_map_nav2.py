"""Nav2 maps (map.yaml + PGM) in and out: the map server's pixel rules, the row order, down-sampling, round trips."""

from __future__ import annotations

import numpy as np
import pytest

from agv_mujoco.maps.formats import default_task, read_map, write_map
from agv_mujoco.maps.formats.nav2 import OCCUPIED, Nav2Map, obstacle_cells, occupancy, read_nav2
from agv_mujoco.maps.generators import maze_layout, random_layout, warehouse_layout
from agv_mujoco.maps.layout import LayoutError
from agv_mujoco.maps.specs import resolve

# A 5 x 4 image (5 wide, 4 tall), grey levels chosen around the thresholds below: p = (255 - level) / 255.
PIXELS = np.array([
    [0, 255, 128, 90, 200],
    [254, 0, 30, 100, 50],
    [160, 170, 255, 0, 101],
    [10, 245, 180, 77, 255],
], dtype=np.uint8)
OCC, FREE_T = 0.6, 0.3


def _pgm(path, pixels: np.ndarray) -> None:
    """A binary PGM written by hand (not by the code under test)."""
    height, width = pixels.shape
    path.write_bytes(f"P5\n{width} {height}\n255\n".encode() + pixels.tobytes())


def _yaml(path, mode: str, negate: int = 0, image: str = "m.pgm") -> None:
    path.write_text(f"image: {image}\nmode: {mode}\nresolution: 0.5\norigin: [-1.0, 2.0, 0.0]\nnegate: {negate}\n"
                    f"occupied_thresh: {OCC}\nfree_thresh: {FREE_T}\n")


def _expected(mode: str, negate: bool) -> np.ndarray:
    """Nav2's rules written out pixel by pixel, independently of the vectorised code."""
    out = np.zeros(PIXELS.shape, dtype=int)
    for (r, c), level in np.ndenumerate(PIXELS):
        shade = level / 255
        p = shade if negate else 1 - shade
        if mode == "raw":
            out[r, c] = level if level <= 100 else -1
        elif p > OCC:
            out[r, c] = 100
        elif p < FREE_T:
            out[r, c] = 0
        else:
            out[r, c] = -1 if mode == "trinary" else round((p - FREE_T) / (OCC - FREE_T) * 100)
    return out


@pytest.mark.parametrize("mode", ["trinary", "scale", "raw"])
@pytest.mark.parametrize("negate", [0, 1])
def test_a_hand_made_pgm_reads_as_the_map_server_would(tmp_path, mode, negate) -> None:
    _pgm(tmp_path / "m.pgm", PIXELS)
    _yaml(tmp_path / "m.yaml", mode, negate)
    nav2 = read_nav2(tmp_path / "m.yaml")
    assert nav2.resolution == 0.5 and nav2.origin == (-1.0, 2.0, 0.0)
    assert nav2.occupancy.tolist() == _expected(mode, bool(negate)).tolist()


def test_known_values_of_the_hand_made_pgm() -> None:
    """Pixels spelled out, so the expectation above is not only the code's own rule restated."""
    grid = occupancy(PIXELS / 255, "trinary", False, OCC, FREE_T)
    assert grid[0, 0] == 100 and grid[0, 1] == 0 and grid[0, 2] == -1  # black, white, mid grey (p 0.498)
    assert grid[2, 4] == 100 and grid[2, 1] == -1 and grid[3, 2] == 0  # p 0.604 > 0.6; p 0.333; p 0.294 < 0.3
    assert occupancy(PIXELS / 255, "trinary", True, OCC, FREE_T)[0, 0] == 0  # negate: black is free
    assert occupancy(PIXELS / 255, "scale", False, OCC, FREE_T)[0, 2] == 66  # rint((0.498 - 0.3) / 0.3 * 100)
    assert occupancy(PIXELS / 255, "raw", False, OCC, FREE_T)[1, 3] == 100  # raw: the level itself, 0..100
    assert occupancy(PIXELS / 255, "raw", False, OCC, FREE_T)[2, 4] == -1  # 101 is past 100: unknown


def test_the_image_top_row_is_the_far_edge_and_the_grid_data_runs_bottom_up() -> None:
    grid = np.array([[100, 0, 0], [0, 0, -1]], dtype=np.int8)  # image rows, top first
    data = Nav2Map(grid, 1.0, (0.0, 0.0, 0.0)).grid_data()
    width, height = 3, 2
    for y in range(height):
        for x in range(width):
            assert data[x + (height - y - 1) * width] == grid[y, x]  # the map server's index for image row y


def test_unknown_and_occupied_pixels_block_and_a_coarse_cell_is_blocked_by_any_of_its_pixels() -> None:
    grid = np.zeros((4, 6), dtype=np.int8)
    grid[0, 0] = -1  # unknown: top-left pixel
    grid[3, 5] = 99  # scale-mode "likely occupied" but under occupied: passable
    grid[2, 3] = OCCUPIED
    assert obstacle_cells(grid).sum() == 2
    cells = obstacle_cells(grid, 2)
    assert cells.tolist() == [[True, False, False], [False, True, False]]
    odd = obstacle_cells(np.zeros((5, 3), dtype=np.int8), 2)  # partial cells at the top and right edge
    assert odd.tolist() == [[True, True], [False, True], [False, True]]


@pytest.mark.parametrize(("name", "shape", "free"), [
    ("10-20-10-2-1", (63, 161), 5699), ("10-20-10-2-2", (84, 170), 9776),
    ("20-40-10-2-1", (123, 321), 22599), ("20-40-10-2-2", (164, 340), 38756)])
def test_movingai_warehouses_round_trip_through_nav2_with_no_cell_changed(tmp_path, name, shape, free) -> None:
    benchmark = resolve(f"warehouse-{name}").layouts[0]
    assert benchmark.shape == shape and int((~benchmark.obstacles).sum()) == free
    write_map(benchmark, tmp_path / "a.yaml")  # the benchmark map as a Nav2 user would hold it
    imported = read_map(tmp_path / "a.yaml")
    write_map(imported, tmp_path / "b.yaml")
    again = read_map(tmp_path / "b.yaml")
    assert int((imported.obstacles != benchmark.obstacles).sum()) == 0
    assert int((again.obstacles != imported.obstacles).sum()) == 0 and again == imported


@pytest.mark.parametrize("layout", [
    warehouse_layout(20, 30, seed=3), random_layout(25, 25, 0.3, seed=4), maze_layout(21, 31, seed=5)],
    ids=["warehouse", "random", "maze"])
def test_generated_maps_round_trip_through_the_registry(tmp_path, layout) -> None:
    write_map(layout.with_cell_size(0.75), tmp_path / "a.yaml")
    imported = read_map(tmp_path / "a.yaml")
    write_map(imported, tmp_path / "b.yaml", "nav2")
    again = read_map(tmp_path / "b.yaml")
    assert int((imported.obstacles != layout.obstacles).sum()) == 0
    assert again == imported and imported.cell_size == 0.75
    assert (imported.start, imported.goal) == default_task(layout.obstacles)


def test_a_map_spec_with_a_coarser_cell_merges_pixels(tmp_path) -> None:
    _pgm(tmp_path / "m.pgm", np.full((8, 10), 254, dtype=np.uint8))
    _yaml(tmp_path / "m.yaml", "trinary")
    assert resolve(str(tmp_path / "m.yaml")).layouts[0].shape == (8, 10)
    coarse = resolve(f"{tmp_path / 'm.yaml'}@1").layouts[0]
    assert coarse.shape == (4, 5) and coarse.cell_size == 1.0 and not coarse.obstacles.any()
    assert resolve(str(tmp_path)).layouts[0].shape == (8, 10)  # a folder of Nav2 maps


@pytest.mark.parametrize(("text", "problem"), [
    ("resolution: 0.5\n", "'image'"),
    ("image: m.pgm\n", "'resolution'"),
    ("image: m.pgm\nresolution: 0.5\nmode: fancy\n", "mode must be one of"),
    ("image: m.pgm\nresolution: 0.5\nfree_thresh: 0.7\noccupied_thresh: 0.6\n", "must be below"),
    ("image: m.pgm\nresolution: 0.5\nnegate: 2\n", "negate"),
    ("image: m.pgm\nresolution: 0.5\norigin: [1, 2]\n", "origin"),
    ("image: gone.pgm\nresolution: 0.5\n", "does not exist"),
    ("- just a list\n", "mapping"),
])
def test_bad_map_yaml_is_refused_naming_the_problem(tmp_path, text, problem) -> None:
    _pgm(tmp_path / "m.pgm", PIXELS)
    (tmp_path / "m.yaml").write_text(text)
    with pytest.raises(LayoutError, match=problem):
        read_map(tmp_path / "m.yaml")


@pytest.mark.parametrize("image", [b"P2\n3 2\n255\n0 0\n", b"P5\n4 4\n255\n\x00\x01", b"not an image"])
def test_a_truncated_or_foreign_image_is_refused_naming_the_yaml_and_the_image(tmp_path, capsys, image) -> None:
    from cli_helpers import agv, one_line

    (tmp_path / "m.pgm").write_bytes(image)
    (tmp_path / "m.yaml").write_text("image: m.pgm\nresolution: 0.5\n")
    with pytest.raises(LayoutError, match="cannot read image .*m.pgm"):
        read_map(tmp_path / "m.yaml")
    code, _, err = agv(capsys, "map", "import", str(tmp_path / "m.yaml"), "--out", str(tmp_path / "m.txt"))
    assert code == 2 and "m.yaml" in one_line(err) and "cannot read image" in err
    assert not (tmp_path / "m.txt").exists()


def test_a_cell_that_is_not_whole_pixels_or_a_map_too_large_is_refused_with_a_fix(tmp_path) -> None:
    _pgm(tmp_path / "m.pgm", np.full((10, 2100), 254, dtype=np.uint8))
    _yaml(tmp_path / "m.yaml", "trinary")
    with pytest.raises(LayoutError, match=r"not a whole number of 0.5 m pixels \(try 1\.5\)"):
        read_map(tmp_path / "m.yaml", 1.4)
    with pytest.raises(LayoutError, match="--cell-size 1.5"):
        read_map(tmp_path / "m.yaml")
    assert read_map(tmp_path / "m.yaml", 1.5).shape == (4, 700)


def test_scale_mode_reads_a_transparent_pixel_as_unknown(tmp_path) -> None:
    from PIL import Image

    grey = np.full((3, 4), 254, dtype=np.uint8)
    alpha = np.full((3, 4), 255, dtype=np.uint8)
    alpha[1, 2] = 0
    Image.fromarray(np.dstack([grey, alpha]), mode="LA").save(tmp_path / "m.png")
    _yaml(tmp_path / "m.yaml", "scale", image="m.png")
    assert read_nav2(tmp_path / "m.yaml").occupancy[1, 2] == -1
    _yaml(tmp_path / "m.yaml", "trinary", image="m.png")
    assert read_nav2(tmp_path / "m.yaml").occupancy[1, 2] == 0


def test_agv_map_import_and_export_nav2(tmp_path, capsys) -> None:
    from cli_helpers import agv, one_line

    code, text, _ = agv(capsys, "map", "export", "warehouse-20x30", "--format", "nav2", "--out",
                        str(tmp_path / "wh.yaml"))
    assert code == 0 and (tmp_path / "wh.pgm").read_bytes().startswith(b"P5")
    code, text, _ = agv(capsys, "map", "import", str(tmp_path / "wh.yaml"), "--cell-size", "2",
                        "--out", str(tmp_path / "wh.txt"))
    assert code == 0 and read_map(tmp_path / "wh.txt").shape == (10, 15)
    code, _, err = agv(capsys, "map", "export", "paper-10", "--out", str(tmp_path / "m.pgm"))
    assert code == 2 and "no map format reads '.pgm'" in one_line(err)
    code, _, err = agv(capsys, "map", "import", str(tmp_path / "wh.yaml"), "--out", str(tmp_path / "wh.yaml"))
    assert code == 2 and "wh.yaml" in one_line(err)
