"""Rewrite a truncated run log into a valid one, keeping every record that was fully written.

A run killed mid-episode leaves a file with no summary section; the stock reader gives up on it.  The forward scan
reads every intact chunk (each episode end flushed one), and the `mcap` writer gives them a proper index again.
Messages are copied byte for byte with their original times, so nothing is re-encoded.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from mcap.records import Attachment, Channel, Header, Message, Metadata, Schema
from mcap.writer import CompressionType, Writer

from agv_mujoco.core.atomic import atomic_write
from agv_mujoco.recording.inspection import Tally
from agv_mujoco.recording.reader import LogScan


@dataclass
class SalvageReport:
    was_complete: bool
    kept_bytes: int
    total_bytes: int
    messages: int
    episodes: int
    in_flight: dict[int, int]
    """Episodes whose summary was lost: episode -> steps recovered from it."""
    damaged: list[str]
    """Chunks skipped because they did not decompress or failed their CRC."""
    unusable: int
    """Messages dropped or unreadable inside intact chunks (a damaged channel id, a malformed JSON record)."""
    error: str | None

    def describe(self) -> str:
        head = ("the file was complete; rewrote it" if self.was_complete else
                f"read {self.kept_bytes} of {self.total_bytes} bytes ({self.error})")
        lost = "".join(f"; episode {ep} has {n} steps and no summary" for ep, n in sorted(self.in_flight.items()))
        skipped = f"; skipped {len(self.damaged)} damaged chunk(s)" if self.damaged else ""
        skipped += f"; {self.unusable} unusable message(s)" if self.unusable else ""
        return f"{head}; recovered {self.messages} messages, {self.episodes} complete episodes{lost}{skipped}"


def salvage(source: str | Path, out: str | Path) -> SalvageReport:
    source, out = Path(source), Path(out)
    if source.resolve() == out.resolve():
        raise ValueError("--salvage needs a new file: writing over the damaged one would lose it")
    scan = LogScan(source, validate_crcs=True)
    tally = Tally(scan)
    schema_ids: dict[int, int] = {0: 0}
    channel_ids: dict[int, int] = {}
    with atomic_write(out, "wb") as f:  # the salvaged file appears whole or not at all
        writer = Writer(f, compression=CompressionType.ZSTD)
        started = False
        for record in scan.records():
            if isinstance(record, Header):
                writer.start(profile=record.profile, library=record.library)
                started = True
            elif isinstance(record, Schema) and record.id not in schema_ids:
                schema_ids[record.id] = writer.register_schema(record.name, record.encoding, record.data)
            elif isinstance(record, Channel) and record.id not in channel_ids and record.schema_id in schema_ids:
                channel_ids[record.id] = writer.register_channel(
                    record.topic, record.message_encoding, schema_ids[record.schema_id], record.metadata)
            elif isinstance(record, Message) and record.channel_id in channel_ids:  # else a damaged id: dropped
                writer.add_message(channel_ids[record.channel_id], record.log_time, record.data,
                                   record.publish_time, record.sequence)
            elif isinstance(record, Metadata):
                writer.add_metadata(record.name, record.metadata)
            elif isinstance(record, Attachment):
                writer.add_attachment(record.create_time, record.log_time, record.name, record.media_type,
                                      record.data)
            tally.add(record)
        if not started:
            writer.start()
        writer.finish()
    return SalvageReport(scan.complete, scan.good_bytes, scan.size, tally.messages, len(tally.episodes),
                         tally.in_flight(), scan.damaged, sum(tally.bad_records.values()), scan.error)
