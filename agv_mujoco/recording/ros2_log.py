"""A ROS 2 bag as one MCAP file, in the MCAP registry's ``ros2`` profile, that ``ros2 bag play -s mcap FILE`` replays.

* Messages are serialised to CDR by `rosbags` (its typestore: ROS 2 Humble's message definitions, the same as
  Jazzy's for every type written here) and each channel's schema is the type's ``ros2msg`` definition as rosbags
  generates it (``pkg/msg/Type`` with its dependencies appended after lines of 80 ``=``).  The serialisers are
  rosbags' own generated ones, fetched once per type (`encoder`) rather than looked up by name at every message.
  A message the recorder writes again at every sample with only its numbers changed is rosbags' bytes with those
  numbers re-packed (`PackedMessage`, whose layout rosbags itself shows): at ~900 messages per physical episode,
  serialising each afresh was most of the profile's cost (scripts/bench/bench_mcap.py).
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
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from rosbags.interfaces import Nodetype, Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime
from rosbags.rosbag2.metadata import dump_qos_v8
from rosbags.typesys import Stores, get_typestore

PROFILE = "ros2"
ROS_DISTRO = "humble"
BAG_VERSION = 8
"""rosbag2's bag version whose QoS YAML holds integers (versions 9 and later write names)."""
CHUNK_SIZE = 4 * 1024 * 1024
"""Chunks close at every flush (each episode end) or at this size, whichever comes first.  They are LZ4-compressed
on the calling thread: an episode's chunk of paper-10 took 0.14 ms against zstd level 1's 0.47 ms (the Foxglove
profile's choice), for a file about 40 % larger; rosbag2 itself records uncompressed unless asked."""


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


_STRUCT_CODES = {"bool": "?", "int8": "b", "uint8": "B", "byte": "B", "char": "B", "int16": "h", "uint16": "H",
                 "int32": "i", "uint32": "I", "int64": "q", "uint64": "Q", "float32": "f", "float64": "d"}
"""rosbags' base type names as `struct` codes (little-endian, no padding: CDR's alignment is in rosbags' bytes)."""


