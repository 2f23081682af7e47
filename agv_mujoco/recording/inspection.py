"""What is in a run log, and whether it is whole: the library behind `agv inspect`.

Every function makes one forward pass with `LogScan`, so they all work on a truncated file too and report how far
it could be read.
"""

from __future__ import annotations

import csv
import json
import struct
from collections import Counter, defaultdict
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from mcap.exceptions import McapError
from mcap.reader import make_reader
from mcap.records import Attachment, McapRecord, Message, Metadata

from agv_mujoco.core.atomic import atomic_write
from agv_mujoco.maps.layout import ACTION_NAMES
from agv_mujoco.recording import topics
from agv_mujoco.recording.reader import TRUNCATED, LogScan
from agv_mujoco.recording.validation import MessageValidator, official_class

EPISODE_KEYS = ("episode", "return", "steps", "success", "optimal_length", "collisions")
STEP_KEYS = ("episode", "step", "state", "action", "q_values", "reward", "terms", "epsilon", "tau", "terminated",
             "truncated", "done", "cell", "blocked", "neighbours")


def decode_record(data: bytes, keys: tuple[str, ...], encoding: str = "json") -> dict[str, Any] | None:
    """A JSON record with every key the tools read, or None: a damaged byte in an uncompressed chunk can leave
    valid JSON with a mangled key, and inspection must report that, not fail on it.  A ROS 2 log (`encoding`
    "cdr") carries the same JSON in a std_msgs/String."""
    try:
        if encoding == "cdr":
            data = ros2_string(data)
        record = json.loads(data)
    except (ValueError, UnicodeDecodeError):
        return None
    return record if isinstance(record, dict) and all(k in record for k in keys) else None


def ros2_string(data: bytes) -> str:
    """The text of a CDR-serialised std_msgs/String (rosbags' deserialiser); ValueError when it is not one."""
    from agv_mujoco.recording.ros2_log import typestore

    try:
        return typestore().deserialize_cdr(data, "std_msgs/msg/String").data
    except Exception as exc:  # rosbags raises struct, index and unicode errors for bytes that are not a String
        raise ValueError(f"not a std_msgs/String: {exc}") from None


def ros2_dict(message: Any) -> Any:
    """A rosbags message as plain data (fields by name, arrays as lists), for JSON lines."""
    import dataclasses

    import numpy as np

    if dataclasses.is_dataclass(message):
        return {f.name: ros2_dict(getattr(message, f.name)) for f in dataclasses.fields(message)
                if not f.name.startswith("__")}
    if isinstance(message, np.ndarray):
        return message.tolist()
    if isinstance(message, list):
        return [ros2_dict(item) for item in message]
    return message


@dataclass
class ChannelStats:
    topic: str
    schema: str
    encoding: str
    messages: int


@dataclass(frozen=True)
class Selection:
    """Which messages a pass looks at: `topics` (None: all) between `start_s` and `end_s` seconds after the log's
    first message (None: open)."""

    topics: frozenset[str] | None = None
    start_s: float | None = None
    end_s: float | None = None

    def __post_init__(self) -> None:
        if self.start_s is not None and self.end_s is not None and self.end_s < self.start_s:
            raise ValueError(f"--end {self.end_s:g} is before --start {self.start_s:g}")

    def wants(self, topic: str, seconds: float) -> bool:
        return ((self.topics is None or topic in self.topics)
                and (self.start_s is None or seconds >= self.start_s)
                and (self.end_s is None or seconds <= self.end_s))


EVERYTHING = Selection()


