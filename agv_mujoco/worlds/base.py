"""What a world is: something that answers "where am I, what do I sense, what happened when I tried to move".

The MDP (`agv_mujoco.envs.mdp`) turns those answers into states and rewards, so every world that honours this interface
gives the learner the same MDP.  The rule for a blocked move is part of the contract: a move towards a neighbour
that the world *senses* as an obstacle (or outside the map) is not executed and the AGV stays where it is.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np

from agv_mujoco.maps.layout import Cell, Layout
from agv_mujoco.maps.scan import Scan

Sensed = tuple[int, int, int, int]


MIN_CELL_SIZE = 0.68
"""Metres: the smallest cell the physical AGV turns in place in, 2 x (its 0.308 m turning radius + 0.03 m to the
shelves), rounded up to the centimetre.  The MuJoCo world refuses smaller cells (`worlds.mujoco.builder`, where a
test derives it from agv.xml) and every command's help and error says this number."""

Belief = Literal["ok", "off_map", "in_shelf"]
"""Where the cell of the AGV's pose estimate lies: on a free cell, off the map, or inside a shelf."""
BELIEFS: tuple[str, ...] = ("ok", "off_map", "in_shelf")


def locate(layout: Layout, cell: Cell) -> tuple[Cell, Belief]:
    """The cell an AGV acts on for the cell of its estimate: off the map it is clamped to the nearest map cell
    (the AGV knows the floor's extent, as its memory's arrays do) and flagged "off_map"; inside a shelf it is kept
    and flagged "in_shelf" (a planner without the map cannot tell; the report counts it)."""
    row = min(max(cell[0], 0), layout.rows - 1)
    col = min(max(cell[1], 0), layout.cols - 1)
    if (row, col) != cell:
        return (row, col), "off_map"
    return cell, "ok" if not layout.obstacles[cell] else "in_shelf"


@dataclass(frozen=True)
class MoveResult:
    """The outcome of one action: the AGV's cell afterwards, whether the move was refused, world-specific figures."""

    cell: Cell
    blocked: bool
    details: dict[str, Any] = field(default_factory=dict)


class World(ABC):
    """A world the AGV lives in. `reset` places it at a start cell of a layout; `move` runs one discrete action."""

    name: str = "world"

    @abstractmethod
    def reset(self, layout: Layout, start: Cell, rng: np.random.Generator) -> None:
        """Build or reuse the world for `layout` and put the AGV at `start`, at rest."""

    @property
    @abstractmethod
    def cell(self) -> Cell:
        """The cell the AGV believes it is in: everything it decides on starts here (its memory, Eq. 2, the goal
        test); clamped to the map."""

    @property
    def true_cell(self) -> Cell:
        """The cell the AGV is really in (for the report and the ground-truth logs, never for a decision)."""
        return self.cell

    @property
    def belief(self) -> Belief:
        """Where the estimate's own cell lies (`locate`); "ok" in worlds whose belief is the truth."""
        return "ok"

    @abstractmethod
    def sense(self) -> Sensed:
        """The four neighbour values in action order (up, down, left, right): -1 obstacle/outside, 0 free, 1 goal."""

    @abstractmethod
    def move(self, action: int) -> MoveResult:
        """Try one action (0 up, 1 down, 2 left, 3 right) and report what happened."""

    def scan(self, beams: int, max_range: float) -> Scan:
        """A planar LiDAR sweep of `beams` world-aligned beams (`agv_mujoco.maps.scan.beam_angles`) out to `max_range`
        metres, hitting only physical geometry; the last one stays in `last_scan` for recorders."""
        raise NotImplementedError(f"the {self.name} world has no LiDAR")

    def render(self, width: int, height: int) -> np.ndarray | None:
        """An RGB frame of the world, or None when the world has no picture of its own."""
        return None

    def close(self) -> None:  # noqa: B027 - most worlds hold nothing to release
        """Release what the world holds (renderers, files)."""
