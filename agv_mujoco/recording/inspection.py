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

from agv_mujoco.atomic import atomic_write
from agv_mujoco.recording import topics
from agv_mujoco.recording.reader import TRUNCATED, LogScan

EPISODE_KEYS = ("episode", "return", "steps", "success", "optimal_length", "collisions")
STEP_KEYS = ("episode", "step", "state", "action", "q_values", "reward", "terms", "epsilon", "tau", "terminated",
             "truncated", "done", "cell", "blocked", "neighbours")


def decode_record(data: bytes, keys: tuple[str, ...]) -> dict[str, Any] | None:
    """A JSON record with every key the tools read, or None: a damaged byte in an uncompressed chunk can leave
    valid JSON with a mangled key, and inspection must report that, not fail on it."""
    try:
        record = json.loads(data)
    except (ValueError, UnicodeDecodeError):
        return None
    return record if isinstance(record, dict) and all(k in record for k in keys) else None


@dataclass
class ChannelStats:
    topic: str
    schema: str
    encoding: str
    messages: int


@dataclass
class Tally:
    """Running counts over a pass: per-channel messages, time span and order, episode summaries, steps seen."""

    scan: LogScan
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
            self.counts[record.channel_id] += 1
            t = record.log_time
            if self.end_ns is not None and t < self.end_ns:
                self.backwards += 1
            self.start_ns = t if self.start_ns is None else min(self.start_ns, t)
            self.end_ns = t if self.end_ns is None else max(self.end_ns, t)
            keys = {topics.EPISODE: EPISODE_KEYS, topics.STEP: STEP_KEYS}.get(channel.topic)
            if keys is None:
                return
            decoded = decode_record(record.data, keys)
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


def tally(path: str | Path, validate_crcs: bool = False) -> Tally:
    scan = LogScan(Path(path), validate_crcs=validate_crcs)
    result = Tally(scan)
    for record in scan.records():
        result.add(record)
    return result


def step_records(path: str | Path) -> Iterator[tuple[int, dict[str, Any]]]:
    """(log time ns, step record) for every well-formed step record, in file order."""
    for _, message in LogScan(Path(path)).messages([topics.STEP]):
        step = decode_record(message.data, STEP_KEYS)
        if step is not None:
            yield message.log_time, step


def episode_steps(path: str | Path, episode: int) -> Iterator[dict[str, Any]]:
    return (step for _, step in step_records(path) if step["episode"] == episode)


SIDES = ("up", "down", "left", "right")
CSV_COLUMNS = (["log_time_ns", "episode", "step"] + [f"state_{i}" for i in range(6)] + ["action"]
               + [f"q_{i}" for i in range(4)] + ["reward", "r1", "r2", "r3", "r4", "rho", "epsilon", "tau",
                                                 "terminated", "truncated", "done", "row", "col", "blocked"]
               + [f"neighbour_{side}" for side in SIDES])


def _csv_row(log_time: int, step: dict[str, Any]) -> list[Any]:
    q = step["q_values"] or [None] * 4
    terms = step["terms"]
    return ([log_time, step["episode"], step["step"], *step["state"], step["action"], *q, step["reward"],
             terms["r1"], terms["r2"], terms["r3"], terms["r4"], terms["rho"], step["epsilon"], step["tau"],
             step["terminated"], step["truncated"], step["done"], *step["cell"], step["blocked"],
             *(step["neighbours"][side] for side in SIDES)])


def export_csv(path: str | Path, out: str | Path) -> int:
    """Write the step channel as one CSV row per step (empty cells where a value was not recorded)."""
    rows = 0
    with atomic_write(out, newline="") as f:  # a failed export leaves no half CSV
        writer = csv.writer(f)
        writer.writerow(CSV_COLUMNS)
        for log_time, step in step_records(path):
            writer.writerow(_csv_row(log_time, step))
            rows += 1
    return rows


@dataclass
class CheckReport:
    problems: list[str]
    notes: list[str]


def check(path: str | Path) -> CheckReport:
    """Integrity: readable to the end with valid CRCs, an index the stock reader accepts and agrees with, log times
    that never go back, Foxglove's schema names, and every episode's steps numbered 1..n matching its summary."""
    result = tally(path, validate_crcs=True)
    scan = result.scan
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
    for stat in result.channel_stats():
        expected = topics.FOXGLOVE_SCHEMAS.get(stat.topic)
        if expected is not None and stat.schema != expected:
            problems.append(f"{stat.topic} has schema {stat.schema!r}, Foxglove expects {expected!r}")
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
