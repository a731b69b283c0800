"""Recording a deployment to MCAP through Zenoh, like any other subscriber, and reading it back.

One channel per key. Each message goes into the file as JSON (message encoding ``json``,
schema encoding ``jsonschema``) in a form Foxglove's reader takes: a type's own JSON Schema
shaped by ``foxglove.shaped`` and the message by ``foxglove.to_file``; types with a Foxglove
shape (``to_foxglove``: images, poses) in that shape, so Foxglove's panels show them; raw
blobs as a JSON header and base64 bytes; JSON of a type this host cannot import as its text.
logTime is the receive time, publishTime the sender's (from the envelope), sequence the
sender's sequence number. The writer closes a chunk at least every half second, so a
recorder killed outright loses at most that; ``recover`` finishes such a file
(zccm/data/mcapfile.py). Liveliness and admin requests are not samples and are never recorded.
"""

from __future__ import annotations

import fnmatch
import json
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

import zenoh
from mcap.writer import CompressionType, Writer

from zccm.data.mcapfile import RecordingError
from zccm.deploy.plan import Plan
from zccm.errors import DecodeError
from zccm.model import foxglove
from zccm.model.message import Envelope, message_type, split_encoding
from zccm.model.message import Message as ZccmMessage
from zccm.wire import keys
from zccm.wire.batch import messages_of

COMPRESSION = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4,
               "none": CompressionType.NONE}
FLUSH_EVERY = 0.5  # s: the most a killed recorder loses
QUEUE_DEPTH = 200_000
BLOB_SCHEMA = {"type": "object", "properties": {"header": foxglove.JSON_TEXT,
                                                "data": foxglove.BYTES},
               "required": ["header", "data"]}
WRAPPED_SCHEMA = {"type": "object", "properties": {"json": foxglove.JSON_TEXT},
                  "required": ["json"]}


def run_metadata(plan: Plan | None, domain_file: str | None) -> dict[str, str]:
    """What a recording stores about what produced it: the plan as written and as resolved,
    its overrides, and the domain file."""
    meta = {"domain": Path(domain_file).read_text() if domain_file else "embedded default",
            "overrides": json.dumps(plan.overrides if plan else [])}
    if plan is not None:
        meta |= {"plan_path": str(plan.source.resolve()), "plan": plan.text,
                 "plan_resolved": json.dumps(plan.document)}
    return meta


def key_matches(key: str, patterns: list[str]) -> bool:
    """Globs match the whole key or the part after ``zccm/<deployment>/`` (``camera/*``)."""
    tail = keys.within_deployment(key)
    return any(fnmatch.fnmatchcase(key, p) or fnmatch.fnmatchcase(tail, p) for p in patterns)


def selected(key: str, topics: list[str], exclude: list[str]) -> bool:
    if keys.is_liveliness(key):
        return False
    if topics and not key_matches(key, topics):
        return False
    return not key_matches(key, exclude)


@dataclass
class ChannelInfo:
    id: int
    # "shaped" (foxglove.to_file of the JSON), "foxglove" (converted), "blob" (header +
    # base64), "wrapped" (JSON of a type not importable here, as text); files of release 0.1
    # also have "json" (as received)
    kind: str
    cls: type[ZccmMessage] | None  # for "foxglove": the type to decode before converting
    schema: dict = field(default_factory=dict)  # the schema written
    schema_name: str = ""
    type_name: str = ""


@dataclass
class RecordStats:
    written: int = 0
    files: list[Path] = field(default_factory=list)
    undecodable: int = 0