class PackedMessage:
    """A message the recorder writes again and again with only some numbers changed (an AGV's pose messages at
    every sample, a rangefinder's one-beam scan, the world's markers for each task): rosbags serialises it once, and
    each later message is rosbags' bytes with those numbers re-packed in place: one `struct.Struct.pack` for one
    message (~0.8 µs against ~5 µs for rosbags' generated serialiser of an Odometry), or numpy column writes into
    copies of rosbags' bytes for many at once (`PackedRows`: an episode's pose samples; scripts/bench/bench_mcap.py).

    The layout is rosbags', never worked out here: `fields` are dotted paths to numbers of 4 or 8 bytes
    ("header.stamp.sec", "transforms.0.transform.translation.x", "ranges.0"), each typed by the store's field
    definitions, and where each one's bytes lie is found by serialising the message once with every field set to a
    probe value of its own (bytes that occur nowhere else) and once as it is.  Each probe must stand exactly once in
    rosbags' bytes, and nothing else may change between the two, so a field rosbags does not write where its probe
    says, or numbers that share storage, are a ValueError here and never a wrong byte in a log.  `fields` must be
    given in the order rosbags writes them, which is the order `__call__` and `PackedRows.rows` take."""

    def __init__(self, message: Any, msgtype: str, fields: Sequence[str]) -> None:
        fields = tuple(fields)
        encode = encoder(msgtype)
        base = encode(message)
        places = [_FieldPlace(message, msgtype, path, k) for k, path in enumerate(fields)]
        for place in places:
            place.set(place.probe)
        try:
            probed = encode(message)
        finally:
            for place in reversed(places):
                place.set(place.value)
        spans = [place.span(probed) for place in places]
        if [at for at, _ in spans] != sorted(at for at, _ in spans):
            raise ValueError(f"{msgtype}: fields {fields} are not in the order rosbags writes them")
        unchanged = np.ones(len(probed), bool)
        for at, code in spans:
            unchanged[at:at + struct.calcsize(code)] = False
        if len(probed) != len(base) or not np.array_equal(np.frombuffer(base, np.uint8)[unchanged],
                                                          np.frombuffer(probed, np.uint8)[unchanged]):
            raise ValueError(f"{msgtype}: probing {fields} changed bytes outside them (shared storage?)")
        self._lay_out(base, spans)

    @classmethod
    def laid_out(cls, base: bytes, spans: Sequence[tuple[int, str]]) -> PackedMessage:
        """A message of rosbags' bytes `base` whose numbers at `spans` ((offset, `struct` code) in order) are packed,
        for bytes assembled from pieces that `PackedMessage`s of rosbags' own messages located
        (`ros2_messages.PlanMessages`)."""
        packed = cls.__new__(cls)
        packed._lay_out(base, spans)
        return packed

    @classmethod
    def joined(cls, messages: Sequence[PackedMessage]) -> PackedMessage:
        """`messages` back to back as one: its bytes are theirs one after the other and its `fields` all of theirs
        in order, packed with one `struct` call (an AGV's rangefinder scans of one step: one call for the four
        instead of four).  `cuts` says where each message lies."""
        base, spans, cuts = b"", [], [0]
        for message in messages:
            spans += [(at + len(base), code) for at, code in message.spans]
            base += message.base
            cuts.append(len(base))
        joined = cls.laid_out(base, spans)
        joined.cuts = tuple(cuts)
        return joined

    def _lay_out(self, base: bytes, spans: Sequence[tuple[int, str]]) -> None:
        """The `struct` format of `base` with the numbers at `spans` ((offset, code) in order) left to pack."""
        fmt, constants, end = "<", [], 0
        for at, code in spans:
            fmt += f"{at - end}s{code}"
            constants.append(base[end:at])
            end = at + struct.calcsize(code)
        fmt += f"{len(base) - end}s"
        constants.append(base[end:])
        self.base = bytes(base)
        """rosbags' bytes of the message with its probed numbers in, before any `__call__` packs others in."""
        self.spans = list(spans)
        """(offset, `struct` code) of each field in `base`, in `fields` order: where `__call__` packs its values."""
        self._template = np.frombuffer(self.base, np.uint8)
        self._columns = [(at, np.dtype("<" + code)) for at, code in spans]
        self._args: list[Any] = [None] * (2 * len(spans) + 1)
        self._args[0::2] = constants
        self._pack = struct.Struct(fmt).pack
        self.cuts = (0, len(base))
        """Where each message lies in the bytes: [cuts[k], cuts[k + 1]) (one message, unless `joined`)."""

    def __call__(self, *values: Any) -> bytes:
        """The message's CDR with `values` for `fields`, in their order."""
        args = self._args
        args[1::2] = values
        return self._pack(*args)


class PackedRows:
    """The messages of many samples at once, several `PackedMessage`s side by side in one row per sample (an AGV's
    /tf, odometry, ground truth, clock and wheel command): one copy of their joint template per sample and one
    numpy column write per field for all of them, into a single buffer that numpy cuts into the messages.
    Five separate buffers (one per message type) cost ~20 µs of numpy overhead each per flush, 1.9 of the 10.7 ms
    that writing an 8-episode physical run's pose samples took (scripts/bench/bench_mcap.py).  The row is a numpy
    structured type whose fields lie where rosbags writes them, so each column goes in with one assignment (52 vs
    20 µs for an episode's 165 samples against slicing, casting and viewing each column into the bytes)."""

    def __init__(self, messages: Sequence[PackedMessage]) -> None:
        starts = [0]
        for message in messages:
            starts.append(starts[-1] + len(message.base))
        self.cuts = tuple(starts)
        """Message k of a row lies at [cuts[k], cuts[k + 1]) from the row's start."""
        self.size = starts[-1]
        self._template = np.concatenate([message._template for message in messages])
        self._names = [[f"{k}.{j}" for j in range(len(message._columns))] for k, message in enumerate(messages)]
        places = [(start + at, dtype) for message, start in zip(messages, starts, strict=False)
                  for at, dtype in message._columns]
        self._row = np.dtype({"names": [name for names in self._names for name in names],
                              "formats": [dtype for _, dtype in places], "offsets": [at for at, _ in places],
                              "itemsize": self.size})

    def rows(self, *columns: Sequence[Any]) -> list[list[bytes]]:
        """The CDR of len(column) samples: element k of the result holds message k of every sample, in sample
        order.  `columns[k]` holds message k's columns, one per field in its `fields` order, element i of each for
        sample i (or one number for all of them; the first column must be a column).  Each message's bytes are cut
        out of the rows by numpy (a column of the rows viewed as one opaque item per sample), not by slicing the rows
        in Python: 1,300 samples' worth in ~50 against ~230 µs, timed alone."""
        count = len(columns[0][0])
        out = np.empty((count, self.size), np.uint8)
        out[:] = self._template
        fields = out.view(self._row).reshape(count)
        for names, values in zip(self._names, columns, strict=True):
            for name, column in zip(names, values, strict=True):
                fields[name] = column
        return [out[:, start:end].copy().view(f"V{end - start}").ravel().tolist()
                for start, end in zip(self.cuts, self.cuts[1:], strict=False)]


