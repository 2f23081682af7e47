"""POGEMA's map strings (POGEMA 1.4, the lifelong benchmark's maps), read and written.

One line per row: ``#`` obstacle, ``.`` free (a possible start and a possible goal), ``@`` free and a possible start
only, ``$`` free and a possible goal only, ``!`` free and neither; a lower-case letter is an agent's start and the
upper-case one its goal.  POGEMA splits the string on whitespace, so indentation and blank lines do not matter.
When a map has none of ``@ $ !`` POGEMA ignores the possible-cell lists (any free cell will do); `PogemaMap` keeps
that rule.

`PogemaMap` holds everything a string says, in POGEMA's own order (cells listed row by row), which is what its
seeded start shuffle and goal draws index into (`agv_mujoco.fleet.benchmarks.pogema`).  As a map file
(``.pogema``) a string becomes a `Layout` whose task is agent ``a``'s start and goal when there is one, else the
default of `agv_mujoco.maps.formats.default_task`; a layout is written as ``#`` and ``.``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from agv_mujoco.core.atomic import atomic_write_text
from agv_mujoco.maps.formats import MapFormat, default_task, register_format
from agv_mujoco.maps.layout import Cell, Layout, LayoutError, read_map_text

MARKS = frozenset("@$!")
"""The characters that make POGEMA use the possible-cell lists."""


@dataclass(frozen=True, eq=False)
class PogemaMap:
    """A POGEMA map string taken apart: the grid, the possible starts and goals (None when the string has no
    ``@ $ !``), and the lettered agents' starts and goals (sorted by letter, as POGEMA sorts them)."""

    obstacles: np.ndarray
    possible_starts: tuple[Cell, ...] | None
    possible_goals: tuple[Cell, ...] | None
    agent_starts: tuple[Cell, ...] = ()
    agent_goals: tuple[Cell, ...] = ()
    marks: np.ndarray | None = None
    """(rows, cols) array of the characters, so `to_text` gives the string back."""

    @classmethod
    def parse(cls, text: str) -> PogemaMap:
        rows = text.split()
        if not rows:
            raise LayoutError("the POGEMA map is empty")
        width = len(rows[0])
        starts, goals, agents, targets = [], [], {}, {}
        for r, row in enumerate(rows):
            if len(row) != width:
                raise LayoutError(f"row has {len(row)} cells, the first row has {width}", line=r + 1)
            for c, ch in enumerate(row):
                cell = (r, c)
                if ch in ".@" or ch.isalpha():
                    starts.append(cell)
                if ch in ".$" or ch.isalpha():
                    goals.append(cell)
                if "a" <= ch <= "z":
                    agents[ch] = cell
                elif "A" <= ch <= "Z":
                    targets[ch.lower()] = cell
                elif ch not in ".#@$!":
                    raise LayoutError(f"unknown character {ch!r} (POGEMA maps use . # @ $ ! and letters)",
                                      line=r + 1, column=c + 1)
        if sorted(agents) != sorted(targets):
            raise LayoutError("every agent letter (a-z) needs its goal letter (A-Z) and the other way round")
        chars = np.array([list(row) for row in rows])
        marked = bool(MARKS & set("".join(rows)))
        return cls(chars == "#", tuple(starts) if marked else None, tuple(goals) if marked else None,
                   tuple(agents[k] for k in sorted(agents)), tuple(targets[k] for k in sorted(targets)), chars)

    @classmethod
    def from_layout(cls, layout: Layout) -> PogemaMap:
        return cls.parse(layout_text(layout))

    def to_text(self) -> str:
        chars = self.marks if self.marks is not None else np.where(self.obstacles, "#", ".")
        return "\n".join("".join(row) for row in chars.tolist())

    def layout(self, name: str = "", cell_size: float = 1.0) -> Layout:
        if self.agent_starts:
            start, goal = self.agent_starts[0], self.agent_goals[0]
        else:
            start, goal = default_task(self.obstacles)
        return Layout(self.obstacles, start, goal, cell_size, name=name)


def layout_text(layout: Layout) -> str:
    """A layout as a POGEMA map string: ``#`` obstacles, ``.`` free."""
    return "\n".join("".join(row) for row in np.where(layout.obstacles, "#", ".").tolist())


def read_pogema_map(path: Path, cell_size: float | None = None) -> Layout:
    return PogemaMap.parse(read_map_text(path)).layout(path.stem, 1.0 if cell_size is None else cell_size)


def write_pogema_map(layout: Layout, path: Path) -> None:
    atomic_write_text(path, layout_text(layout) + "\n")


POGEMA = register_format(MapFormat("pogema", (".pogema",), read=read_pogema_map, write=write_pogema_map))
