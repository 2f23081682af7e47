"""Any cell size from the smallest the AGV turns in (0.75 m) to 5 m: the same moves as the grid, no timeouts, no
contacts; the cell size reaches the world from a map spec (``@METRES``) and from a map file's header."""

from __future__ import annotations

import numpy as np
import pytest

from agv_mujoco.maps.generators import random_layout
from agv_mujoco.maps.layout import Layout
from agv_mujoco.maps.specs import resolve
from agv_mujoco.worlds import GridWorld
from agv_mujoco.worlds.mujoco import MujocoWorld, PhysicsConfig
from agv_mujoco.worlds.mujoco.controller import profile_time

pytestmark = pytest.mark.mujoco

CELL_SIZES = (0.75, 1.0, 2.0, 3.5, 5.0)


@pytest.mark.parametrize("cell_size", CELL_SIZES)
def test_a_walk_matches_the_grid_at_every_cell_size(cell_size):
    layout = random_layout(4, 4, 0.2, seed=2, cell_size=cell_size)
    world, grid = MujocoWorld(), GridWorld()
    world.reset(layout, layout.start, np.random.default_rng(0))
    grid.reset(layout, layout.start, None)
    rng = np.random.default_rng(2)
    moved = 0
    for _ in range(25):
        action = int(rng.integers(4))
        physical, ideal = world.move(action), grid.move(action)
        assert (physical.cell, physical.blocked) == (ideal.cell, ideal.blocked), cell_size
        assert world.sense() == grid.sense()
        assert not physical.details["timeout"]
        assert physical.details["pose_error"][0] < PhysicsConfig().position_tolerance
        moved += physical.details["physics_steps"] > 0
    assert moved >= 8 and world.controller.touches == 0


def test_the_timeout_grows_with_the_move():
    cfg = PhysicsConfig()
    one, five = profile_time(1.0, cfg.max_speed, cfg.max_accel), profile_time(5.0, cfg.max_speed, cfg.max_accel)
    assert one == pytest.approx(1.0 / 1.2 + 1.2 / 2.0) and five == pytest.approx(5.0 / 1.2 + 1.2 / 2.0)
    assert profile_time(0.5, 1.2, 2.0) == pytest.approx(2 * np.sqrt(0.5 / 2.0))  # never reaches top speed
    assert cfg.timeout_factor * five + cfg.timeout_slack > 4.0 * 2  # the old fixed 4 s could not drive 5 m


def test_cell_size_reaches_the_layout_from_the_spec_and_the_file_header(tmp_path):
    assert resolve("paper-10@2.5").sample(np.random.default_rng(0)).cell_size == 2.5
    assert resolve("random:6x6@0.8").sample(np.random.default_rng(0)).cell_size == 0.8
    path = tmp_path / "m.txt"
    path.write_text("cell_size: 1.5\nS.\n.G\n")
    assert resolve(str(path)).sample(None).cell_size == 1.5
    assert resolve(f"{path}@3").sample(None).cell_size == 3.0  # the explicit size wins over the header
    assert Layout.load(path).to_text() == path.read_text()
    assert "cell_size" not in Layout.from_text("S.\n.G\n").to_text()  # 1 m maps keep the old format


def test_cells_too_small_or_too_large_for_the_sensors_are_refused():
    with pytest.raises(ValueError, match="too small"):
        MujocoWorld().reset(*_task(0.6))
    with pytest.raises(ValueError, match="rangefinder_range"):
        MujocoWorld().reset(*_task(9.0))


def _task(cell_size: float) -> tuple[Layout, tuple[int, int], np.random.Generator]:
    layout = Layout.from_text("S.\n.G\n", cell_size=cell_size)
    return layout, layout.start, np.random.default_rng(0)


def test_cell_size_flag_scales_the_exported_world_and_bad_sizes_exit_2(tmp_path, capsys):
    import mujoco

    from agv_mujoco.cli import main

    out = tmp_path / "world.xml"
    assert main(["map", "mjcf", "paper-10", "--out", str(out), "--cell-size", "2"]) == 0
    model = mujoco.MjModel.from_xml_path(str(out))
    assert model.geom("wall_east").pos[0] == pytest.approx(10 * 2.0 + 0.1)
    for bad in ("0.5", "9"):  # too small for the AGV to turn, too large for the rangefinders
        assert main(["map", "mjcf", "paper-10", "--out", str(out), "--cell-size", bad]) == 2
    for bad in ("-1", "x"):  # refused by argparse
        with pytest.raises(SystemExit, match="2"):
            main(["map", "mjcf", "paper-10", "--out", str(out), "--cell-size", bad])
    assert "--cell-size" in capsys.readouterr().err