class Recorder:
    """Subscribes to a deployment's keys (or all) and writes what arrives to MCAP files."""

    def __init__(self, session: zenoh.Session, path: Path, *, deployment: str = "*",
                 topics: list[str] | None = None, exclude: list[str] | None = None,
                 compression: str = "zstd", split_size_mb: float | None = None,
                 split_duration: float | None = None,
                 metadata: dict[str, str] | None = None) -> None:
        if compression not in COMPRESSION:
            raise RecordingError(f"--compression {compression}: expected one of "
                                 f"{', '.join(COMPRESSION)}")
        self.session, self.path, self.deployment = session, Path(path), deployment
        self.topics, self.exclude = list(topics or []), list(exclude or [])
        self.compression = COMPRESSION[compression]
        self.split_size = split_size_mb * 1e6 if split_size_mb else None
        self.split_duration = split_duration
        self.metadata = metadata or {}
        self.stats = RecordStats()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._subscribers: list[zenoh.Subscriber[Any]] = []

    # -- files -----------------------------------------------------------------------------
    def _file_path(self) -> Path:
        if self.split_size is None and self.split_duration is None:
            return self.path
        return self.path.with_name(f"{self.path.stem}-{len(self.stats.files):04d}"
                                   f"{self.path.suffix or '.mcap'}")

    def _open(self) -> None:
        path = self._file_path()
        self._stream: IO[bytes] = path.open("wb")
        self._writer = Writer(self._stream, compression=self.compression)
        self._writer.start(profile="", library="zccm")
        if self.metadata:  # what produced the recording: plan, overrides, domain
            self._writer.add_metadata("zccm", self.metadata)
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, ChannelInfo] = {}
        self._derived: dict[str, int] = {}  # channels of foxglove_extras, by key
        self._opened = time.monotonic()
        self._flushed = time.monotonic()
        self.stats.files.append(path)

    def _close(self) -> None:
        self._writer.finish()
        self._stream.close()

    # -- the loop --------------------------------------------------------------------------
    def start(self) -> None:
        self._open()
        # Zenoh's wildcards never match a chunk that starts with @: the clock and the admin
        # events need patterns of their own.
        for pattern in (keys.deployment_data(self.deployment), keys.clock(self.deployment),
                        keys.admin_events(self.deployment)):
            self._subscribers.append(self.session.declare_subscriber(
                pattern, zenoh.handlers.FifoChannel(QUEUE_DEPTH)))
        self._thread = threading.Thread(target=self._loop, name="zccm-recorder", daemon=True)
        self._thread.start()

    def stop(self) -> RecordStats:
        """Write what is queued, finish the file properly."""
        if self._thread is not None:
            self._stop.set()
            self._thread.join()
        self._close()
        return self.stats

    def _loop(self) -> None:
        channels = [subscriber.handler for subscriber in self._subscribers]
        while True:
            taken = 0
            for channel in channels:
                for _ in range(256):
                    sample = channel.try_recv()
                    if sample is None:
                        break
                    taken += 1
                    self._write(sample, time.time_ns())
            self._maybe_flush()
            if not taken:
                if self._stop.is_set():
                    break
                time.sleep(0.001)
        for channel in channels:  # what arrived before the stop
            while (sample := channel.try_recv()) is not None:
                self._write(sample, time.time_ns())
        for subscriber in self._subscribers:
            subscriber.undeclare()

    def _maybe_flush(self) -> None:
        now = time.monotonic()
        if now - self._flushed >= FLUSH_EVERY:
            self._writer.flush()
            self._flushed = now
        size = self._stream.tell()
        if ((self.split_size and size >= self.split_size)
                or (self.split_duration and now - self._opened >= self.split_duration)):
            self._close()
            self._open()

    def _write(self, sample: zenoh.Sample, received_ns: int) -> None:
        """One message per MCAP record: a batch (zccm/wire/batch.py) is written as the
        messages it holds."""
        key = str(sample.key_expr)
        if not selected(key, self.topics, self.exclude):
            return
        try:
            messages = messages_of(sample)
        except DecodeError:
            self.stats.undecodable += 1
            return
        for encoding, payload, head in messages:
            self._write_one(key, encoding, payload,
                            Envelope.unpack(head) if head is not None else None, received_ns)

    def _write_one(self, key: str, encoding: str, payload: bytes, envelope: Envelope | None,
                   received_ns: int) -> None:
        info = self._channels.get(key) or self._channel(key, encoding, payload, envelope)
        data = foxglove_data(info, payload, envelope)
        if data is None:
            self.stats.undecodable += 1
            return
        published = envelope.wall_ns if envelope is not None else received_ns
        sequence = envelope.seq % 2**32 if envelope is not None else 0
        self._writer.add_message(info.id, log_time=received_ns, data=data,
                                 publish_time=published, sequence=sequence)
        self.stats.written += 1
        for suffix, schema_name, shape in foxglove_extras(info, payload, envelope):
            channel = self._derived.get(f"{key}/{suffix}")
            if channel is None:
                channel = self._derived[f"{key}/{suffix}"] = self._register(
                    f"{key}/{suffix}", schema_name, foxglove.SCHEMAS[schema_name],
                    {"zccm.kind": "derived", "zccm.from": key})
            self._writer.add_message(channel, log_time=received_ns,
                                     data=json.dumps(shape).encode(), publish_time=published,
                                     sequence=sequence)

    def _channel(self, key: str, encoding: str, payload: bytes,
                 envelope: Envelope | None) -> ChannelInfo:
        form = channel_form(encoding, payload, envelope)
        form.id = self._register(key, form.schema_name, form.schema, {
            "zccm.encoding": encoding, "zccm.type": form.type_name, "zccm.kind": form.kind})
        self._channels[key] = form
        return form

    def _register(self, key: str, schema_name: str, schema: dict,
                  metadata: dict[str, str]) -> int:
        schema_id = self._schemas.get(schema_name)
        if schema_id is None:
            schema_id = self._writer.register_schema(schema_name, "jsonschema",
                                                     json.dumps(schema).encode())
            self._schemas[schema_name] = schema_id
        return self._writer.register_channel(key, "json", schema_id, metadata)


