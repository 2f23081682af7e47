"""Where layouts come from: the maps shipped in the package, map files and folders, and generator specs.

A *map spec* is the one string every command and the env accept for "which map(s)":

- a shipped name: ``paper-10``, ``paper-30``, ``warehouse-20x30`` (see `shipped_maps()`);
- a public benchmark map rebuilt by its generator: MovingAI's ``warehouse-10-20-10-2-1`` (any
  ``warehouse-B-R-L-D-C``) and POGEMA's ``wfi_warehouse`` (`agv_mujoco.maps.benchmark_maps`);
- a map file in any registered format (``m.txt``, MovingAI's ``m.map``, a POGEMA string ``m.pogema``, a Nav2
  ``map.yaml``; `agv_mujoco.maps.formats`) or a directory of map files (one drawn per episode);
- a generator spec, a new layout per episode (the paper's "random obstacle configuration"):
  ``random:10x10``, ``random:30x30:0.25`` (density), ``warehouse:20x30`` or ``warehouse:20x30:2x5:1:2``
  (block rows x cols, aisle width, dock rows), ``utrap:20x20`` (a U-shaped trap around the start),
  ``maze:21x21`` or ``maze:21x21:0.1`` (the fraction of inner walls knocked down to make loops), and
  ``mix:10-30``, the generalist's training mix (warehouses and random fields, sides 10 to 30; `mixed_layout`), and
  ``mix:10-30:traps``, the same with U-traps and mazes added, a fifth each (train it with ``--task fixed``: its
  layouts carry their own tasks), and ``mix:10-30:traps:maze=0.4`` (or ``utrap=``) with other shares.

Any of them may end in ``+dynamic:people=4,forklifts=1,...`` for people and forklifts in the aisles
(`agv_mujoco.maps.dynamic`; ``+dynamic`` alone takes the defaults), after any ``@METRES``.

Any of them may end in ``@METRES`` for the side of a cell in metres (``paper-10@1.5``, ``warehouse:20x30@2``): what
``--cell-size`` adds, so the cell size travels with the spec into run configs and reports and a run reproduces. It
overrides a map file's ``cell_size:`` header; without either a cell is 1 m (a Nav2 map's cell is its resolution, and
a larger ``@METRES`` merges its pixels into cells: `agv_mujoco.maps.formats.nav2`).

A `LayoutSource` turns a spec into layouts: `sample(rng)` gives the next episode's layout.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np

from agv_mujoco.maps.benchmark_maps import benchmark_layout
from agv_mujoco.maps.dynamic import DynamicConfig, split_dynamic, with_dynamic
from agv_mujoco.maps.formats import map_suffixes, read_map
from agv_mujoco.maps.generators import (
    TRAP_SHARES,
    check_warehouse,
    maze_layout,
    mixed_layout,
    random_layout,
    u_trap_layout,
    warehouse_layout,
)
from agv_mujoco.maps.layout import Layout, LayoutError


def parse_size(text: str) -> tuple[int, int]:
    """'30x30' -> (30, 30); anything else raises LayoutError naming the text."""
    parts = text.lower().split("x")
    if len(parts) != 2 or not all(p.isdigit() for p in parts):
        raise LayoutError(f"size must look like ROWSxCOLS (e.g. 30x30), got {text!r}")
    return int(parts[0]), int(parts[1])


def shipped_maps() -> dict[str, Path]:
    """Name -> file of every map shipped inside the package."""
    folder = resources.files("agv_mujoco.maps") / "data"
    return {Path(str(f)).stem: Path(str(f)) for f in folder.iterdir() if str(f).endswith(".txt")}


def load_named(name: str) -> Layout:
    maps = shipped_maps()
    if name not in maps:
        raise LayoutError(f"no shipped map {name!r}; shipped maps: {', '.join(sorted(maps))}")
    return Layout.load(maps[name])


@dataclass(frozen=True)
class LayoutSource:
    """A fixed list of layouts drawn uniformly per episode, or a generator called with the episode's rng."""

    spec: str
    layouts: tuple[Layout, ...] = ()
    generator: str = ""
    args: tuple = ()
    cell_size: float | None = None
    """Metres per cell for the generated layouts (None: the generator's 1 m); fixed layouts carry their own."""
    dynamic: DynamicConfig | None = None
    """The people and forklifts in its aisles (the spec's ``+dynamic`` suffix); None: nothing moves."""

    @property
    def fixed(self) -> bool:
        return bool(self.layouts)

    def sample(self, rng: np.random.Generator) -> Layout:
        if len(self.layouts) == 1:
            return self.layouts[0]
        if self.layouts:
            return self.layouts[int(rng.integers(len(self.layouts)))]
        if self.cell_size is None:
            return GENERATORS[self.generator](*self.args, seed=rng)
        return GENERATORS[self.generator](*self.args, seed=rng, cell_size=self.cell_size)


