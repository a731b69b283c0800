"""Reading MCAP files as they are found after a crash: finished, unfinished, or cut anywhere.

``Records`` yields every complete record in file order, from the data section alone (no
summary needed), and stops where the file breaks, saying where in ``problem``. A chunk cut
in the middle, the case a killed recorder or a full disk leaves, is decompressed as far as
its bytes go and the complete messages in it are kept. ``summarise`` and ``recover`` (the
`zccm info` and `zccm mcap recover` commands) are built on it; replay reads through it too.
"""

from __future__ import annotations

import io
import os
import struct
from collections.abc import Iterator
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from mcap.exceptions import McapError
from mcap.records import Channel, Chunk, Footer, McapRecord, Message, Metadata, Schema
from mcap.stream_reader import StreamReader, breakup_chunk
from mcap.writer import Writer

from zccm.errors import ZccmError

MAGIC = b"\x89MCAP0\r\n"
CHUNK_OPCODE = 0x06
# what a cut or damaged file can raise from inside the mcap reader
BROKEN = (McapError, EOFError, struct.error, ValueError, KeyError, IndexError, RuntimeError)


class RecordingError(ZccmError):
    """A recording that cannot be written, read or replayed as asked."""


def check_input(path: Path) -> None:
    """A readable MCAP file, or a RecordingError that says what it is instead."""
    if not path.exists():
        raise RecordingError(f"{path}: no such file")
    if path.is_dir():
        raise RecordingError(f"{path}: is a folder, not an MCAP recording")
    try:
        with path.open("rb") as stream:
            head = stream.read(len(MAGIC))
    except OSError as exc:
        raise RecordingError(f"{path}: cannot read: {exc.strerror}") from None
    if head != MAGIC:
        what = "an empty file" if not head else "not an MCAP recording (no MCAP magic)"
        raise RecordingError(f"{path}: {what}")


class Records:
    """Every complete record of an MCAP file, chunks opened, in file order."""

    def __init__(self, path: Path) -> None:
        self.path = Path(path)
        check_input(self.path)
        self.problem = ""  # where and why the file ends early; empty if it does not
        self.complete = False  # it ends with its footer
        self.compressions: set[str] = set()  # of its chunks ("" for uncompressed ones)

    def __iter__(self) -> Iterator[McapRecord]:
        with self.path.open("rb") as stream:
            reader = StreamReader(stream, skip_magic=False, emit_chunks=True)
            good = len(MAGIC)  # the offset after the last whole record
            try:
                for record in reader.records:
                    if isinstance(record, Chunk):
                        self.compressions.add(record.compression)
                        yield from breakup_chunk(record)
                    else:
                        yield record
                    if isinstance(record, Footer):
                        self.complete = True
                        return
                    good = stream.tell()
            except BROKEN as exc:
                self.problem = f"cut or damaged at byte {good} ({type(exc).__name__})"
            else:
                self.problem = f"ends at byte {good} without its footer"
            yield from _salvage(stream, good)


def _salvage(stream: io.BufferedReader, offset: int) -> Iterator[McapRecord]:
    """The complete records of a chunk cut short at ``offset``, as far as they go."""
    stream.seek(offset)
    head = stream.read(9)
    if len(head) < 9 or head[0] != CHUNK_OPCODE:
        return
    body = stream.read(struct.unpack_from("<Q", head, 1)[0])
    try:
        compression_length = struct.unpack_from("<I", body, 28)[0]
        compression = body[32:32 + compression_length].decode()
        data = body[32 + compression_length + 8:]
        inner = _decompress_partial(compression, data)
    except (struct.error, UnicodeDecodeError, ValueError):
        return
    try:
        yield from StreamReader(io.BytesIO(inner), skip_magic=True).records
    except BROKEN:
        return


def _decompress_partial(compression: str, data: bytes) -> bytes:
    if compression == "":
        return data
    if compression == "zstd":
        import zstandard

        try:
            return zstandard.ZstdDecompressor().decompressobj().decompress(data)
        except zstandard.ZstdError:
            return b""
    if compression == "lz4":
        import lz4.frame

        try:
            return lz4.frame.LZ4FrameDecompressor().decompress(data)
        except RuntimeError:
            return b""
    raise ValueError(f"unknown compression {compression}")


def messages(records: Records) -> Iterator[tuple[Schema | None, Channel, Message]]:
    """The messages of a file with their channel and schema, in file order."""
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    for record in records:
        if isinstance(record, Schema):
            schemas[record.id] = record
        elif isinstance(record, Channel):
            channels[record.id] = record
        elif isinstance(record, Message) and record.channel_id in channels:
            channel = channels[record.channel_id]
            yield schemas.get(channel.schema_id), channel, record


