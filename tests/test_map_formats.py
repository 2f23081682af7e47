"""Map files are read and written through one registry of formats, chosen by name or by the file's suffix."""

from __future__ import annotations

import pytest

from agv_mujoco.maps.formats import format_of, read_map, write_map
from agv_mujoco.maps.layout import Layout, LayoutError
from agv_mujoco.maps.specs import resolve

MAP = "S..\n.#.\n..G\n"


def test_the_text_format_round_trips_through_the_registry(tmp_path) -> None:
    layout = Layout.from_text(MAP)
    write_map(layout, tmp_path / "m.txt")
    assert (tmp_path / "m.txt").read_text() == MAP
    again = read_map(tmp_path / "m.txt")
    assert (again.obstacles == layout.obstacles).all() and again.start == layout.start and again.goal == layout.goal


def test_an_unknown_suffix_or_format_name_is_refused_naming_it(tmp_path) -> None:
    with pytest.raises(LayoutError, match="'.png'"):
        format_of(tmp_path / "m.png")
    with pytest.raises(LayoutError, match="unknown map format 'bmp'"):
        format_of(tmp_path / "m.txt", "bmp")


def test_a_bad_map_in_a_folder_is_refused_with_its_file_name(tmp_path) -> None:
    (tmp_path / "good.txt").write_text(MAP)
    (tmp_path / "bad.txt").write_text("S.x\n..G\n")
    with pytest.raises(LayoutError) as refused:
        resolve(str(tmp_path))
    assert "bad.txt" in str(refused.value) and "'x'" in str(refused.value)
