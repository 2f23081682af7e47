"""MovingAI's grid benchmark files: ``.map`` (the map) and ``.scen`` (start/goal pairs), read and written.

``.map`` (Sturtevant's benchmark format): four header lines ``type octile``, ``height H``, ``width W``, ``map``,
then H rows of W characters.  ``.`` and ``G`` are passable ground, ``S`` (swamp) is passable too; ``@`` and ``O``
(out of bounds), ``T`` (trees) and ``W`` (water) are blocked.  We write ``@`` for every blocked cell and ``.`` for
every free one, so a map written here reads back as the same grid in any MovingAI tool.

A ``.map`` holds no start or goal, while a `Layout` needs one: a map read here gets the default task of
`agv_mujoco.maps.formats.default_task` (the first and the last free cell, in reading order, of the largest connected
free region); the fleet and the benchmarks take their tasks from task files or a task generator instead.

``.scen`` (``version 1``): one tab-separated line per task with nine fields: bucket, map file, map width, map height,
start x, start y, goal x, goal y, optimal length; x is the column and y the row.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from agv_mujoco.core.atomic import atomic_write_text
from agv_mujoco.maps.formats import MapFormat, default_task, register_format
from agv_mujoco.maps.layout import Cell, Layout, LayoutError, read_map_text

PASSABLE = frozenset(".GS")
BLOCKED = frozenset("@OTW")
HEADER_LINES = 4


def parse_map(text: str) -> np.ndarray:
    """The obstacle grid (True = blocked) of a ``.map`` text; a LayoutError naming the line otherwise."""
    lines = text.replace("\r\n", "\n").replace("\r", "\n").split("\n")
    if len(lines) < HEADER_LINES or lines[0].strip().split()[:1] != ["type"]:
        raise LayoutError("a MovingAI map starts with 'type octile'", line=1)
    sizes = {}
    for number, key in ((2, "height"), (3, "width")):
        fields = lines[number - 1].split()
        if len(fields) != 2 or fields[0] != key or not fields[1].isdigit():
            raise LayoutError(f"expected '{key} N'", line=number)
        sizes[key] = int(fields[1])
    if lines[3].strip() != "map":
        raise LayoutError("expected 'map'", line=4)
    height, width = sizes["height"], sizes["width"]
    rows = lines[HEADER_LINES:HEADER_LINES + height]
    if len(rows) < height:
        raise LayoutError(f"the header says {height} rows, the file has {len(rows)}", line=len(lines))
    grid = np.zeros((height, width), dtype=bool)
    for r, row in enumerate(rows):
        row = row.rstrip()
        line = r + HEADER_LINES + 1
        if len(row) != width:
            raise LayoutError(f"row has {len(row)} cells, the header says {width}", line=line)
        for c, ch in enumerate(row):
            if ch in BLOCKED:
                grid[r, c] = True
            elif ch not in PASSABLE:
                raise LayoutError(f"unknown character {ch!r} (MovingAI maps use . G S @ O T W)", line=line,
                                  column=c + 1)
    return grid


def map_text(obstacles: np.ndarray) -> str:
    """The ``.map`` text of an obstacle grid: ``@`` blocked, ``.`` free."""
    height, width = obstacles.shape
    body = "\n".join("".join(row) for row in np.where(obstacles, "@", ".").tolist())
    return f"type octile\nheight {height}\nwidth {width}\nmap\n{body}\n"


def read_movingai_map(path: Path, cell_size: float | None = None) -> Layout:
    grid = parse_map(read_map_text(path))
    start, goal = default_task(grid)
    return Layout(grid, start, goal, 1.0 if cell_size is None else cell_size, name=path.stem)


def write_movingai_map(layout: Layout, path: Path) -> None:
    atomic_write_text(path, map_text(layout.obstacles))


@dataclass(frozen=True)
class ScenEntry:
    """One task of a ``.scen`` file, cells as ``(row, col)``."""

    bucket: int
    map_name: str
    width: int
    height: int
    start: Cell
    goal: Cell
    optimal_length: float


SCEN_VERSION = "version 1"


def parse_scen(text: str) -> list[ScenEntry]:
    """Every task of a ``.scen`` text, in file order; a LayoutError naming the line of a bad one."""
    lines = text.replace("\r\n", "\n").split("\n")
    if lines[0].strip() != SCEN_VERSION:
        raise LayoutError(f"a MovingAI scenario starts with {SCEN_VERSION!r}", line=1)
    entries = []
    for number, line in enumerate(lines[1:], start=2):
        if not line.strip():
            continue
        fields = line.split("\t")
        if len(fields) != 9:
            raise LayoutError(f"a scenario line has 9 tab-separated fields, this one {len(fields)}", line=number)
        try:
            bucket, width, height, sx, sy, gx, gy = (int(fields[i]) for i in (0, 2, 3, 4, 5, 6, 7))
            optimal = float(fields[8])
        except ValueError:
            raise LayoutError("bucket, sizes and coordinates must be integers, the length a number",
                              line=number) from None
        entries.append(ScenEntry(bucket, fields[1], width, height, (sy, sx), (gy, gx), optimal))
    return entries


def scen_text(entries: list[ScenEntry]) -> str:
    """The ``.scen`` text of `entries` (the optimal length with 8 decimals, as the benchmark's own files)."""
    lines = [SCEN_VERSION]
    for e in entries:
        lines.append("\t".join(str(v) for v in (e.bucket, e.map_name, e.width, e.height, e.start[1], e.start[0],
                                                 e.goal[1], e.goal[0])) + f"\t{e.optimal_length:.8f}")
    return "\n".join(lines) + "\n"


def read_scen(path: str | Path) -> list[ScenEntry]:
    path = Path(path)
    try:
        return parse_scen(read_map_text(path))
    except LayoutError as exc:
        raise LayoutError(f"{path}: {exc}") from None


def write_scen(entries: list[ScenEntry], path: str | Path) -> None:
    atomic_write_text(path, scen_text(entries))


MOVINGAI = register_format(MapFormat("movingai", (".map",), read=read_movingai_map, write=write_movingai_map))
