"""Every message of a log checked against its schema, the way a user's tools will read it.

* Foxglove channels: the channel's schema must be one of Foxglove's, its embedded descriptor must define the same
  fields as the official `foxglove-schemas-protobuf` package, and each message must decode with the official class,
  with no unknown fields, and make sense as Foxglove reads it (unit quaternions, a grid whose data fills its rows,
  JPEG bytes behind a "jpeg" image, a 3x3 K and 3x4 P, every frame it names reachable from `world` through the
  log's transforms).
* JSON channels: the embedded JSON schema must itself be valid, and each message must validate against it.
* ROS 2 channels (CDR): the embedded ``ros2msg`` definition must be ROS 2's own for that type, the channel must
  offer QoS profiles that parse as rosbag2 writes them, and each message must deserialise with rosbags; every frame
  named must be reachable from ``map`` through ``/tf`` and ``/tf_static``.

Problems are counted per topic and reason, with the first example, so a log with a systematic fault says so once.
"""

from __future__ import annotations

import importlib
import json
import math
from collections import Counter
from collections.abc import Callable
from typing import Any

import jsonschema
from google.protobuf import descriptor_pb2, descriptor_pool
from google.protobuf.message import DecodeError
from google.protobuf.unknown_fields import UnknownFieldSet
from mcap.records import Channel, Message, Schema

from agv_mujoco.recording.topics import WORLD_FRAME, foxglove_schema

ROOT_FRAMES = (WORLD_FRAME, "map")
"""Where every frame must be reachable from: the Foxglove profile's world frame, the ROS 2 profile's map."""

QOS_KEYS = ("history", "depth", "reliability", "durability", "deadline", "lifespan", "liveliness",
            "liveliness_lease_duration", "avoid_ros_namespace_conventions")
"""What rosbag2 writes for each offered QoS profile."""


def qos_problem(text: str | None) -> str | None:
    """Why a channel's ``offered_qos_profiles`` metadata is not what a ROS 2 player reads, or None."""
    import yaml

    if not text:
        return "no offered_qos_profiles metadata"
    try:
        profiles = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        return f"offered_qos_profiles is not YAML: {exc}"
    if not isinstance(profiles, list) or not profiles:
        return "offered_qos_profiles is not a list of QoS profiles"
    for profile in profiles:
        missing = [k for k in QOS_KEYS if not isinstance(profile, dict) or k not in profile]
        if missing:
            return f"offered_qos_profiles lacks {', '.join(missing)}"
    return None


def official_class(schema_name: str) -> type | None:
    """The message class of `foxglove.X` from the official package, or None when there is no such schema."""
    package, _, short = schema_name.partition(".")
    if package != "foxglove" or not short.isidentifier():
        return None
    try:
        module = importlib.import_module(f"foxglove_schemas_protobuf.{short}_pb2")
    except ImportError:
        return None
    return getattr(module, short, None)


def _fields(descriptor: Any) -> set[tuple[str, int, int]]:
    return {(f.name, f.number, f.type) for f in descriptor.fields}


def _embedded_descriptor(schema: Schema) -> Any:
    files = descriptor_pb2.FileDescriptorSet.FromString(schema.data)
    pool = descriptor_pool.DescriptorPool()
    for file in files.file:
        pool.Add(file)
    return pool.FindMessageTypeByName(schema.name)


def _unit(q: Any) -> bool:
    return abs(math.sqrt(q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w) - 1.0) < 1e-3


def _check_grid(grid: Any) -> str | None:
    if grid.row_stride <= 0 or grid.cell_stride <= 0 or grid.column_count <= 0:
        return "grid with a zero stride or no columns"
    if len(grid.data) % grid.row_stride or grid.cell_stride * grid.column_count > grid.row_stride:
        return "grid data does not fill whole rows"
    if any(f.offset >= grid.cell_stride for f in grid.fields):
        return "grid field outside its cell"
    return None


def _check_image(image: Any) -> str | None:
    if image.format == "jpeg" and not image.data.startswith(b"\xff\xd8"):
        return "image says jpeg but holds no JPEG data"
    return None if image.format else "image without a format"


