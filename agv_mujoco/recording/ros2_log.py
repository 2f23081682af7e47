"""A ROS 2 bag as one MCAP file, in the MCAP registry's ``ros2`` profile, that ``ros2 bag play -s mcap FILE`` replays.

* Messages are serialised to CDR by `rosbags` (its typestore: ROS 2 Humble's message definitions, the same as
  Jazzy's for every type written here) and each channel's schema is the type's ``ros2msg`` definition as rosbags
  generates it (``pkg/msg/Type`` with its dependencies appended after lines of 80 ``=``).  The serialisers are
  rosbags' own generated ones, fetched once per type (`encoder`) rather than looked up by name at every message,
  and a message the recorder changes in place and writes again at every sample is serialised into a buffer of its
  own (`Reserialised`): at ~900 messages per physical episode, the lookups and allocations cost as much as the
  serialisation (scripts/bench/bench_mcap.py).
* Every channel carries ``offered_qos_profiles`` metadata, YAML as rosbag2 writes it for bag version 8 (enum values
  as integers, which Humble's and later players all read), and the file holds the ``rosbag2`` metadata record
  (bag version, distribution, topics with their QoS), so a player knows which version it reads.
* The container is written by foxglove-sdk's MCAP writer (Rust; with the ``ros2`` header profile) through
  `mcap_file.McapFile`, the write path of the Foxglove profile and the fleet's log: a failing disk is one
  `WriteError` naming the log, `close` finishes the file with signals held back.  (The `mcap` library's
  pure-Python writer cost as much again as serialising the messages: scripts/bench/bench_mcap.py.)  Chunks close
  at every `flush` (the recorder flushes at each episode end, so a killed run keeps every finished episode and
  ``agv inspect --salvage`` recovers them); attachments and metadata records work as in the Foxglove profile.
"""

from __future__ import annotations

import functools
import json
import struct
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime
from rosbags.rosbag2.metadata import dump_qos_v8
from rosbags.typesys import Stores, get_typestore

PROFILE = "ros2"
ROS_DISTRO = "humble"
BAG_VERSION = 8
"""rosbag2's bag version whose QoS YAML holds integers (versions 9 and later write names)."""
CHUNK_SIZE = 4 * 1024 * 1024
"""Chunks close at every flush (each episode end) or at this size, whichever comes first."""


@functools.cache
def typestore() -> Any:
    """The message types (rosbags' bundled ROS 2 Humble definitions)."""
    return get_typestore(Stores.ROS2_HUMBLE)


def _qos(reliability: QosReliability, durability: QosDurability, depth: int) -> Qos:
    never = QosTime(0, 0)  # rclcpp's defaults: no deadline, lifespan or lease
    return Qos(QosHistory.KEEP_LAST, depth, reliability, durability, never, never, QosLiveliness.AUTOMATIC, never,
               False)


RELIABLE = _qos(QosReliability.RELIABLE, QosDurability.VOLATILE, 10)
"""rclcpp's default publisher QoS (odometry, commands, plans, RL records)."""
LATCHED = _qos(QosReliability.RELIABLE, QosDurability.TRANSIENT_LOCAL, 1)
"""What the Nav2 map server and tf2's static broadcaster offer: a late subscriber still gets the last message."""
TF = _qos(QosReliability.RELIABLE, QosDurability.VOLATILE, 100)
"""tf2's transform broadcaster."""
SENSOR = _qos(QosReliability.BEST_EFFORT, QosDurability.VOLATILE, 5)
"""rclcpp's sensor-data QoS (scans, images): what Nav2 and rviz2 subscribe with."""
CLOCK = _qos(QosReliability.BEST_EFFORT, QosDurability.VOLATILE, 1)
"""rclcpp's clock QoS."""


@functools.cache
def qos_yaml(profiles: tuple[Qos, ...]) -> str:
    """`offered_qos_profiles` as rosbag2 writes it for `BAG_VERSION` (rosbags' own serialiser; ~1 ms of YAML, so
    once per profile)."""
    import yaml

    dumped = dump_qos_v8(list(profiles))
    return dumped if isinstance(dumped, str) else yaml.safe_dump(dumped, default_flow_style=False).strip()


class _Msgdefs(dict):
    """A store's message definitions by type name, each fetched from the store once."""

    def __init__(self, store: Any) -> None:
        super().__init__()
        self._store = store

    def __missing__(self, msgtype: str) -> Any:
        definition = self[msgtype] = self._store.get_msgdef(msgtype)
        return definition


class _Types:
    """rosbags' `Typestore` protocol over `typestore()`, for its generated serialisers, which fetch the definition
    of every nested type at every call (an Odometry: eight) through `get_msgdef`: here a plain dict lookup instead of
    the store's method, which cost 15 % of serialising a pose sample."""

    def __init__(self, store: Any) -> None:
        self.fielddefs, self.max_sequence_length = store.fielddefs, store.max_sequence_length
        self.get_msgdef = _Msgdefs(store).__getitem__


@functools.cache
def _types() -> _Types:
    return _Types(typestore())


@functools.cache
def encoder(msgtype: str) -> Callable[[Any], bytes]:
    """The CDR serialiser of `msgtype`: rosbags' generated size and serialise functions, fetched once; the same
    bytes as ``typestore().serialize_cdr(message, msgtype)`` little-endian."""
    definition, types = _types().get_msgdef(msgtype), _types()
    size_of, serialise = definition.getsize_cdr, definition.serialize_cdr_le

    def encode(message: Any) -> bytes:
        raw = bytearray(4 + size_of(0, message, types))
        raw[1] = 1  # the encapsulation header: plain CDR, little-endian
        serialise(memoryview(raw)[4:], 0, message, types)
        return bytes(raw)

    return encode