@dataclass
class Tally:
    """Running counts over a pass: per-channel messages, time span and order, episode summaries, steps seen.

    `selection` limits what is counted (topics, a time range); `origin_ns`, the log's first message, is what the
    time range is measured from whatever the selection."""

    scan: LogScan
    selection: Selection = EVERYTHING
    origin_ns: int | None = None
    counts: Counter[int] = field(default_factory=Counter)
    start_ns: int | None = None
    end_ns: int | None = None
    backwards: int = 0
    episodes: list[dict[str, Any]] = field(default_factory=list)
    steps: dict[int, list[int]] = field(default_factory=lambda: defaultdict(list))
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    attachments: list[str] = field(default_factory=list)
    bad_records: Counter[str] = field(default_factory=Counter)
    """Messages that cannot be used, by reason (an unknown channel, a malformed JSON record on a topic)."""

    def add(self, record: McapRecord) -> None:
        if isinstance(record, Message):
            channel = self.scan.channels.get(record.channel_id)
            if channel is None:
                self.bad_records[f"message on unknown channel {record.channel_id}"] += 1
                return
            t = record.log_time
            if self.origin_ns is None:
                self.origin_ns = t
            if not self.selection.wants(channel.topic, (t - self.origin_ns) / 1e9):
                return
            self.counts[record.channel_id] += 1
            if self.end_ns is not None and t < self.end_ns:
                self.backwards += 1
            self.start_ns = t if self.start_ns is None else min(self.start_ns, t)
            self.end_ns = t if self.end_ns is None else max(self.end_ns, t)
            keys = {topics.EPISODE: EPISODE_KEYS, topics.STEP: STEP_KEYS}.get(channel.topic)
            if keys is None:
                return
            decoded = decode_record(record.data, keys, channel.message_encoding)
            if decoded is None:
                self.bad_records[f"malformed {channel.topic} record"] += 1
            elif channel.topic == topics.EPISODE:
                self.episodes.append(decoded)
            else:
                self.steps[decoded["episode"]].append(decoded["step"])
        elif isinstance(record, Metadata):
            self.metadata[record.name] = record.metadata
        elif isinstance(record, Attachment):
            self.attachments.append(record.name)

    @property
    def messages(self) -> int:
        return sum(self.counts.values())

    @property
    def duration_s(self) -> float:
        return 0.0 if self.start_ns is None else (self.end_ns - self.start_ns) / 1e9

    def channel_stats(self) -> list[ChannelStats]:
        out = []
        for cid, channel in sorted(self.scan.channels.items()):
            if self.selection.topics is not None and channel.topic not in self.selection.topics:
                continue
            schema = self.scan.schemas.get(channel.schema_id)
            out.append(ChannelStats(channel.topic, schema.name if schema else "", channel.message_encoding,
                                    self.counts[cid]))
        return out

    def summarised(self) -> set[int]:
        return {e["episode"] for e in self.episodes}

    def in_flight(self) -> dict[int, int]:
        """Episodes with steps but no summary record (cut off by a crash or an interrupt): episode -> steps."""
        done = self.summarised()
        return {ep: len(steps) for ep, steps in self.steps.items() if ep not in done}


def tally(path: str | Path, validate_crcs: bool = False, selection: Selection = EVERYTHING) -> Tally:
    scan = LogScan(Path(path), validate_crcs=validate_crcs)
    result = Tally(scan, selection)
    for record in scan.records():
        result.add(record)
    return result


def selected_messages(scan: LogScan, selection: Selection = EVERYTHING) -> Iterator[tuple[Any, Message, float]]:
    """(channel, message, seconds after the log's first message) in file order for the messages `selection`
    wants."""
    origin = None
    for channel, message in scan.messages():
        origin = message.log_time if origin is None else origin
        seconds = (message.log_time - origin) / 1e9
        if selection.wants(channel.topic, seconds):
            yield channel, message, seconds


def step_records(path: str | Path, selection: Selection = EVERYTHING) -> Iterator[tuple[int, dict[str, Any]]]:
    """(log time ns, step record) for every well-formed step record `selection` wants, in file order."""
    for channel, message, _ in selected_messages(LogScan(Path(path)), selection):
        if channel.topic == topics.STEP:
            step = decode_record(message.data, STEP_KEYS, channel.message_encoding)
            if step is not None:
                yield message.log_time, step