def _check_calibration(calibration: Any) -> str | None:
    if len(calibration.K) != 9 or len(calibration.P) != 12 or calibration.width <= 0 or calibration.height <= 0:
        return "calibration without a 3x3 K, a 3x4 P and an image size"
    return None


def _check_transforms(message: Any) -> str | None:
    transforms = message.transforms if hasattr(message, "transforms") else [message]
    return None if all(_unit(t.rotation) for t in transforms) else "transform rotation is not a unit quaternion"


def _check_pose(message: Any) -> str | None:
    return None if _unit(message.pose.orientation) else "pose orientation is not a unit quaternion"


def _check_scan(scan: Any) -> str | None:
    return None if len(scan.ranges) else "laser scan with no ranges"


SEMANTIC_CHECKS: dict[str, Callable[[Any], str | None]] = {
    "foxglove.Grid": _check_grid,
    "foxglove.CompressedImage": _check_image,
    "foxglove.CameraCalibration": _check_calibration,
    "foxglove.FrameTransform": _check_transforms,
    "foxglove.FrameTransforms": _check_transforms,
    "foxglove.PoseInFrame": _check_pose,
    "foxglove.LaserScan": _check_scan,
}


def _frames_named(message: Any) -> set[str]:
    frames = set()
    if getattr(message, "frame_id", ""):
        frames.add(message.frame_id)
    for entity in getattr(message, "entities", ()):
        frames.add(entity.frame_id)
    return frames


