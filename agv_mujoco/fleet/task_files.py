"""Task files: a fleet's starts and goal lists in one JSON file, so `agv fleet --task-file` runs any benchmark's tasks.

    {"format": "agv-fleet-tasks", "version": 1, "source": "POGEMA 1.4 lifelong, wfi_warehouse, seed 0",
     "map": "wfi_warehouse", "shape": [33, 46],
     "starts": [[r, c], ...],                 one cell per AGV
     "goals": [[[r, c], [r, c], ...], ...]}   one list per AGV, handed out in turn (cycling when it runs out)

Cells are ``[row, col]``.  ``map`` is the map spec the tasks were made for (informational: a run names its own
map, and the file's cells are checked against it); ``shape`` must match that map.  `agv bench fleet --write-tasks`
writes the files of a suite; anything else that can say where AGVs start and where they go next (a POGEMA
scenario's ``agents_xy``/``targets_xy``, a League of Robot Runners ``.agents``/``.tasks`` pair expanded round-robin)
fits the same shape.  Files are written atomically and sorted the same way every time, so the same tasks give the
same bytes.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from agv_mujoco.core.atomic import atomic_write_text
from agv_mujoco.fleet.tasks import GoalSequences

FORMAT = "agv-fleet-tasks"
VERSION = 1


class TaskFileError(ValueError):
    """A task file that cannot be used, with what is wrong in it."""


def tasks_document(tasks: GoalSequences, shape: tuple[int, int], map_spec: str) -> dict:
    cols = shape[1]

    def cell(flat: int) -> list[int]:
        return list(divmod(int(flat), cols))

    return {"format": FORMAT, "version": VERSION, "source": tasks.source, "map": map_spec, "shape": list(shape),
            "starts": [cell(c) for c in tasks.starts.tolist()],
            "goals": [[cell(g) for g in goals] for goals in tasks.sequences]}


def write_task_file(path: str | Path, tasks: GoalSequences, shape: tuple[int, int], map_spec: str) -> None:
    """One AGV per line of the lists, so a diff of two files shows which AGV's tasks differ."""
    doc = tasks_document(tasks, shape, map_spec)
    head = {k: v for k, v in doc.items() if k not in ("starts", "goals")}
    lines = [json.dumps(head)[:-1] + ","]
    lines.append(' "starts": [' + ", ".join(json.dumps(s) for s in doc["starts"]) + "],")
    lines.append(' "goals": [')
    lines.append(",\n".join("  " + json.dumps(goals) for goals in doc["goals"]))
    lines.append(" ]}")
    atomic_write_text(path, "\n".join(lines) + "\n")


def read_task_file(path: str | Path, shape: tuple[int, int]) -> GoalSequences:
    """The tasks of `path` for a map of `shape`; a TaskFileError naming the problem."""
    path = Path(path)
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError) as exc:
        raise TaskFileError(f"cannot read {path}: {exc}") from None
    except json.JSONDecodeError as exc:
        raise TaskFileError(f"{path} is not JSON: {exc}") from None
    if not isinstance(doc, dict) or doc.get("format") != FORMAT or doc.get("version") != VERSION:
        raise TaskFileError(f"{path} is not an {FORMAT} version {VERSION} file")
    if list(doc.get("shape", [])) != list(shape):
        raise TaskFileError(f"{path} was made for a {doc.get('shape')} map, this map is {list(shape)}")
    rows, cols = shape

    def flat(cell: object, what: str) -> int:
        if (not isinstance(cell, list) or len(cell) != 2 or not all(isinstance(v, int) for v in cell)
                or not (0 <= cell[0] < rows and 0 <= cell[1] < cols)):
            raise TaskFileError(f"{path}: {what} {cell!r} is not a [row, col] cell of the {rows}x{cols} map")
        return cell[0] * cols + cell[1]

    starts, goals = doc.get("starts"), doc.get("goals")
    if not isinstance(starts, list) or not isinstance(goals, list) or len(starts) != len(goals) or not starts:
        raise TaskFileError(f"{path}: 'starts' and 'goals' must be lists with one entry per AGV")
    try:
        return GoalSequences(np.array([flat(s, f"AGV {i}'s start") for i, s in enumerate(starts)]),
                             [[flat(g, f"AGV {i}'s goal") for g in (seq if isinstance(seq, list) else [None])]
                              for i, seq in enumerate(goals)], str(doc.get("source", path.name)))
    except ValueError as exc:
        if isinstance(exc, TaskFileError):
            raise
        raise TaskFileError(f"{path}: {exc}") from None
