"""What a world is: something that answers "where am I, what do I sense, what happened when I tried to move".

The MDP (`agv_mujoco.envs.mdp`) turns those answers into states and rewards, so every world that honours this interface
gives the learner the same MDP.  The rule for a blocked move is part of the contract: a move towards a neighbour
that the world *senses* as an obstacle (or outside the map) is not executed and the AGV stays where it is.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from agv_mujoco.maps.layout import Cell, Layout
from agv_mujoco.maps.scan import Scan

Sensed = tuple[int, int, int, int]


MIN_CELL_SIZE = 0.68
"""Metres: the smallest cell the physical AGV turns in place in, 2 x (its 0.308 m turning radius + 0.03 m to the
shelves), rounded up to the centimetre.  The MuJoCo world refuses smaller cells (`worlds.mujoco.builder`, where a
test derives it from agv.xml) and every command's help and error says this number."""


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
        """The cell the AGV is in."""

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