def channel_form(encoding: str, payload: bytes, envelope: Envelope | None) -> ChannelInfo:
    """How a key's messages are written for Foxglove (a file or the live view), from its
    first sample."""
    base, type_name = split_encoding(encoding)
    cls = message_type(type_name)
    kind, schema_name, schema = "wrapped", type_name or "unknown", WRAPPED_SCHEMA
    if cls is not None:
        kind, schema = "shaped", foxglove.shaped(cls.model_json_schema(mode="serialization"))
        example = _decode(cls, payload, envelope)
        if example is not None and hasattr(example, "to_foxglove"):
            schema_name, _ = example.to_foxglove()
            kind, schema = "foxglove", foxglove.SCHEMAS[schema_name]
        elif cls.__blob_field__ is not None:
            kind, schema = "blob", BLOB_SCHEMA
    elif base != "application/json":
        kind, schema = "blob", BLOB_SCHEMA
    return ChannelInfo(0, kind, cls, schema, schema_name, type_name)


def foxglove_extras(info: ChannelInfo, payload: bytes,
                    envelope: Envelope | None) -> list[tuple[str, str, dict[str, Any]]]:
    """What a message adds for Foxglove beside itself (a pose's frame transform), each
    (channel suffix, schema name, shape); written on channels of their own, never replayed."""
    if info.cls is None or not hasattr(info.cls, "foxglove_extras"):
        return []
    message = _decode(info.cls, payload, envelope)
    return [] if message is None else message.foxglove_extras()  # type: ignore[attr-defined]


def foxglove_data(info: ChannelInfo, payload: bytes, envelope: Envelope | None) -> bytes | None:
    """A sample's JSON in its channel's form; None if it does not decode."""
    if info.kind == "wrapped":
        return json.dumps({"json": payload.decode("utf-8", "replace")}).encode()
    if info.kind == "shaped":
        try:
            return json.dumps(foxglove.to_file(json.loads(payload), info.schema),
                              separators=(",", ":")).encode()
        except ValueError:
            return None
    header = envelope.header if envelope is not None else b""
    if info.kind == "blob":
        try:
            header_json = json.loads(header) if header else {}
        except ValueError:
            return None
        return json.dumps({"header": json.dumps(header_json),
                           "data": foxglove.encode_bytes(payload)}).encode()
    assert info.cls is not None
    message = _decode(info.cls, payload, envelope)
    if message is None:
        return None
    _, shape = message.to_foxglove()  # type: ignore[attr-defined]
    return json.dumps(shape).encode()


def _decode(cls: type[ZccmMessage], payload: bytes,
            envelope: Envelope | None) -> ZccmMessage | None:
    try:
        return cls.decode(payload, envelope.header if envelope is not None else b"")
    except Exception:  # a payload that does not match its type is counted, not raised
        return None