class _FieldPlace:
    """One field of `PackedMessage`: where it is in the message object, its `struct` code, the value it holds, and
    the probe of field number `k`: a normal number whose bytes no other field's probe holds."""

    def __init__(self, message: Any, msgtype: str, path: str, k: int) -> None:
        store, self.path = typestore(), path
        *parents, self.leaf = path.split(".")
        self.owner, node = message, (Nodetype.NAME, msgtype)
        for name in [*parents, self.leaf]:
            if name.isdigit():  # an element of a sequence or an array
                if node[0] not in (Nodetype.ARRAY, Nodetype.SEQUENCE):
                    raise ValueError(f"{msgtype}: {path} indexes a field that is not an array")
                node = node[1][0]
            else:
                if node[0] != Nodetype.NAME:
                    raise ValueError(f"{msgtype}: {path} names a field inside a non-message")
                fields = dict(store.fielddefs[node[1]][1])
                if name not in fields:
                    raise ValueError(f"{msgtype}: {path}: no field {name!r}")
                node = fields[name]
            if name is not self.leaf:
                self.owner = self.owner[int(name)] if name.isdigit() else getattr(self.owner, name)
        if node[0] != Nodetype.BASE or node[1][0] not in _STRUCT_CODES:
            raise ValueError(f"{msgtype}: {path} is not a fixed-width number")
        self.code = _STRUCT_CODES[node[1][0]]
        size = struct.calcsize(self.code)
        if size < 4:
            raise ValueError(f"{msgtype}: {path} is a number of {size} byte(s), too narrow to find by its bytes")
        # A marker byte and the field's number, in a normal float of either width or a positive integer.
        self.probe_bytes = bytes([0xA5, k & 0xFF, k >> 8 & 0xFF, 0x3F] if size == 4 else
                                 [0xA5, 0x5A, k & 0xFF, k >> 8 & 0xFF, 0, 0, 0xF0, 0x3F])
        self.probe = struct.unpack("<" + self.code, self.probe_bytes)[0]
        self.value = self.owner[int(self.leaf)] if self.leaf.isdigit() else getattr(self.owner, self.leaf)

    def set(self, value: Any) -> None:
        if self.leaf.isdigit():
            self.owner[int(self.leaf)] = value
        else:
            setattr(self.owner, self.leaf, value)

    def span(self, probed: bytes) -> tuple[int, str]:
        """(offset, code) of this field in `probed`, rosbags' bytes of the message with every field probed: the one
        place its probe stands."""
        at = probed.find(self.probe_bytes)
        if at < 0 or probed.find(self.probe_bytes, at + 1) >= 0:
            raise ValueError(f"the bytes of {self.path} are not one fixed place in rosbags' serialisation (a number "
                             "shared with another field?)")
        return at, self.code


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
            profile=PROFILE, compression=MCAPCompression.Lz4, compression_threads=0, chunk_size=CHUNK_SIZE,
            disable_seeking=True),  # mcap_file says why
            overwrite)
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
        self.write_cdr(topic, ns, self.encode(topic, message))

    def encode(self, topic: str, message: Any) -> bytes:
        """`message`'s CDR, by the serialiser of an opened topic's type."""
        return self._topics[topic].encode(message)

    def write_cdr(self, topic: str, ns: int, data: bytes) -> None:
        """One message already serialised (`encoder`, `PackedMessage`) for an opened topic of its type."""
        opened = self._topics[topic]
        opened.count += 1
        opened.log(data, log_time=ns)

    def opened(self, topic: str) -> _Topic:
        """An opened topic, for code that writes many messages: its bare ``log(data, ns)`` and its `count` of
        messages written (the bag's metadata), which that code adds to itself (the per-message lookup and count were
        a fifth of writing an episode's pose samples)."""
        return self._topics[topic]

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