class MessageValidator:
    """Feed it every message of a pass (`add`); `problems()` then lists what does not hold."""

    def __init__(self, schemas: dict[int, Schema], channels: dict[int, Channel]) -> None:
        self._schemas, self._channels = schemas, channels
        self._decoders: dict[int, Callable[[bytes], str | None] | None] = {}
        self._faults: Counter[tuple[str, str]] = Counter()
        self._examples: dict[tuple[str, str], str] = {}
        self._frames_named: dict[str, str] = {}
        self._edges: set[tuple[str, str]] = set()
        self.checked = 0

    def add(self, message: Message) -> None:
        channel = self._channels.get(message.channel_id)
        if channel is None:
            return  # counted by `inspection.Tally`
        decode = self._decoders.get(channel.id)
        if channel.id not in self._decoders:
            decode = self._decoders[channel.id] = self._decoder(channel)
        if decode is None:
            return
        self.checked += 1
        fault = decode(message.data)
        if fault is not None:
            self._fault(channel.topic, fault)

    def _fault(self, topic: str, reason: str, example: str = "") -> None:
        key = (topic, reason.split(":")[0])
        self._faults[key] += 1
        self._examples.setdefault(key, reason)

    def _decoder(self, channel: Channel) -> Callable[[bytes], str | None] | None:
        schema = self._schemas.get(channel.schema_id)
        if schema is None:
            self._fault(channel.topic, "channel without a schema")
            return None
        if channel.message_encoding == "cdr":
            return self._cdr_decoder(channel, schema)
        expected = foxglove_schema(channel.topic)
        if channel.message_encoding == "protobuf":
            return self._protobuf_decoder(channel, schema, expected)
        if channel.message_encoding == "json":
            if expected is not None:
                self._fault(channel.topic, f"JSON channel where Foxglove expects {expected}")
            return self._json_decoder(channel, schema)
        self._fault(channel.topic, f"unknown message encoding {channel.message_encoding!r}")
        return None

    def _protobuf_decoder(self, channel: Channel, schema: Schema, expected: str | None):
        if expected is not None and schema.name != expected:
            self._fault(channel.topic, f"schema {schema.name!r}, Foxglove expects {expected!r}")
        cls = official_class(schema.name)
        if cls is None:
            self._fault(channel.topic, f"{schema.name!r} is not a Foxglove schema")
            return None
        try:
            embedded = _embedded_descriptor(schema)
        except Exception as exc:  # a descriptor that does not parse or does not define its own message
            self._fault(channel.topic, f"embedded descriptor unreadable: {exc}")
            return None
        if _fields(embedded) != _fields(cls.DESCRIPTOR):
            self._fault(channel.topic, f"embedded {schema.name} differs from the official schema")
        semantic = SEMANTIC_CHECKS.get(schema.name)
        topic = channel.topic

        def decode(data: bytes) -> str | None:
            try:
                message = cls.FromString(data)
            except DecodeError as exc:
                return f"does not decode as {schema.name}: {exc}"
            if len(UnknownFieldSet(message)):
                return f"fields unknown to {schema.name}"
            for frame in _frames_named(message):
                self._frames_named.setdefault(frame, topic)
            for t in getattr(message, "transforms", [message] if schema.name == "foxglove.FrameTransform" else []):
                self._edges.add((t.parent_frame_id, t.child_frame_id))
            return None if semantic is None else semantic(message)

        return decode

    def _cdr_decoder(self, channel: Channel, schema: Schema):
        """A ROS 2 channel: a ros2msg schema equal to the bundled ROS 2 definition, offered QoS that parses as
        rosbag2's YAML, and every message deserialised by rosbags (its frames and transforms noted)."""
        from agv_mujoco.recording.ros2_log import message_definition, typestore

        store, topic = typestore(), channel.topic
        if schema.encoding != "ros2msg":
            self._fault(topic, f"ROS 2 channel with a {schema.encoding!r} schema")
            return None
        try:
            bundled = message_definition(schema.name)
        except Exception:  # rosbags raises its own TypesysError for a type it does not know
            self._fault(topic, f"{schema.name!r} is not a ROS 2 message type")
            return None
        if bundled != schema.data:
            self._fault(topic, f"embedded {schema.name} definition differs from ROS 2's")
        qos_fault = qos_problem(channel.metadata.get("offered_qos_profiles"))
        if qos_fault is not None:
            self._fault(topic, qos_fault)
        name = schema.name

        def decode(data: bytes) -> str | None:
            try:
                message = store.deserialize_cdr(data, name)
            except Exception as exc:  # rosbags' deserialisers raise struct, index and value errors alike
                return f"does not deserialise as {name}: {type(exc).__name__}: {exc}"
            frame = getattr(getattr(message, "header", None), "frame_id", "")
            if frame:
                self._frames_named.setdefault(frame, topic)
            for stamped in getattr(message, "transforms", []):
                self._edges.add((stamped.header.frame_id, stamped.child_frame_id))
                if not _unit(stamped.transform.rotation):
                    return "transform rotation is not a unit quaternion"
            return None

        return decode

    def _json_decoder(self, channel: Channel, schema: Schema):
        if schema.encoding != "jsonschema":
            self._fault(channel.topic, f"JSON channel with a {schema.encoding!r} schema")
            return None
        try:
            document = json.loads(schema.data)
            validator_class = jsonschema.validators.validator_for(document)
            validator_class.check_schema(document)
        except (ValueError, jsonschema.SchemaError) as exc:
            self._fault(channel.topic, f"invalid JSON schema: {exc}")
            return None
        validator = validator_class(document)

        def decode(data: bytes) -> str | None:
            try:
                record = json.loads(data)
            except (ValueError, UnicodeDecodeError):
                return "not JSON"
            error = jsonschema.exceptions.best_match(validator.iter_errors(record))
            if error is None:
                return None
            where = "/".join(str(p) for p in error.absolute_path) or "record"
            return f"fails {schema.name}: {where}: {error.message}"

        return decode

    def problems(self) -> list[str]:
        out = []
        for (topic, _), count in sorted(self._faults.items()):
            example = self._examples[(topic, _)]
            out.append(f"{topic}: {count} message(s): {example}" if count > 1 else f"{topic}: {example}")
        reachable, frontier = set(ROOT_FRAMES), list(ROOT_FRAMES)
        children: dict[str, list[str]] = {}
        for parent, child in self._edges:
            children.setdefault(parent, []).append(child)
        while frontier:
            for child in children.get(frontier.pop(), []):
                if child not in reachable:
                    reachable.add(child)
                    frontier.append(child)
        for frame, topic in sorted(self._frames_named.items()):
            if frame not in reachable:
                out.append(f"{topic}: frame {frame!r} has no transform from {' or '.join(map(repr, ROOT_FRAMES))}")
        return out
