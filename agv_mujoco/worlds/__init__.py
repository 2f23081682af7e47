"""The worlds an AGV can live in: the instant grid and the MuJoCo warehouse, behind one interface."""

from __future__ import annotations

from typing import Any

from agv_mujoco.maps.dynamic import DynamicConfig
from agv_mujoco.maps.layout import WAIT
from agv_mujoco.worlds.base import MoveResult, Sensed, World
from agv_mujoco.worlds.grid import GridWorld

WORLD_NAMES = ("grid", "mujoco")


def make_world(name: str, dynamic: DynamicConfig | None = None, **options: Any) -> World:
    """A world by name, with the moving obstacles of `dynamic` when given; the MuJoCo world is imported only when
    asked for, so the grid needs no physics stack."""
    if name == "grid":
        unknown = sorted(set(options) - {"pose_error", "heading_error_deg"})
        if unknown:
            raise ValueError(f"the grid world takes pose_error and heading_error_deg, got {unknown}")
        if dynamic is not None:
            if options:
                raise ValueError("the grid's pose error model is not available with moving obstacles")
            from agv_mujoco.worlds.dynamic.grid import DynamicGridWorld

            return DynamicGridWorld(dynamic)
        return GridWorld(**options)
    if name == "mujoco":
        if dynamic is not None:
            from agv_mujoco.worlds.mujoco.movers import DynamicMujocoWorld

            return DynamicMujocoWorld(dynamic, **options)
        from agv_mujoco.worlds.mujoco import MujocoWorld

        return MujocoWorld(**options)
    raise ValueError(f"unknown world {name!r}; choose one of {', '.join(WORLD_NAMES)}")


__all__ = ["WAIT", "WORLD_NAMES", "GridWorld", "MoveResult", "Sensed", "World", "make_world"]
