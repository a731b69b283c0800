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
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any, BinaryIO

from mcap.data_stream import ReadDataStream
from mcap.exceptions import McapError
from mcap.opcode import Opcode
from mcap.reader import make_reader
from mcap.records import Channel, Footer, McapRecord, Message, Metadata, Schema
from mcap.summary import Summary
from mcap.writer import Writer

from zccm.errors import ZccmError
from zccm.files import FileRuleError, regular_input, written

MAGIC = b"\x89MCAP0\r\n"
# The most memory one record may take once read and unpacked (a chunk, or a message in it):
# every length a file states is checked against what is left of the file and against this
# before anything is allocated, so 81 bytes claiming a chunk of 2^45 bytes, or a zstd bomb,
# end the read with a problem instead of a MemoryError. zccm's writer makes 1 MB chunks.
MEMORY_BUDGET = 256 << 20
RECORD_HEAD = struct.Struct("<BQ")
CHUNK_HEAD = struct.Struct("<QQQII")  # start, end, uncompressed size, crc, compression length
# the records that are read (chunks are opened by Records); the others (indexes, statistics,
# attachments) are skipped unread
READERS: dict[int, Callable[[ReadDataStream, int], McapRecord]] = {
    Opcode.SCHEMA: lambda stream, _: Schema.read(stream),
    Opcode.CHANNEL: lambda stream, _: Channel.read(stream),
    Opcode.MESSAGE: Message.read,
    Opcode.METADATA: lambda stream, _: Metadata.read(stream),
    Opcode.FOOTER: lambda stream, _: Footer.read(stream),
}
# what a damaged record can raise from inside the mcap record readers
BROKEN = (McapError, EOFError, struct.error, ValueError, KeyError, IndexError, RuntimeError,
          OverflowError)


class RecordingError(ZccmError):
    """A recording that cannot be written, read or replayed as asked."""


class Damaged(Exception):
    """Where and why a file cannot be read further."""


def check_input(path: Path) -> None:
    """A readable MCAP file, or a RecordingError that says what it is instead."""
    try:
        regular_input(path, "recording")
    except FileRuleError as exc:
        raise RecordingError(str(exc).removeprefix("recording ")) from None
    try:
        with path.open("rb") as stream:
            head = stream.read(len(MAGIC))
    except OSError as exc:
        raise RecordingError(f"{path}: cannot read: {exc.strerror}") from None
    if head != MAGIC:
        what = "an empty file" if not head else "not an MCAP recording (no MCAP magic)"
        raise RecordingError(f"{path}: {what}")


def _megabytes(size: int) -> str:
    if size < 1_000_000:
        return f"{size} bytes"
    return f"{size / 1e6:.1f} MB" if size < 1e15 else f"{size:.3g} bytes"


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
            size = os.fstat(stream.fileno()).st_size
            good = len(MAGIC)  # the offset after the last whole record
            stream.seek(good)
            try:
                while True:
                    head = stream.read(RECORD_HEAD.size)
                    if len(head) < RECORD_HEAD.size:
                        self.problem = f"ends at byte {good} without its footer"
                        return
                    opcode, length = RECORD_HEAD.unpack(head)
                    left = size - good - RECORD_HEAD.size
                    if length > left:
                        if opcode == Opcode.CHUNK:  # a recorder killed in mid-chunk
                            yield from _salvage(stream.read(min(left, MEMORY_BUDGET)))
                        raise Damaged(f"cut or damaged at byte {good} (a record of"
                                      f" {_megabytes(length)}, {_megabytes(left)} left)")
                    body = _body(stream, length, good)
                    if opcode == Opcode.CHUNK:
                        compression, stated, data = _chunk(body, good)
                        self.compressions.add(compression)
                        yield from _chunk_records(compression, stated, data, good)
                        good = stream.tell()
                        continue
                    record = _record(opcode, body, good)
                    if record is not None:
                        yield record
                    if isinstance(record, Footer):
                        self.complete = True
                        return
                    good = stream.tell()
            except Damaged as exc:
                self.problem = str(exc)


def _body(stream: BinaryIO, length: int, at: int) -> bytes:
    if length > MEMORY_BUDGET:
        raise Damaged(f"damaged at byte {at} (a record of {_megabytes(length)}, more than the"
                      f" {_megabytes(MEMORY_BUDGET)} a record may take)")
    return stream.read(length)


def _record(opcode: int, body: bytes, at: int) -> McapRecord | None:
    reader = READERS.get(opcode)
    if reader is None:
        return None
    try:
        return reader(ReadDataStream(io.BytesIO(body)), len(body))
    except BROKEN as exc:
        raise Damaged(f"damaged at byte {at} (record 0x{opcode:02x}:"
                      f" {type(exc).__name__})") from None


