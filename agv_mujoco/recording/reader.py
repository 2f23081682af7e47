"""Reading run logs front to back, whole or truncated, with the `mcap` library's records.

The stock `mcap` reader seeks to the summary at the end of the file and finds nothing in a file that was cut short
(a killed run).  `LogScan` reads forward instead, record by record, and stops cleanly at the first record that is
incomplete or fails its CRC, so everything before it — every chunk flushed at an episode end — stays readable.
Inspection, integrity checks and salvage are all built on this one pass.
"""

from __future__ import annotations

import json
import struct
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

from google.protobuf import descriptor_pb2, descriptor_pool, message_factory
from mcap.exceptions import EndOfFile, McapError, RecordLengthLimitExceeded
from mcap.records import Channel, Chunk, Footer, Header, McapRecord, Message, Metadata, Schema
from mcap.stream_reader import StreamReader, breakup_chunk

MAGIC = b"\x89MCAP0\r\n"


class NotMcapError(ValueError):
    """The file does not start with the MCAP magic bytes."""


class _StrictReads:
    """A file whose short reads raise `EndOfFile`: the mcap stream reader would otherwise parse a record cut in
    half from whatever bytes were left, and only sometimes notice.  A read longer than what is left of the file
    raises it before reading: a damaged length field inside a record (a chunk's data length is not bound by the
    reader's record-size limit) asked for 386 GB and ended in a MemoryError (found by the fuzz test of
    `agv inspect`)."""

    def __init__(self, stream: IO[bytes], file_size: int) -> None:
        self._stream, self._file_size = stream, file_size

    def read(self, size: int = -1) -> bytes:
        if size > self._file_size - self._stream.tell():
            raise EndOfFile()
        data = self._stream.read(size)
        if size > 0 and len(data) < size:
            raise EndOfFile()
        return data

    def tell(self) -> int:
        return self._stream.tell()


TRUNCATED = "the file ends inside a record"


@dataclass
class LogScan:
    """One forward pass over an MCAP file; the attributes are filled as `records()` is consumed.

    `complete` is True when the footer and closing magic were reached; otherwise `error` says why the pass stopped
    (`TRUNCATED` for a file cut short) and `good_bytes` is where the last intact record ended.  A chunk that is
    framed correctly but does not decompress or fails its CRC is skipped, named in `damaged`, and the pass goes on:
    one bad chunk costs its own episode, not the rest of the file.
    """

    path: Path
    validate_crcs: bool = False
    header: Header | None = None
    schemas: dict[int, Schema] = field(default_factory=dict)
    channels: dict[int, Channel] = field(default_factory=dict)
    complete: bool = False
    error: str | None = None
    damaged: list[str] = field(default_factory=list)
    good_bytes: int = 0
    size: int = 0

    def __post_init__(self) -> None:
        self.path = Path(self.path)
        with self.path.open("rb") as f:
            if f.read(len(MAGIC)) != MAGIC:
                raise NotMcapError(f"{self.path} is not an MCAP file")
        self.size = self.path.stat().st_size
        self.good_bytes = len(MAGIC)

    def records(self) -> Iterator[McapRecord]:
        """Every record in file order, chunks opened; Schema and Channel records are also kept in the dicts."""
        with self.path.open("rb") as f:
            strict = _StrictReads(f, self.size)
            reader = StreamReader(strict, emit_chunks=True, validate_crcs=self.validate_crcs)  # type: ignore[arg-type]
            try:
                for record in reader.records:
                    start, self.good_bytes = self.good_bytes, strict.tell()
                    inner = self._open_chunk(record, start) if isinstance(record, Chunk) else [record]
                    for item in inner:
                        if isinstance(item, Header):
                            self.header = item
                        elif isinstance(item, Schema):
                            self.schemas[item.id] = item
                        elif isinstance(item, Channel):
                            self.channels[item.id] = item
                        elif isinstance(item, Footer):
                            self.complete = True
                        yield item
            except (EndOfFile, RecordLengthLimitExceeded):
                # foxglove-sdk opens a chunk with a placeholder length (all ones) that it fills in when the chunk
                # is closed, so a killed writer leaves a length far beyond the end of the file.
                self.complete, self.error = False, TRUNCATED
            except (McapError, ValueError, struct.error) as exc:  # a record outside chunks that does not parse
                self.complete, self.error = False, f"{type(exc).__name__}: {exc}"

    def _open_chunk(self, chunk: Chunk, start: int) -> list[McapRecord]:
        try:
            return breakup_chunk(chunk, self.validate_crcs)
        except Exception as exc:  # zstd, lz4, struct and CRC failures share no base class
            self.damaged.append(f"chunk at byte {start}: {type(exc).__name__}: {exc}")
            return []

    def messages(self, topics: Iterable[str] | None = None) -> Iterator[tuple[Channel, Message]]:
        wanted = None if topics is None else set(topics)
        for record in self.records():
            if isinstance(record, Message):
                channel = self.channels.get(record.channel_id)  # None: a damaged id (`inspection.Tally` counts it)
                if channel is not None and (wanted is None or channel.topic in wanted):
                    yield channel, record

    def metadata(self) -> Iterator[Metadata]:
        return (r for r in self.records() if isinstance(r, Metadata))


def protobuf_decoder(schema: Schema) -> Callable[[bytes], Any]:
    """A decoder for a protobuf schema record (Foxglove's schemas as foxglove-sdk writes them)."""
    files = descriptor_pb2.FileDescriptorSet.FromString(schema.data)
    pool = descriptor_pool.DescriptorPool()
    for file in files.file:
        pool.Add(file)
    return message_factory.GetMessageClass(pool.FindMessageTypeByName(schema.name)).FromString


def read_messages(path: str | Path, topics: Iterable[str] | None = None) -> Iterator[tuple[str, int, Any]]:
    """(topic, log time ns, decoded message) in file order: JSON channels as dicts, protobuf ones as messages."""
    scan = LogScan(Path(path))
    decoders: dict[int, Callable[[bytes], Any]] = {}
    for channel, message in scan.messages(topics):
        decode = decoders.get(channel.id)
        if decode is None:
            if channel.message_encoding == "json":
                decode = json.loads
            elif channel.message_encoding == "protobuf":
                decode = protobuf_decoder(scan.schemas[channel.schema_id])
            else:
                raise McapError(f"{channel.topic}: cannot decode {channel.message_encoding!r} messages")
            decoders[channel.id] = decode
        yield channel.topic, message.log_time, decode(message.data)