GENERATORS = {"random": random_layout, "warehouse": warehouse_layout, "utrap": u_trap_layout, "maze": maze_layout,
              "mix": mixed_layout}
"""Generator name in a map spec -> the function that draws a layout from the spec's arguments and a seed."""


def _generator_source(spec: str) -> LayoutSource:
    kind, _, rest = spec.partition(":")
    fields = rest.split(":") if rest else []
    if not fields:
        raise LayoutError(f"generator spec {spec!r} needs a size, e.g. {kind}:10x10")
    if kind == "mix":
        return _mix_source(spec, fields)
    rows, cols = parse_size(fields[0])
    try:
        if kind == "random":
            if len(fields) > 2:
                raise ValueError
            density = float(fields[1]) if len(fields) == 2 else 0.2
            random_layout(rows, cols, density, seed=0)  # validate the arguments once, here
            return LayoutSource(spec, generator="random", args=(rows, cols, density))
        if kind == "utrap":
            if len(fields) > 1:
                raise ValueError
            u_trap_layout(rows, cols, seed=0)
            return LayoutSource(spec, generator="utrap", args=(rows, cols))
        if kind == "maze":
            if len(fields) > 2:
                raise ValueError
            loops = float(fields[1]) if len(fields) == 2 else 0.0
            maze_layout(rows, cols, loops, seed=0)
            return LayoutSource(spec, generator="maze", args=(rows, cols, loops))
        if len(fields) > 4:
            raise ValueError
        block = parse_size(fields[1]) if len(fields) > 1 else (2, 4)
        aisle = int(fields[2]) if len(fields) > 2 else 1
        docks = int(fields[3]) if len(fields) > 3 else 2
    except ValueError:
        raise LayoutError(f"cannot read generator spec {spec!r}: see `agv map generate --help`") from None
    warehouse_layout(rows, cols, block, aisle, docks, seed=0)
    check_warehouse(rows, cols, block, aisle, docks)
    return LayoutSource(spec, generator="warehouse", args=(rows, cols, block, aisle, docks))


def _mix_source(spec: str, fields: list[str]) -> LayoutSource:
    """``mix:A-B``, or ``mix:A-B:traps`` optionally followed by ``utrap=U`` and/or ``maze=M`` (their shares)."""
    low, _, high = fields[0].partition("-")
    traps = _trap_shares(spec, fields[2:]) if fields[1:2] == ["traps"] else None
    if (len(fields) > 1 and traps is None) or not (low.isdigit() and high.isdigit()):
        raise LayoutError(f"cannot read {spec!r}: the mix takes a side range and optionally 'traps' with the U-trap "
                          "and maze shares, e.g. mix:10-30, mix:10-30:traps or mix:10-30:traps:maze=0.4")
    mixed_layout(int(low), int(high), traps, seed=0)
    return LayoutSource(spec, generator="mix", args=(int(low), int(high), traps))


def _trap_shares(spec: str, fields: list[str]) -> tuple[float, float]:
    """(U-trap, maze) shares from ``utrap=U`` / ``maze=M`` fields, each defaulting to its `TRAP_SHARES` value."""
    shares = dict(zip(("utrap", "maze"), TRAP_SHARES, strict=True))
    for field in fields:
        name, _, value = field.partition("=")
        try:
            if name not in shares:
                raise ValueError
            shares[name] = float(value)  # "" and other non-numbers raise here too
        except ValueError:
            raise LayoutError(f"cannot read {field!r} in {spec!r}: after 'traps' come utrap=SHARE and/or "
                              "maze=SHARE, e.g. mix:10-30:traps:maze=0.4") from None
    return shares["utrap"], shares["maze"]


