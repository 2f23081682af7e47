"""The channels of a run log: topic names, Foxglove schema names and the JSON schemas of our own records.

Writer, reader, inspection and tests all take names from here, so a topic is spelled in exactly one place.
"""

from __future__ import annotations

import json
from typing import Any

MAP = "/map"
SCENE = "/scene"
TF = "/tf"
POSE = "/agv/pose"
RANGEFINDERS = "/agv/rangefinders"
WHEELS = "/agv/wheels"
STEP = "/rl/step"
EPISODE = "/rl/episode"
CAMERA = "/camera"

WORLD_FRAME = "world"
AGV_FRAME = "agv"

FOXGLOVE_SCHEMAS = {
    MAP: "foxglove.Grid",
    SCENE: "foxglove.SceneUpdate",
    TF: "foxglove.FrameTransform",
    POSE: "foxglove.PoseInFrame",
    RANGEFINDERS: "foxglove.LaserScan",
    CAMERA: "foxglove.CompressedImage",
}
"""Topic -> the exact Foxglove schema name its messages carry (protobuf encoded, as foxglove-sdk writes them)."""

MJCF_MEDIA_TYPE = "application/xml"

_NUMBER = {"type": "number"}
_OPTIONAL_NUMBER = {"type": ["number", "null"]}
_CELL = {"type": "array", "items": {"type": "integer"}, "minItems": 2, "maxItems": 2}


def _vector(n: int, nullable: bool = False) -> dict[str, Any]:
    kind: Any = ["array", "null"] if nullable else "array"
    return {"type": kind, "items": _NUMBER, "minItems": n, "maxItems": n}


JSON_SCHEMAS: dict[str, tuple[str, dict[str, Any]]] = {
    STEP: ("agv_mujoco.Step", {
        "type": "object",
        "properties": {
            "episode": {"type": "integer"},
            "step": {"type": "integer"},
            "state": _vector(6),
            "action": {"type": "integer"},
            "q_values": _vector(4, nullable=True),
            "reward": _NUMBER,
            "terms": {"type": "object", "properties": {k: _NUMBER for k in ("r1", "r2", "r3", "r4", "rho")}},
            "epsilon": _OPTIONAL_NUMBER,
            "tau": _OPTIONAL_NUMBER,
            "terminated": {"type": "boolean"},
            "truncated": {"type": "boolean"},
            "done": {"type": "boolean"},
            "cell": _CELL,
            "blocked": {"type": "boolean"},
            "neighbours": {"type": "object", "description": "sensed values after the move: -1 obstacle, 0 free, 1 goal",
                           "properties": {name: _NUMBER for name in ("up", "down", "left", "right")}},
        },
    }),
    EPISODE: ("agv_mujoco.Episode", {
        "type": "object",
        "properties": {
            "episode": {"type": "integer"},
            "return": _NUMBER,
            "steps": {"type": "integer"},
            "success": {"type": "boolean"},
            "optimal_length": {"type": ["integer", "null"]},
            "collisions": {"type": "integer"},
            "extra": {"type": "object"},
        },
    }),
    WHEELS: ("agv_mujoco.Wheels", {
        "type": "object",
        "properties": {"command": _vector(2), "velocity": _vector(2), "sim_time": _NUMBER},
    }),
}
"""Topic -> (schema name, JSON schema) for the JSON channels; Foxglove's plot and table panels read these."""


def json_schema_bytes(topic: str) -> bytes:
    return json.dumps(JSON_SCHEMAS[topic][1]).encode()