def _chunk(body: bytes, at: int, *, cut: bool = False) -> tuple[str, int, memoryview]:
    """A chunk record's compression, stated unpacked size and data (not copied); ``cut``:
    the record is cut short, its data is what there is."""
    try:
        _, _, stated, _, name_length = CHUNK_HEAD.unpack_from(body)
        name_end = CHUNK_HEAD.size + name_length
        compression = body[CHUNK_HEAD.size:name_end].decode()
        (length,) = struct.unpack_from("<Q", body, name_end)
    except (struct.error, UnicodeDecodeError):
        raise Damaged(f"damaged at byte {at} (a chunk's header)") from None
    data = memoryview(body)[name_end + 8:name_end + 8 + length]
    if len(data) != length and not cut:
        raise Damaged(f"damaged at byte {at} (a chunk whose data runs past its record)")
    return compression, stated, data


def _chunk_records(compression: str, stated: int, data: memoryview,
                   at: int) -> Iterator[McapRecord]:
    if stated > MEMORY_BUDGET:
        raise Damaged(f"damaged at byte {at} (a chunk of {_megabytes(stated)} unpacked, more"
                      f" than the {_megabytes(MEMORY_BUDGET)} a record may take)")
    inner = _inflate(compression, data, stated, at)
    if len(inner) != stated:
        raise Damaged(f"damaged at byte {at} (a chunk that unpacks to other than the"
                      f" {stated} bytes it states)")
    yield from _inner(inner, at)


def _inner(data: bytes, at: int) -> Iterator[McapRecord]:
    """The records inside a chunk's bytes, each bounded by what is left of them, read from
    one stream over them (a frame of a few MB is copied once, into its message)."""
    stream = io.BytesIO(data)
    reader = ReadDataStream(stream)
    offset = 0
    while offset + RECORD_HEAD.size <= len(data):
        opcode, length = RECORD_HEAD.unpack_from(data, offset)
        offset += RECORD_HEAD.size
        if length > len(data) - offset:
            raise Damaged(f"damaged in the chunk at byte {at} (a record longer than the chunk)")
        parse = READERS.get(opcode) if opcode != Opcode.CHUNK else None
        if parse is not None:
            stream.seek(offset)
            try:
                record = parse(reader, length)
            except BROKEN as exc:
                raise Damaged(f"damaged in the chunk at byte {at} (record 0x{opcode:02x}:"
                              f" {type(exc).__name__})") from None
            if stream.tell() > offset + length:
                raise Damaged(f"damaged in the chunk at byte {at} (record 0x{opcode:02x} runs"
                              " past its length)")
            yield record
        offset += length


def _salvage(body: bytes) -> Iterator[McapRecord]:
    """The complete records of a chunk cut short, as far as its bytes go."""
    try:
        compression, stated, data = _chunk(body, 0, cut=True)
        inner = _inflate(compression, data, min(stated, MEMORY_BUDGET), 0, partial=True)
        yield from _inner(inner, 0)
    except Damaged:
        return


def _inflate(compression: str, data: memoryview, limit: int, at: int, *,
             partial: bool = False) -> bytes:
    """A chunk's bytes unpacked, never more than ``limit`` (plus one, to tell it was more);
    ``partial``: the data is cut, keep what comes out of it."""
    if compression == "":
        return bytes(data[:limit + 1])
    try:
        if compression == "zstd":
            import zstandard

            if not partial and zstandard.frame_content_size(data) == limit:
                # one frame that states the size the chunk states: unpacked at once, into a
                # buffer of that size, still refused if it holds more
                return zstandard.ZstdDecompressor().decompress(data)
            reader = zstandard.ZstdDecompressor().stream_reader(io.BytesIO(data),
                                                                read_across_frames=True)
            parts, size = [], 0
            while size <= limit:
                try:
                    part = reader.read(min(1 << 20, limit + 1 - size))
                except zstandard.ZstdError:
                    if partial:
                        break
                    raise
                if not part:
                    break
                parts.append(part)
                size += len(part)
            return b"".join(parts)
        if compression == "lz4":
            import lz4.frame

            return lz4.frame.LZ4FrameDecompressor().decompress(data, max_length=limit + 1)
    except Exception as exc:  # the decompressors' own errors: a damaged chunk
        raise Damaged(f"damaged at byte {at} (a {compression} chunk that does not unpack:"
                      f" {type(exc).__name__})") from None
    raise Damaged(f"damaged at byte {at} (a chunk compressed as '{compression[:20]}', which"
                  " MCAP does not define)")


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


def read_summary(path: Path) -> Summary | None:
    """A finished file's summary section (its channels, schemas and statistics, read without
    the messages); None for a file without one, an unfinished recording."""
    try:
        with path.open("rb") as stream:
            return make_reader(stream).get_summary()
    except Exception:  # no footer or summary to read: the caller reads the file through
        return None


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

    ``target`` has been checked by the output rule (zccm/files.py): not the source, not a
    device; the copy is written to its partial file and renamed into place when done.
    """
    source, target = Path(source), Path(target)
    records = Records(source)
    written_count = 0
    try:
        with written(target, inputs=[source]) as stream:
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
                    written_count += 1
                elif isinstance(record, Metadata):
                    writer.add_metadata(record.name, dict(record.metadata))
            writer.finish()
    except OSError as exc:
        raise RecordingError(f"{target}: cannot write: {exc.strerror}") from None
    return written_count, records.problem