def with_cell_size(spec: str, cell_size: float | None) -> str:
    """`spec` with its cells `cell_size` metres wide (``SPEC@METRES``); `spec` itself when `cell_size` is None."""
    if cell_size is None:
        return spec
    static, dynamic = split_dynamic(spec)
    return with_dynamic(f"{split_cell_size(static)[0]}@{cell_size:g}", dynamic)


def split_cell_size(spec: str) -> tuple[str, float | None]:
    """``"paper-10@1.5"`` -> ``("paper-10", 1.5)``; a spec without ``@`` (or an existing file whose name has one)
    -> ``(spec, None)``."""
    base, at, tail = spec.rpartition("@")
    if not at or Path(spec).exists():
        return spec, None
    try:
        cell_size = float(tail)
    except ValueError:
        raise LayoutError(f"map spec {spec!r}: the cell size after '@' must be a number of metres, "
                          f"got {tail!r}") from None
    if not 0 < cell_size < float("inf"):
        raise LayoutError(f"map spec {spec!r}: the cell size must be positive, got {tail}")
    return base, cell_size


def resolve(spec: str | Layout | LayoutSource) -> LayoutSource:
    """Turn a map spec (see the module doc), a Layout or a LayoutSource into a LayoutSource."""
    if isinstance(spec, LayoutSource):
        return spec
    if isinstance(spec, Layout):
        return LayoutSource(spec.name or "layout", layouts=(spec,))
    try:
        static, dynamic = split_dynamic(spec)
    except ValueError as exc:
        raise LayoutError(str(exc)) from None
    if dynamic is not None:
        return dataclasses.replace(resolve(static), spec=spec, dynamic=dynamic)
    base, cell_size = split_cell_size(spec)
    if cell_size is None:
        return _resolve(spec)
    source = _resolve(base, cell_size)
    if source.fixed:
        return LayoutSource(spec, layouts=tuple(layout.with_cell_size(cell_size) for layout in source.layouts))
    return LayoutSource(spec, generator=source.generator, args=source.args, cell_size=cell_size)


def _resolve(spec: str, cell_size: float | None = None) -> LayoutSource:
    """`cell_size` goes to the map files' readers: a format whose pixels are finer than a cell (Nav2) merges them
    into cells of that size rather than relabelling them."""
    if spec.split(":")[0] in GENERATORS and ":" in spec:
        return _generator_source(spec)
    if spec in shipped_maps():
        return LayoutSource(spec, layouts=(load_named(spec),))
    path = Path(spec)
    benchmark = None if path.exists() else benchmark_layout(spec)
    if benchmark is not None:
        return LayoutSource(spec, layouts=(benchmark,))
    if path.is_dir():
        files = sorted(f for f in path.iterdir() if f.suffix.lower() in map_suffixes())
        if not files:
            raise LayoutError(f"directory {path} holds no map files ({', '.join('*' + s for s in map_suffixes())})")
        return LayoutSource(spec, layouts=tuple(_read_in_folder(f, cell_size) for f in files))
    if path.exists():
        return LayoutSource(spec, layouts=(read_map(path, cell_size),))
    raise LayoutError(
        f"{spec!r} is not a shipped map ({', '.join(sorted(shipped_maps()))}), a benchmark map "
        "(warehouse-10-20-10-2-1, wfi_warehouse), a file, a directory or a generator spec like random:10x10"
    )


def _read_in_folder(path: Path, cell_size: float | None) -> Layout:
    """A map of a folder, its file named in the error when it is refused (the folder alone does not say which)."""
    try:
        return read_map(path, cell_size)
    except LayoutError as exc:
        if str(path) in str(exc):
            raise
        raise LayoutError(f"{path}: {exc}") from None
