"""Warehouse layouts: the occupancy grid, start, goal and cell size, and their text format.

A `Layout` is the single description of a map that both worlds (the instant grid and the MuJoCo warehouse) are built
from, so it validates everything once, here, and raises `LayoutError` with the line and column of the problem.

Cell values follow the paper (Section 2.1): obstacle -1, free 0, goal 1.  Cells are ``(row, col)``, row 0 at the top.

Text format (one line per row): ``#`` obstacle or shelf, ``.`` free, ``S`` start, ``G`` goal.  Blank lines at the
end of a file and ``\\r`` line endings are tolerated; anything else is an error.  An optional first line
``cell_size: 1.5`` gives the side of a cell in metres (1 m without it, so files without the header keep their
meaning); an explicit cell size passed by the caller (``--cell-size``) wins over it.  Line numbers in errors are
the file's, header included.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from agv_mujoco.core.atomic import atomic_write_text
from agv_mujoco.maps.planning import Cell, reachable

OBSTACLE = -1
FREE = 0
GOAL = 1

MIN_SIDE = 2
MAX_SIDE = 1024
"""Map sides outside [MIN_SIDE, MAX_SIDE] cells are rejected: smaller maps have no room for a task.  The field's
benchmark maps reach 340 columns (MovingAI's ``warehouse-20-40-10-2-2``) and the League of Robot Runners' up to 500;
1024 holds them all.  Grid fleets run on maps that large; a MuJoCo world of one is possible but slow to build."""

ACTION_NAMES = ("up", "down", "left", "right")
"""The four moves of the MDP in action order (0..3), the order of `agv_mujoco.maps.planning.ACTION_DELTAS`."""
N_ACTIONS = len(ACTION_NAMES)
WAIT = N_ACTIONS
"""A fifth action, stand still for one step: a fleet's AGVs (`agv_mujoco.fleet`) and an AGV among moving obstacles
(`agv_mujoco.worlds.dynamic`) take it; the paper's MDP has the four moves."""


def action_names(n_actions: int) -> tuple[str, ...]:
    """The name of each output of a network with `n_actions` outputs: the four moves, and "wait" as a fifth."""
    return ACTION_NAMES if n_actions == N_ACTIONS else (*ACTION_NAMES, "wait")

CELL_SIZE_HEADER = "cell_size:"
"""The optional first line of a map file: ``cell_size: <metres>``."""
DEFAULT_CELL_SIZE = 1.0


class LayoutError(ValueError):
    """A map that cannot be used, with the 1-based line and column of the problem when it has one."""

    def __init__(self, message: str, line: int | None = None, column: int | None = None):
        self.message = message
        self.line = line
        self.column = column
        where = ""
        if line is not None:
            where = f"line {line}" + (f", column {column}" if column is not None else "") + ": "
        super().__init__(where + message)


@dataclass(frozen=True, eq=False)
class Layout:
    """An occupancy grid (True = obstacle), a start and a goal cell, and the physical side of one cell in metres."""

    obstacles: np.ndarray
    start: Cell
    goal: Cell
    cell_size: float = 1.0
    name: str = field(default="", compare=False)

    def __post_init__(self) -> None:
        grid = np.asarray(self.obstacles, dtype=bool)
        if grid.ndim != 2:
            raise LayoutError(f"the obstacle grid must be 2-D, got shape {grid.shape}")
        rows, cols = grid.shape
        for side, label in ((rows, "rows"), (cols, "columns")):
            if not MIN_SIDE <= side <= MAX_SIDE:
                raise LayoutError(f"{side} {label} is outside the supported {MIN_SIDE}..{MAX_SIDE}")
        grid.setflags(write=False)
        object.__setattr__(self, "obstacles", grid)
        # Kept as plain ints: `inside` runs at every step of every env, and reading them off the array's shape
        # through two properties cost ~0.6 us a call, ~4 % of a grid step (scripts/bench/bench_grid.py).
        object.__setattr__(self, "_shape", (rows, cols))
        object.__setattr__(self, "start", (int(self.start[0]), int(self.start[1])))
        object.__setattr__(self, "goal", (int(self.goal[0]), int(self.goal[1])))
        if not self.cell_size > 0:
            raise LayoutError(f"cell size must be positive, got {self.cell_size}")
        for cell, label in ((self.start, "start"), (self.goal, "goal")):
            if not self.inside(cell):
                raise LayoutError(f"{label} {cell} is outside the {rows}x{cols} map")
            if grid[cell]:
                raise LayoutError(f"{label} is on an obstacle", line=cell[0] + 1, column=cell[1] + 1)
        if self.start == self.goal:
            raise LayoutError("start and goal are the same cell", line=self.start[0] + 1, column=self.start[1] + 1)
        if not reachable(grid, self.start, self.goal):
            raise LayoutError("goal is unreachable from start", line=self.goal[0] + 1, column=self.goal[1] + 1)

    def __eq__(self, other: object) -> bool:
        """Same map and task; the name is a label, not part of the map."""
        if not isinstance(other, Layout):
            return NotImplemented
        return (self.start, self.goal, self.cell_size) == (other.start, other.goal, other.cell_size) and bool(
            np.array_equal(self.obstacles, other.obstacles)
        )

    def __hash__(self) -> int:
        return hash((self.obstacles.shape, self.obstacles.tobytes(), self.start, self.goal, self.cell_size))

    @property
    def rows(self) -> int:
        return self._shape[0]

    @property
    def cols(self) -> int:
        return self._shape[1]

    @property
    def shape(self) -> tuple[int, int]:
        return self._shape

    def inside(self, cell: Cell) -> bool:
        rows, cols = self._shape
        return 0 <= cell[0] < rows and 0 <= cell[1] < cols

    def value(self, cell: Cell) -> int:
        """The paper's M(n): -1 for an obstacle or outside the map, 1 for the goal, 0 for a free cell."""
        if not self.inside(cell) or self.obstacles[cell]:
            return OBSTACLE
        return GOAL if cell == self.goal else FREE

    def centre(self, cell: Cell) -> tuple[float, float]:
        """World (x, y) of a cell's centre in metres: x grows with the column, y upward against the row."""
        s = self.cell_size
        return (cell[1] + 0.5) * s, (self.rows - cell[0] - 0.5) * s

    def is_free(self, cell: Cell) -> bool:
        return self.inside(cell) and not self.obstacles[cell]

    def free_cells(self) -> list[Cell]:
        return [(int(r), int(c)) for r, c in zip(*np.nonzero(~self.obstacles), strict=True)]

    @property
    def density(self) -> float:
        return float(self.obstacles.mean())

    def with_task(self, start: Cell, goal: Cell) -> Layout:
        """The same map with another start and goal (validated like any layout)."""
        return Layout(self.obstacles, start, goal, self.cell_size, self.name)

    def with_cell_size(self, cell_size: float) -> Layout:
        """The same map and task with cells `cell_size` metres wide."""
        return Layout(self.obstacles, self.start, self.goal, cell_size, self.name)

    def values(self) -> np.ndarray:
        """The paper's state map: -1 obstacle, 0 free, 1 goal, as an int8 array."""
        out = np.where(self.obstacles, OBSTACLE, FREE).astype(np.int8)
        out[self.goal] = GOAL
        return out

    def to_text(self) -> str:
        """The text format; the ``cell_size:`` header only when the cell is not the default 1 m, so a map written
        from an old file reads back byte for byte."""
        chars = np.where(self.obstacles, "#", ".").astype("<U1")
        chars[self.start] = "S"
        chars[self.goal] = "G"
        header = "" if self.cell_size == DEFAULT_CELL_SIZE else f"{CELL_SIZE_HEADER} {self.cell_size:g}\n"
        return header + "\n".join("".join(row) for row in chars) + "\n"

    def save(self, path: str | Path) -> None:
        atomic_write_text(path, self.to_text())

    @classmethod
    def from_text(cls, text: str, cell_size: float | None = None, name: str = "") -> Layout:
        """Parse the text format; `cell_size` (m), when given, overrides the file's header."""
        lines = text.replace("\r\n", "\n").replace("\r", "\n").split("\n")
        while lines and lines[-1].strip() == "":
            lines.pop()
        header_size, offset = None, 0
        if lines and lines[0].startswith(CELL_SIZE_HEADER):
            header_size, offset = _header_cell_size(lines.pop(0)), 1
        if not lines:
            raise LayoutError("the map is empty")
        try:
            size = cell_size if cell_size is not None else header_size
            return cls._from_rows(lines, DEFAULT_CELL_SIZE if size is None else size, name)
        except LayoutError as exc:
            if exc.line is None or not offset:
                raise
            raise LayoutError(exc.message, line=exc.line + offset, column=exc.column) from None

    @classmethod
    def _from_rows(cls, lines: list[str], cell_size: float, name: str) -> Layout:
        width = len(lines[0])
        if width == 0:
            raise LayoutError("the first row is empty", line=1)
        starts: list[Cell] = []
        goals: list[Cell] = []
        grid = np.zeros((len(lines), width), dtype=bool)
        for r, line in enumerate(lines):
            if len(line) != width:
                raise LayoutError(f"row has {len(line)} cells, the first row has {width}", line=r + 1,
                                  column=min(len(line), width) + 1)
            for c, ch in enumerate(line):
                if ch == "#":
                    grid[r, c] = True
                elif ch == "S":
                    starts.append((r, c))
                elif ch == "G":
                    goals.append((r, c))
                elif ch != ".":
                    raise LayoutError(f"unknown character {ch!r} (use # . S G)", line=r + 1, column=c + 1)
        for found, label, char in ((starts, "start", "S"), (goals, "goal", "G")):
            if not found:
                raise LayoutError(f"no {label} ({char}) in the map")
            if len(found) > 1:
                r, c = found[1]
                raise LayoutError(f"more than one {label} ({char})", line=r + 1, column=c + 1)
        return cls(grid, starts[0], goals[0], cell_size, name)

    @classmethod
    def load(cls, path: str | Path, cell_size: float | None = None) -> Layout:
        path = Path(path)
        return cls.from_text(read_map_text(path), cell_size, name=path.stem)


def read_map_text(path: Path) -> str:
    """The text of a map file; a LayoutError that names the file when it is missing, a folder or not text."""
    try:
        return path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise LayoutError(f"no such map file: {path}") from None
    except IsADirectoryError:
        raise LayoutError(f"{path} is a directory, not a map file") from None
    except UnicodeDecodeError:
        raise LayoutError(f"{path} is not a text map file") from None
    except OSError as exc:
        raise LayoutError(f"cannot read {path}: {exc.strerror}") from None


def _header_cell_size(line: str) -> float:
    """The metres of a ``cell_size: 1.5`` header line; a LayoutError naming line 1 otherwise."""
    text = line[len(CELL_SIZE_HEADER):].strip()
    try:
        value = float(text)
    except ValueError:
        raise LayoutError(f"cell size must be a number of metres, got {text!r}", line=1) from None
    if not 0 < value < float("inf"):
        raise LayoutError(f"cell size must be positive, got {text}", line=1)
    return value
