"""The channels of a run log: topic and frame names, the Foxglove schema each topic carries, and the JSON schemas of
our own records.

Writer, reader, inspection, the layout and tests all take names from here, so a topic is spelled in exactly one
place.  What belongs to one AGV in one world lives under an `AgvNamespace`: a plain run uses the root namespace
(`/tf`, `/agv/pose`, frame `agv`); a transfer log puts each world under its own prefix (`/grid/tf`,
`/mujoco/agv/pose`, frames `grid/agv` and `mujoco/agv`) so both episodes overlay on the one map; a fleet gives each
AGV its own name (`/agv3/pose`, frame `agv3`).  The map, the scene, the RL records and the camera are shared.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from functools import cached_property
from typing import Any

from agv_mujoco.maps.layout import ACTION_NAMES

MAP = "/map"
SCENE = "/scene"
STEP = "/rl/step"
EPISODE = "/rl/episode"
CAMERA = "/camera"
CAMERA_CALIBRATION = "/camera/calibration"
CAMERA_TF = "/camera/tf"
OBSTACLES = "/obstacles"
"""The moving obstacles (people, forklifts) of a world that has them, with every pose."""

WORLD_FRAME = "world"
CAMERA_FRAME = "camera"
LIDAR = "lidar"
"""Name of the LiDAR's frame under its AGV's frame (`agv/lidar`)."""


@dataclass(frozen=True)
class AgvNamespace:
    """Topic and frame names of one AGV in one world.

    `world` is "" for a single-world log, else the world's name ("grid", "mujoco"); `agv` the AGV's name ("agv";
    a fleet numbers them).  Names are computed once per namespace: the recorder asks for them at every sample.
    """

    world: str = ""
    agv: str = "agv"

    @cached_property
    def prefix(self) -> str:
        return f"/{self.world}" if self.world else ""

    @cached_property
    def frame(self) -> str:
        return f"{self.world}/{self.agv}" if self.world else self.agv

    @cached_property
    def tf(self) -> str:
        """The moving world -> AGV transform and the AGV's static sensor frames (`foxglove.FrameTransform`)."""
        return f"{self.prefix}/tf"

    def topic(self, name: str) -> str:
        return f"{self.prefix}/{self.agv}/{name}"

    @cached_property
    def pose(self) -> str:
        return self.topic("pose")

    @cached_property
    def rays(self) -> str:
        return self.topic("rangefinders")

    @cached_property
    def lidar(self) -> str:
        return self.topic(LIDAR)

    @cached_property
    def wheels(self) -> str:
        return self.topic("wheels")

    @cached_property
    def path(self) -> str:
        return self.topic("path")

    def sensor_frame(self, sensor: str) -> str:
        return f"{self.frame}/{sensor}"


ROOT = AgvNamespace()

FOXGLOVE_SCHEMA_BY_SUFFIX = (
    ("/camera/calibration", "foxglove.CameraCalibration"),
    ("/camera/tf", "foxglove.FrameTransform"),
    ("/camera", "foxglove.CompressedImage"),
    ("/map", "foxglove.Grid"),
    ("/scene", "foxglove.SceneUpdate"),
    ("/obstacles", "foxglove.SceneUpdate"),
    ("/tf", "foxglove.FrameTransform"),
    ("/pose", "foxglove.PoseInFrame"),
    ("/rangefinders", "foxglove.SceneUpdate"),
    ("/path", "foxglove.SceneUpdate"),
    ("/lidar", "foxglove.LaserScan"),
)
"""Topic ending -> the Foxglove schema its messages carry (protobuf, as foxglove-sdk writes them); first match wins."""


def foxglove_schema(topic: str) -> str | None:
    """The Foxglove schema a topic of ours must carry, or None for a JSON topic."""
    return next((schema for suffix, schema in FOXGLOVE_SCHEMA_BY_SUFFIX if topic.endswith(suffix)), None)


MJCF_MEDIA_TYPE = "application/xml"

STEP_SCHEMA = "agv_mujoco.Step"
EPISODE_SCHEMA = "agv_mujoco.Episode"
WHEELS_SCHEMA = "agv_mujoco.Wheels"

_NUMBER = {"type": "number"}
_OPTIONAL_NUMBER = {"type": ["number", "null"]}
_CELL = {"type": "array", "items": {"type": "integer"}, "minItems": 2, "maxItems": 2}
_TERMS = ("r1", "r2", "r3", "r4", "rho")


def _vector(n: int, nullable: bool = False, description: str | None = None) -> dict[str, Any]:
    kind: Any = ["array", "null"] if nullable else "array"
    out: dict[str, Any] = {"type": kind, "items": _NUMBER, "minItems": n, "maxItems": n}
    if description:
        out["description"] = description
    return out


def _record(properties: dict[str, Any], strict: bool = True) -> dict[str, Any]:
    """An object schema that requires every listed key; `strict` also rejects keys it does not list."""
    return {"$schema": "https://json-schema.org/draft/2020-12/schema", "type": "object", "properties": properties,
            "required": list(properties), "additionalProperties": not strict}


def step_schema(state_dim: int, observation: str = "paper") -> dict[str, Any]:
    """The JSON schema of a `/rl/step` record for a run whose observation has `state_dim` values of kind
    `observation` (the MDP's observation settings, e.g. "paper" or "paper+offset")."""
    return _record({
        "episode": {"type": "integer"},
        "step": {"type": "integer"},
        "state": _vector(state_dim, description=f"the {observation} observation the action was chosen from"),
        "action": {"type": "integer", "minimum": 0, "maximum": 3, "description": "0 up, 1 down, 2 left, 3 right"},
        "q_values": _vector(4, nullable=True),
        "reward": _NUMBER,
        "terms": _record({k: _NUMBER for k in _TERMS}),
        "epsilon": _OPTIONAL_NUMBER,
        "tau": _OPTIONAL_NUMBER,
        "terminated": {"type": "boolean"},
        "truncated": {"type": "boolean"},
        "done": {"type": "boolean"},
        "cell": _CELL,
        "blocked": {"type": "boolean"},
        "neighbours": {**_record({name: _NUMBER for name in ACTION_NAMES}),
                       "description": "sensed values after the move: -1 obstacle, 0 free, 1 goal"},
    })


EPISODE_JSON_SCHEMA = _record({
    "episode": {"type": "integer"},
    "return": _NUMBER,
    "steps": {"type": "integer", "minimum": 0},
    "success": {"type": "boolean"},
    "optimal_length": {"type": ["integer", "null"]},
    "collisions": {"type": "integer", "minimum": 0},
    "extra": {"type": "object", "description": "what the loop adds: epsilon and tau in training, contacts in "
                                               "rendering, world and task in a transfer"},
})

WHEELS_JSON_SCHEMA = _record({"command": _vector(2), "velocity": _vector(2), "sim_time": _NUMBER})


def schema_bytes(schema: dict[str, Any]) -> bytes:
    return json.dumps(schema).encode()
