"""The field's map files (MovingAI .map/.scen, POGEMA strings) round-trip, and the public warehouses are rebuilt
exactly: the sizes and free-cell counts of MovingAI's published warehouses and the digest of POGEMA's string."""

from __future__ import annotations

import hashlib

import numpy as np
import pytest

from agv_mujoco.maps.benchmark_maps import movingai_warehouse, wfi_warehouse, wfi_warehouse_text
from agv_mujoco.maps.formats import default_task, read_map, write_map
from agv_mujoco.maps.formats.movingai import ScenEntry, parse_map, read_scen, write_scen
from agv_mujoco.maps.formats.pogema import PogemaMap
from agv_mujoco.maps.layout import Layout, LayoutError
from agv_mujoco.maps.specs import resolve

WFI_SHA256 = "0d4407bf968989567ce1596d819eb31d5f5b141b99cc6efe3bf4c5e67e60341c"
"""sha256 of ``wfi_warehouse`` as published in pogema-benchmark (algorithms/experiments/03-warehouse/maps.yaml)."""


@pytest.mark.parametrize(("params", "width", "height", "free"), [
    ((10, 20, 10, 2, 1), 161, 63, 5699),
    ((10, 20, 10, 2, 2), 170, 84, 9776),
    ((20, 40, 10, 2, 1), 321, 123, 22599),
    ((20, 40, 10, 2, 2), 340, 164, 38756),
])
def test_movingai_warehouses_have_the_published_sizes_and_free_counts(params, width, height, free) -> None:
    layout = movingai_warehouse(*params)
    assert (layout.cols, layout.rows, int((~layout.obstacles).sum())) == (width, height, free)
    assert layout.obstacles[[0, -1]].all() and layout.obstacles[:, [0, -1]].all()  # the blocked border


def test_wfi_warehouse_is_pogemas_string_byte_for_byte() -> None:
    text = wfi_warehouse_text()
    assert hashlib.sha256(text.encode()).hexdigest() == WFI_SHA256
    pogema = wfi_warehouse()
    assert pogema.obstacles.shape == (33, 46)
    assert (len(pogema.possible_starts), len(pogema.possible_goals), int(pogema.obstacles.sum())) == (192, 480, 240)


def test_movingai_map_round_trips_and_reads_every_passable_and_blocked_symbol(tmp_path) -> None:
    layout = movingai_warehouse(2, 2, 3, 2, 1)
    write_map(layout, tmp_path / "w.map")
    again = read_map(tmp_path / "w.map")
    assert again == layout
    (tmp_path / "w.map").write_text(again.to_text())  # not a .map: refused with the line
    with pytest.raises(LayoutError, match="line 1"):
        read_map(tmp_path / "w.map")
    grid = parse_map("type octile\nheight 2\nwidth 4\nmap\n.GS@\nOTW.\n")
    assert grid.tolist() == [[False, False, False, True], [True, True, True, False]]
    with pytest.raises(LayoutError, match="line 5, column 2"):
        parse_map("type octile\nheight 1\nwidth 2\nmap\n.x\n")


def test_scen_files_round_trip_with_x_as_column_and_y_as_row(tmp_path) -> None:
    entries = [ScenEntry(0, "w.map", 161, 63, (5, 7), (40, 100), 128.0),
               ScenEntry(1, "w.map", 161, 63, (1, 1), (2, 3), 3.41421356)]
    write_scen(entries, tmp_path / "w.scen")
    text = (tmp_path / "w.scen").read_text()
    assert text.splitlines()[1] == "0\tw.map\t161\t63\t7\t5\t100\t40\t128.00000000"
    assert read_scen(tmp_path / "w.scen") == entries
    (tmp_path / "bad.scen").write_text("version 1\n0\tw.map\t1\n")
    with pytest.raises(LayoutError, match="line 2"):
        read_scen(tmp_path / "bad.scen")


def test_pogema_strings_round_trip_with_their_marks_and_lists_in_pogemas_order(tmp_path) -> None:
    text = "a.#$\n@!A.\n"
    pogema = PogemaMap.parse(text)
    assert pogema.to_text() == text.strip()
    assert pogema.possible_starts == ((0, 0), (0, 1), (1, 0), (1, 2), (1, 3))
    assert pogema.possible_goals == ((0, 0), (0, 1), (0, 3), (1, 2), (1, 3))
    assert (pogema.agent_starts, pogema.agent_goals) == (((0, 0),), ((1, 2),))
    assert PogemaMap.parse("..#\n...").possible_starts is None  # no marks: POGEMA ignores the lists
    layout = Layout.from_text("S.#\n..G\n")
    write_map(layout, tmp_path / "m.pogema")
    again = read_map(tmp_path / "m.pogema")
    assert np.array_equal(again.obstacles, layout.obstacles) and (again.start, again.goal) == default_task(
        layout.obstacles)
    with pytest.raises(LayoutError, match="unknown character"):
        PogemaMap.parse("..%")


def test_benchmark_map_names_and_map_files_are_map_specs(tmp_path) -> None:
    assert resolve("warehouse-10-20-10-2-1").layouts[0] == movingai_warehouse(10, 20, 10, 2, 1)
    wfi = resolve("wfi_warehouse").layouts[0]
    assert wfi.shape == (33, 46) and not wfi.obstacles[wfi.start] and not wfi.obstacles[wfi.goal]
    write_map(wfi, tmp_path / "wfi.map")
    assert resolve(str(tmp_path / "wfi.map")).layouts[0] == wfi
    assert default_task(np.array([[True, False], [False, False]])) == ((0, 1), (1, 1))
