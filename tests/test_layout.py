"""The map text format and its validation: every error names what is wrong and where."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from strategies import layouts

from agv_mujoco.maps.layout import MAX_SIDE, Layout, LayoutError


@given(layouts())
def test_text_round_trip(layout: Layout) -> None:
    again = Layout.from_text(layout.to_text())
    assert np.array_equal(again.obstacles, layout.obstacles)
    assert (again.start, again.goal) == (layout.start, layout.goal)
    assert again.to_text() == layout.to_text()


def test_save_and_load(tmp_path) -> None:
    layout = Layout.from_text("S.#\n..#\n..G\n")
    layout.save(tmp_path / "m.txt")
    loaded = Layout.load(tmp_path / "m.txt")
    assert loaded == layout and loaded.name == "m"


def test_values_follow_the_paper() -> None:
    layout = Layout.from_text("S#\n.G\n")
    assert layout.values().tolist() == [[0, -1], [0, 1]]
    assert layout.value((5, 5)) == -1


@pytest.mark.parametrize(
    ("text", "message", "line", "column"),
    [
        ("S.\n.x\n.G\n", "unknown character 'x'", 2, 2),
        ("S..\n..\n..G\n", "row has 2 cells", 2, 3),
        ("...\n..G\n", "no start", None, None),
        ("S..\n...\n", "no goal", None, None),
        ("S.S\n..G\n", "more than one start", 1, 3),
        ("S.G\n..G\n", "more than one goal", 2, 3),
        ("S.#\n.##\n#.G\n", "goal is unreachable", 3, 3),
        ("", "empty", None, None),
        ("\n\n", "empty", None, None),
        ("SG", "rows is outside", None, None),
    ],
)
def test_validation_names_the_problem_and_position(text, message, line, column) -> None:
    with pytest.raises(LayoutError, match=message) as info:
        Layout.from_text(text)
    assert (info.value.line, info.value.column) == (line, column)
    if line is not None:
        assert str(info.value).startswith(f"line {line}, column {column}: ")


@pytest.mark.parametrize(("start", "goal", "message"), [((0, 1), (1, 1), "start is on an obstacle"),
                                                         ((0, 0), (0, 1), "goal is on an obstacle"),
                                                         ((0, 0), (0, 0), "same cell"),
                                                         ((5, 0), (1, 1), "outside")])
def test_task_validation(start, goal, message) -> None:
    grid = np.array([[0, 1], [0, 0]], dtype=bool)
    with pytest.raises(LayoutError, match=message):
        Layout(grid, start, goal)


def test_size_limit() -> None:
    with pytest.raises(LayoutError, match=f"{MAX_SIDE + 1} columns is outside"):
        Layout(np.zeros((3, MAX_SIDE + 1), dtype=bool), (0, 0), (2, 2))


def test_unreadable_files(tmp_path) -> None:
    with pytest.raises(LayoutError, match="no such map file"):
        Layout.load(tmp_path / "missing.txt")
    with pytest.raises(LayoutError, match="is a directory"):
        Layout.load(tmp_path)
    (tmp_path / "bin.txt").write_bytes(b"\xff\xfe\x00")
    with pytest.raises(LayoutError, match="not a text map"):
        Layout.load(tmp_path / "bin.txt")
