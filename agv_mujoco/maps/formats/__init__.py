"""Map file formats: which reader and writer a map file's suffix (or an explicit format name) selects.

The project's own text format (``.txt``) is one entry; other formats (the field's benchmark maps, ROS 2 map
servers' files) register themselves here with `register_format`, so a map spec, a map folder and ``agv map``
accept every registered format without knowing them.  A format that holds no start and goal of its own gives its
layouts the default pair of `default_task`; the tasks then come from ``--task random``, a fleet's task generator or a
task file.

Formats: ``text`` (``.txt``, this project's), ``movingai`` (``.map``, `agv_mujoco.maps.formats.movingai`, which also
reads and writes ``.scen`` task files), ``pogema`` (``.pogema``, a POGEMA map string in a file,
`agv_mujoco.maps.formats.pogema`) and ``nav2`` (``.yaml``, a Nav2 / ROS map server's ``map.yaml`` and its image,
`agv_mujoco.maps.formats.nav2`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from agv_mujoco.maps.layout import Cell, Layout, LayoutError
from agv_mujoco.maps.planning import largest_free_region


@dataclass(frozen=True)
class MapFormat:
    """One file format: its name (``--format NAME``), the suffixes it owns, and how to read and write it."""

    name: str
    suffixes: tuple[str, ...]
    read: Callable[[Path, float | None], Layout]
    """(path, cell size or None) -> Layout; raises LayoutError naming the file and, where it can, line and column."""
    write: Callable[[Layout, Path], None]
    """Write `layout` to `path` atomically (a temporary name, then a rename)."""


FORMATS: dict[str, MapFormat] = {}
"""Format name -> MapFormat, in registration order."""


def register_format(fmt: MapFormat) -> MapFormat:
    """Add `fmt`; a second format claiming a name or a suffix already taken is a programming error."""
    taken = {s for f in FORMATS.values() for s in f.suffixes}
    if fmt.name in FORMATS or taken & set(fmt.suffixes):
        raise ValueError(f"map format {fmt.name!r} or one of its suffixes {fmt.suffixes} is already registered")
    FORMATS[fmt.name] = fmt
    return fmt


def map_suffixes() -> tuple[str, ...]:
    """Every suffix a map file may have (what a map folder is searched for)."""
    return tuple(s for f in FORMATS.values() for s in f.suffixes)


def format_of(path: str | Path, name: str | None = None) -> MapFormat:
    """The format called `name`, or else the one that owns `path`'s suffix; a LayoutError naming both otherwise."""
    if name is not None:
        if name not in FORMATS:
            raise LayoutError(f"unknown map format {name!r}; formats: {', '.join(FORMATS)}")
        return FORMATS[name]
    suffix = Path(path).suffix.lower()
    for fmt in FORMATS.values():
        if suffix in fmt.suffixes:
            return fmt
    raise LayoutError(f"{path}: no map format reads {suffix or 'files without a suffix'!r} files "
                      f"(suffixes: {', '.join(map_suffixes())})")


def read_map(path: str | Path, cell_size: float | None = None, format_name: str | None = None) -> Layout:
    """The layout in `path`, read by its format (chosen by `format_name` or the suffix)."""
    path = Path(path)
    return format_of(path, format_name).read(path, cell_size)


def write_map(layout: Layout, path: str | Path, format_name: str | None = None) -> None:
    """Write `layout` to `path` in `format_name` (or the format its suffix selects)."""
    path = Path(path)
    format_of(path, format_name).write(layout, path)


def default_task(obstacles: np.ndarray) -> tuple[Cell, Cell]:
    """The start and goal a map without its own gets: the first and the last free cell in reading order (row by
    row, left to right) of the largest connected free region, so the pair is reachable and the same for every
    reader; a LayoutError when that region has fewer than two cells."""
    region = largest_free_region(obstacles)
    if len(region) < 2:
        raise LayoutError("the map has no two connected free cells for a start and a goal")
    cols = np.asarray(obstacles).shape[1]
    first, last = divmod(int(region[0]), cols), divmod(int(region[-1]), cols)
    return first, last


register_format(MapFormat("text", (".txt",), read=lambda path, cell_size: Layout.load(path, cell_size),
                          write=lambda layout, path: layout.save(path)))

# The field's formats register themselves on import (after everything above exists, since they use it).
from agv_mujoco.maps.formats import movingai, nav2, pogema  # noqa: E402, F401
