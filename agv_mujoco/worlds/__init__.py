"""The worlds an AGV can live in: the instant grid and the MuJoCo warehouse, behind one interface."""

from __future__ import annotations

from typing import Any

from agv_mujoco.worlds.base import MoveResult, Sensed, World
from agv_mujoco.worlds.grid import GridWorld

WORLD_NAMES = ("grid", "mujoco")


def make_world(name: str, **options: Any) -> World:
    """A world by name; the MuJoCo world is imported only when asked for, so the grid needs no physics stack."""
    if name == "grid":
        if options:
            raise ValueError(f"the grid world takes no options, got {sorted(options)}")
        return GridWorld()
    if name == "mujoco":
        from agv_mujoco.worlds.mujoco import MujocoWorld

        return MujocoWorld(**options)
    raise ValueError(f"unknown world {name!r}; choose one of {', '.join(WORLD_NAMES)}")


__all__ = ["WORLD_NAMES", "GridWorld", "MoveResult", "Sensed", "World", "make_world"]
