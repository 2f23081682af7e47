"""A ROS 2 bag as one MCAP file, in the MCAP registry's ``ros2`` profile, that ``ros2 bag play -s mcap FILE`` replays.

* Messages are serialised to CDR by `rosbags` (its typestore: ROS 2 Humble's message definitions, the same as
  Jazzy's for every type written here) and each channel's schema is the type's ``ros2msg`` definition as rosbags
  generates it (``pkg/msg/Type`` with its dependencies appended after lines of 80 ``=``).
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
from collections.abc import Mapping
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


@functools.cache
def message_definition(msgtype: str) -> bytes:
    """The ``ros2msg`` schema of a type: its definition with its dependencies appended, as rosbags generates it."""
    definition, _ = typestore().generate_msgdef(msgtype, ros_version=2)
    return definition.encode()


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
        self._store = typestore()
        self._channels: dict[str, tuple[Any, str]] = {}
        self._topics: list[tuple[str, str, str]] = []
        self._counts: dict[str, int] = {}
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
        if name in self._channels:
            return
        profiles = qos_yaml((qos,))
        schema = self._foxglove.Schema(name=msgtype, encoding="ros2msg", data=message_definition(msgtype))
        channel = self._foxglove.Channel(name, schema=schema, message_encoding="cdr", context=self._context,
                                         metadata={"offered_qos_profiles": profiles})
        self._channels[name] = (channel.base.log, msgtype)
        self._topics.append((name, msgtype, profiles))
        self._counts[name] = 0

    def write(self, topic: str, ns: int, message: Any) -> None:
        """One message on an opened topic at log time `ns` (also its publish time)."""
        log, msgtype = self._channels[topic]
        self._counts[topic] += 1
        log(bytes(self._store.serialize_cdr(message, msgtype)), log_time=ns)

    def has(self, topic: str) -> bool:
        return topic in self._channels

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
        topics = [{"topic_metadata": {"name": name, "type": msgtype, "serialization_format": "cdr",
                                      "offered_qos_profiles": profiles, "type_description_hash": ""},
                   "message_count": self._counts[name]} for name, msgtype, profiles in self._topics]
        return json.dumps({"rosbag2_bagfile_information": {
            "version": BAG_VERSION, "storage_identifier": "mcap", "ros_distro": ROS_DISTRO,
            "message_count": sum(self._counts.values()), "topics_with_message_count": topics,
            "relative_file_paths": [self.path.name], "compression_format": "", "compression_mode": ""}})