class Reserialised:
    """A message the recorder changes in place and writes again and again (an AGV's pose messages at every sample, a
    rangefinder's one-beam scan), serialised by rosbags' generated serialiser into a buffer of its own, sized once:
    its strings and sequences must keep their lengths, which `__call__` checks (the serialiser would not end where
    the buffer does)."""

    def __init__(self, message: Any, msgtype: str) -> None:
        self.message, self.msgtype = message, msgtype
        self._types = _types()
        definition = self._types.get_msgdef(msgtype)
        self._size = definition.getsize_cdr(0, message, self._types)
        self._raw = bytearray(4 + self._size)
        self._raw[1] = 1  # the encapsulation header: plain CDR, little-endian
        self._body = memoryview(self._raw)[4:]
        self._serialise = definition.serialize_cdr_le

    def __call__(self) -> bytes:
        """The message's CDR as it is now."""
        try:
            end = self._serialise(self._body, 0, self.message, self._types)
        except (ValueError, struct.error):  # longer than the buffer
            end = None
        if end != self._size:
            raise ValueError(f"a reused {self.msgtype} changed the length of a string or a sequence")
        return bytes(self._raw)


@functools.cache
def message_definition(msgtype: str) -> bytes:
    """The ``ros2msg`` schema of a type: its definition with its dependencies appended, as rosbags generates it."""
    definition, _ = typestore().generate_msgdef(msgtype, ros_version=2)
    return definition.encode()


class _Topic:
    """An open topic: its channel's log call, its type's serialiser, the messages written so far."""

    __slots__ = ("count", "encode", "log", "msgtype", "profiles")

    def __init__(self, log: Callable[..., None], msgtype: str, profiles: str) -> None:
        self.log, self.msgtype, self.profiles = log, msgtype, profiles
        self.encode = encoder(msgtype)
        self.count = 0


class Ros2Log:
    """Write ROS 2 messages (rosbags typestore objects) to `path` (module doc).

    `overwrite` False refuses an existing file before anything is written."""

    def __init__(self, path: str | Path, overwrite: bool = True) -> None:
        import foxglove
        from foxglove.mcap import MCAPCompression, MCAPWriteOptions

        from agv_mujoco.recording.mcap_file import McapFile

        self.path = Path(path)
        self._foxglove = foxglove
        self._context = foxglove.Context()
        self.file = McapFile(self.path, self._context, MCAPWriteOptions(
            profile=PROFILE, compression=MCAPCompression.Zstd, compression_level=1, compression_threads=0,
            chunk_size=CHUNK_SIZE), overwrite)
        self._topics: dict[str, _Topic] = {}
        self._closed = False

    @property
    def failed(self) -> bool:
        return self.file.failed

    def failure(self, exc: BaseException) -> Exception | None:
        return self.file.failure(exc)

    def errors(self) -> Any:
        """Around calls that may write: a disk failure becomes the `WriteError` naming the log."""
        return self.file.errors()

    def topic(self, name: str, msgtype: str, qos: Qos) -> None:
        """Open `name` for messages of `msgtype` offered with `qos` (once; later calls are no-ops)."""
        if name in self._topics:
            return
        profiles = qos_yaml((qos,))
        schema = self._foxglove.Schema(name=msgtype, encoding="ros2msg", data=message_definition(msgtype))
        channel = self._foxglove.Channel(name, schema=schema, message_encoding="cdr", context=self._context,
                                         metadata={"offered_qos_profiles": profiles})
        self._topics[name] = _Topic(channel.base.log, msgtype, profiles)

    def write(self, topic: str, ns: int, message: Any) -> None:
        """One message on an opened topic at log time `ns` (also its publish time)."""
        opened = self._topics[topic]
        opened.count += 1
        opened.log(opened.encode(message), log_time=ns)

    def write_cdr(self, topic: str, ns: int, data: bytes) -> None:
        """One message already serialised (`encoder`, `Reserialised`) for an opened topic of its type."""
        opened = self._topics[topic]
        opened.count += 1
        opened.log(data, log_time=ns)

    def has(self, topic: str) -> bool:
        return topic in self._topics

    def metadata(self, name: str, values: Mapping[str, str]) -> None:
        self.file.write_metadata(name, values)

    def attach(self, ns: int, name: str, media_type: str, data: bytes) -> None:
        self.file.attach(log_time=ns, create_time=ns, name=name, media_type=media_type, data=data)

    def flush(self) -> None:
        self.file.flush()

    def close(self) -> None:
        """Write the rosbag2 metadata record, then finish the file (summary and index); safe to call twice."""
        if self._closed:
            return
        self._closed = True
        try:
            if not self.file.failed:
                self.file.write_metadata("rosbag2", {"serialized_metadata": self._bag_metadata()})
        finally:
            self.file.close()

    def _bag_metadata(self) -> str:
        """rosbag2's ``metadata.yaml`` content, as its MCAP storage embeds it; written as JSON, which is YAML too
        (yaml-cpp and rosbags read it) and costs a hundredth of PyYAML's emitter."""
        topics = [{"topic_metadata": {"name": name, "type": t.msgtype, "serialization_format": "cdr",
                                      "offered_qos_profiles": t.profiles, "type_description_hash": ""},
                   "message_count": t.count} for name, t in self._topics.items()]
        return json.dumps({"rosbag2_bagfile_information": {
            "version": BAG_VERSION, "storage_identifier": "mcap", "ros_distro": ROS_DISTRO,
            "message_count": sum(t.count for t in self._topics.values()), "topics_with_message_count": topics,
            "relative_file_paths": [self.path.name], "compression_format": "", "compression_mode": ""}})