def echo(path: str | Path, selection: Selection = EVERYTHING) -> Iterator[str]:
    """The selected messages as JSON lines: topic, log time (ns and seconds from the log's first message) and the
    message, decoded with the official Foxglove classes (protobuf), by rosbags (ROS 2) or as recorded (JSON; the ROS 2
    profile's RL records are that JSON in a std_msgs/String, echoed as the record)."""
    from google.protobuf.json_format import MessageToDict

    decoders = {}
    scan = LogScan(Path(path))
    for channel, message, seconds in selected_messages(scan, selection):
        decode = decoders.get(channel.id)
        if decode is None and channel.message_encoding == "cdr":
            decode = decoders[channel.id] = _ros2_decoder(channel.topic, scan.schemas[channel.schema_id].name)
        elif decode is None:
            cls = official_class(channel.topic and topics.foxglove_schema(channel.topic) or "")
            decode = decoders[channel.id] = json.loads if cls is None else (
                lambda data, cls=cls: MessageToDict(cls.FromString(data), preserving_proto_field_name=True))
        try:
            body = decode(message.data)
        except Exception as exc:  # a damaged record: say so on its line and go on
            body = {"undecodable": f"{type(exc).__name__}: {exc}"}
        yield json.dumps({"topic": channel.topic, "log_time_ns": message.log_time,
                          "t_s": round(seconds, 6), "message": body})


def _ros2_decoder(topic: str, msgtype: str) -> Any:
    if topic in (topics.STEP, topics.EPISODE):
        return lambda data: json.loads(ros2_string(data))
    from agv_mujoco.recording.ros2_log import typestore

    store = typestore()
    return lambda data: ros2_dict(store.deserialize_cdr(data, msgtype))


def is_ros2(path: str | Path) -> bool:
    """Whether the log was written in the ROS 2 profile (its header says ``ros2``)."""
    scan = LogScan(Path(path))
    next(scan.records(), None)
    return scan.header is not None and scan.header.profile == "ros2"


def ros2_namespaces(path: str | Path) -> tuple[list[str], bool]:
    """The AGV namespaces of a ROS 2 log ("" for a single AGV; from its ``.../odom`` topics) and whether it has
    camera frames."""
    found, camera = [], False
    for stat in tally(path).channel_stats():
        parts = stat.topic.strip("/").split("/")
        camera |= stat.topic.startswith("/camera/")
        if parts[-1] == "odom" and len(parts) in (1, 2):
            namespace = parts[0] if len(parts) == 2 else ""
            if namespace not in found:
                found.append(namespace)
    return found or [""], camera


def log_namespaces(path: str | Path) -> tuple[list[topics.AgvNamespace], bool]:
    """The AGV namespaces a log's topics use (from its `.../pose` topics) and whether it has camera frames."""
    found, camera = [], False
    for stat in tally(path).channel_stats():
        parts = stat.topic.strip("/").split("/")
        camera |= stat.topic == topics.CAMERA
        if parts[-1] == "pose" and len(parts) in (2, 3):
            agv = topics.AgvNamespace(world=parts[0] if len(parts) == 3 else "", agv=parts[-2])
            if agv not in found:
                found.append(agv)
    return found or [topics.ROOT], camera


def episode_steps(path: str | Path, episode: int) -> Iterator[dict[str, Any]]:
    return (step for _, step in step_records(path) if step["episode"] == episode)


def state_dim(path: str | Path) -> int | None:
    """The observation size the log's step schema declares (None: no step record, or a schema without a size)."""
    scan = LogScan(Path(path))
    for channel, _ in scan.messages([topics.STEP]):
        schema = scan.schemas.get(channel.schema_id)
        try:
            return int(json.loads(schema.data)["properties"]["state"]["maxItems"])
        except (AttributeError, ValueError, KeyError, TypeError):
            return None
    return None


def csv_columns(dim: int) -> list[str]:
    return (["log_time_ns", "episode", "step"] + [f"state_{i}" for i in range(dim)] + ["action"]
            + [f"q_{i}" for i in range(4)] + ["reward", "r1", "r2", "r3", "r4", "rho", "epsilon", "tau",
                                              "terminated", "truncated", "done", "row", "col", "blocked"]
            + [f"neighbour_{side}" for side in ACTION_NAMES])