@dataclass
class ChannelSummary:
    topic: str
    schema_id: int
    encoding: str
    schema: str = ""  # its name, once the file has been read
    count: int = 0
    first_ns: int = 0
    last_ns: int = 0

    @property
    def rate_hz(self) -> float:
        seconds = (self.last_ns - self.first_ns) / 1e9
        return (self.count - 1) / seconds if seconds > 0 and self.count > 1 else 0.0


@dataclass
class Contents:
    channels: dict[int, ChannelSummary]
    metadata: dict[str, dict[str, str]]
    start_ns: int
    end_ns: int
    messages: int
    complete: bool  # False: the file ends without its footer (a killed recorder)
    problem: str = ""
    size: int = 0  # bytes
    compression: str = ""  # of its chunks: "zstd", "lz4", "none", or several joined by "+"

    @property
    def duration_s(self) -> float:
        return (self.end_ns - self.start_ns) / 1e9

    def channel_rows(self) -> list[dict[str, Any]]:
        """One row per channel, by topic: what `zccm info` lists."""
        return [{"topic": c.topic, "schema": c.schema, "encoding": c.encoding,
                 "count": c.count, "rate_hz": round(c.rate_hz, 3)}
                for c in sorted(self.channels.values(), key=lambda c: c.topic)]

    def as_json(self, *, metadata: bool = False) -> dict[str, Any]:
        """The summary as `zccm info --json` prints it (times in UTC, ISO 8601)."""
        return {"size_bytes": self.size, "messages": self.messages,
                "start": utc(self.start_ns) if self.messages else None,
                "end": utc(self.end_ns) if self.messages else None,
                "duration_s": self.duration_s, "compression": self.compression,
                "complete": self.complete, "problem": self.problem,
                "channels": self.channel_rows(),
                **({"metadata": self.metadata} if metadata else {})}


def utc(ns: int) -> str:
    return datetime.fromtimestamp(ns / 1e9, UTC).isoformat(timespec="milliseconds")


def summarise(path: Path) -> Contents:
    """What a recording holds, read up to where it breaks."""
    records = Records(path)
    channels: dict[int, ChannelSummary] = {}
    metadata: dict[str, dict[str, str]] = {}
    schema_names: dict[int, str] = {}
    count, start, end = 0, 0, 0
    for record in records:
        if isinstance(record, Metadata):
            metadata[record.name] = dict(record.metadata)
        elif isinstance(record, Schema):
            schema_names[record.id] = record.name
        elif isinstance(record, Channel):
            channels.setdefault(record.id, ChannelSummary(
                record.topic, record.schema_id, record.message_encoding))
        elif isinstance(record, Message) and record.channel_id in channels:
            summary = channels[record.channel_id]
            summary.count += 1
            summary.first_ns = summary.first_ns or record.log_time
            summary.last_ns = record.log_time
            count += 1
            start = min(start or record.log_time, record.log_time)
            end = max(end, record.log_time)
    for summary in channels.values():
        summary.schema = schema_names.get(summary.schema_id, "(no schema)")
    compression = "+".join(sorted(c or "none" for c in records.compressions)) or "none"
    return Contents(channels, metadata, start, end, count, records.complete, records.problem,
                    path.stat().st_size, compression)


def recover(source: Path, target: Path) -> tuple[int, str]:
    """Write a finished copy of every complete message of ``source``; never touches it.

    The copy is written beside ``target`` and renamed into place when done, so a failure
    leaves no half-written file behind either.
    """
    source, target = Path(source), Path(target)
    if (target.exists() and os.path.samefile(source, target)) or \
            source.resolve() == target.resolve():
        raise RecordingError(f"{target}: is the input itself; write the copy elsewhere")
    records = Records(source)
    partial = target.with_name(f".{target.name}.partial")
    written = 0
    try:
        with partial.open("wb") as stream:
            writer = Writer(stream)
            writer.start(profile="", library="zccm recover")
            schema_ids: dict[int, int] = {}
            channel_ids: dict[int, int] = {}
            for record in records:
                if isinstance(record, Schema):
                    schema_ids[record.id] = writer.register_schema(
                        record.name, record.encoding, record.data)
                elif isinstance(record, Channel):
                    channel_ids[record.id] = writer.register_channel(
                        record.topic, record.message_encoding,
                        schema_ids.get(record.schema_id, 0), dict(record.metadata))
                elif isinstance(record, Message) and record.channel_id in channel_ids:
                    writer.add_message(channel_ids[record.channel_id], record.log_time,
                                       record.data, record.publish_time, record.sequence)
                    written += 1
                elif isinstance(record, Metadata):
                    writer.add_metadata(record.name, dict(record.metadata))
            writer.finish()
        partial.replace(target)
    except OSError as exc:
        partial.unlink(missing_ok=True)
        raise RecordingError(f"{target}: cannot write: {exc.strerror}") from None
    return written, records.problem