def _csv_row(log_time: int, step: dict[str, Any], dim: int) -> list[Any]:
    if len(step["state"]) != dim:
        raise ValueError(f"episode {step['episode']} step {step['step']} has {len(step['state'])} state values, "
                         f"the log's step schema {dim}")
    q = step["q_values"] or [None] * 4
    terms = step["terms"]
    return ([log_time, step["episode"], step["step"], *step["state"], step["action"], *q, step["reward"],
             terms["r1"], terms["r2"], terms["r3"], terms["r4"], terms["rho"], step["epsilon"], step["tau"],
             step["terminated"], step["truncated"], step["done"], *step["cell"], step["blocked"],
             *(step["neighbours"][side] for side in ACTION_NAMES)])


def export_csv(path: str | Path, out: str | Path, selection: Selection = EVERYTHING) -> int:
    """Write the step channel as one CSV row per step (empty cells where a value was not recorded), with one
    state column per value the log's step schema declares (the first record's size for a schema without one)."""
    rows = 0
    steps = step_records(path, selection)
    first = next(steps, None)
    dim = state_dim(path) or (len(first[1]["state"]) if first else 6)
    with atomic_write(out, newline="") as f:  # a failed export leaves no half CSV
        writer = csv.writer(f)
        writer.writerow(csv_columns(dim))
        for log_time, step in [first] if first else []:
            writer.writerow(_csv_row(log_time, step, dim))
            rows += 1
        for log_time, step in steps:
            writer.writerow(_csv_row(log_time, step, dim))
            rows += 1
    return rows


@dataclass
class CheckReport:
    problems: list[str]
    notes: list[str]


def check(path: str | Path) -> CheckReport:
    """Integrity: readable to the end with valid CRCs, an index the stock reader accepts and agrees with, log times
    that never go back, every message valid against its schema (`validation.MessageValidator`: the official
    Foxglove protobuf classes, JSON Schema for ours), and every episode's steps numbered 1..n matching its summary."""
    scan = LogScan(Path(path), validate_crcs=True)
    result = Tally(scan)
    validator = MessageValidator(scan.schemas, scan.channels)
    for record in scan.records():
        result.add(record)
        if isinstance(record, Message):
            validator.add(record)
    problems: list[str] = []
    notes: list[str] = []
    problems += [f"damaged {chunk}; --salvage OUT keeps every other record" for chunk in scan.damaged]
    if not scan.complete:
        what = "truncated" if scan.error == TRUNCATED else "unreadable"
        problems.append(f"{what}: readable up to byte {scan.good_bytes} of {scan.size} ({scan.error}); "
                        "--salvage OUT rewrites what is readable")
    else:
        try:
            with Path(path).open("rb") as f:
                summary = make_reader(f).get_summary()
        except (McapError, ValueError, struct.error) as exc:
            summary = None
            problems.append(f"the stock reader cannot read the summary section: {exc}")
        stats = summary.statistics if summary else None
        if summary is None:
            notes.append("no summary section (valid MCAP: readers scan it from the start instead of seeking)")
        elif stats is None:
            problems.append("no statistics in the summary section: the stock reader cannot index this file")
        elif stats.message_count != result.messages:
            problems.append(f"the summary counts {stats.message_count} messages, the file holds {result.messages}")
    problems += [f"{count} {reason}(s)" for reason, count in sorted(result.bad_records.items())]
    if result.backwards:
        problems.append(f"{result.backwards} messages go back in log time")
    problems += validator.problems()
    by_episode = {e["episode"]: e for e in result.episodes}
    for episode, steps in sorted(result.steps.items()):
        if steps != list(range(1, len(steps) + 1)):
            problems.append(f"episode {episode}: steps are not numbered 1..{len(steps)}")
        summary_steps = by_episode.get(episode, {}).get("steps")
        if summary_steps is not None and summary_steps != len(steps):
            problems.append(f"episode {episode}: summary says {summary_steps} steps, {len(steps)} recorded")
    for episode, steps in result.in_flight().items():
        notes.append(f"episode {episode} has {steps} steps and no summary (the run stopped during it)")
    return CheckReport(problems, notes)
