"""Recording a deployment to MCAP through Zenoh, like any other subscriber, and reading it back.

One channel per key. Each message goes into the file as JSON (message encoding ``json``,
schema encoding ``jsonschema``) in a form Foxglove's reader takes: a type's own JSON Schema
shaped by ``foxglove.shaped`` and the message by ``foxglove.to_file``; types with a Foxglove
shape (``to_foxglove``: images, poses) in that shape, so Foxglove's panels show them; raw
blobs as a JSON header and base64 bytes; JSON of a type not registered here as its text.
logTime is the receive time, publishTime the sender's (from the envelope), sequence the
sender's sequence number, by which the recorder also counts what it never heard (``Gaps``).
The file is NAME.partial until the recording ends. The writer closes a chunk at least every
half second, so a recorder killed outright loses at most that;
``recover`` finishes such a file (zccm/data/mcapfile.py). Liveliness and admin requests are
not samples and are never recorded.

Anyone on the domain can put a sample: one that cannot be decoded, stamped or written is
dropped, counted by key and reason, logged once per key, and the recording goes on.
"""

from __future__ import annotations

import contextlib
import fnmatch
import json
import logging
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

import zenoh
from mcap.writer import CompressionType, Writer

from zccm.data.mcapfile import RecordingError
from zccm.deploy.plan import Plan
from zccm.deploy.yamlsrc import MAX_BYTES
from zccm.errors import DecodeError, ZccmError, clipped
from zccm.files import check_output, finish_partial, open_partial, partial_of, read_bounded
from zccm.model import foxglove
from zccm.model.message import Envelope, message_type, split_encoding
from zccm.model.message import Message as ZccmMessage
from zccm.wire import keys
from zccm.wire.batch import messages_of
from zccm.wire.protocol import LogEvent

log = logging.getLogger("zccm.recording")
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
    its overrides and variables, and the domain file."""
    domain = read_bounded(domain_file, MAX_BYTES, "domain file").decode("utf-8", "replace") \
        if domain_file else "embedded default"
    meta = {"domain": domain,
            "overrides": json.dumps(plan.overrides if plan else []),
            "variables": json.dumps(plan.variables if plan else [])}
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
class Gaps:
    """One sender's sequence numbers as heard, and the ones missing between them: a sample
    lost on the way, or put before this recorder's subscription reached its sender. In a
    recording begun before its run (``from_start``), each sender is expected from 1."""

    last: int = 0
    missing: int = 0
    ranges: list[tuple[int, int]] = field(default_factory=list)  # the first few, to name

    NAMED = 3

    def heard(self, seq: int, from_start: bool) -> None:
        if seq == self.last:  # the same sample twice (two routes to one sender)
            return
        if seq < self.last:  # a sender begun again: an instance restarted, a replay looped
            self.last = 0
        expected = self.last + 1 if self.last or from_start else seq
        if seq > expected:
            self.missing += seq - expected
            if len(self.ranges) < self.NAMED:
                self.ranges.append((expected, seq - 1))
        self.last = seq

    def __str__(self) -> str:
        named = ", ".join(f"{a}" if a == b else f"{a}-{b}" for a, b in self.ranges)
        more = ", ..." if sum(b - a + 1 for a, b in self.ranges) < self.missing else ""
        return f"{self.missing} (sequence numbers {named}{more})"


@dataclass
class RecordStats:
    samples: int = 0  # taken off the subscriptions, selected: each written or dropped
    written: int = 0  # the samples' messages (a batch is several)
    derived: int = 0  # written beside them for Foxglove (a pose's frame, the gathered log)
    files: list[Path] = field(default_factory=list)
    dropped: dict[str, dict[str, int]] = field(default_factory=dict)  # key -> reason -> count
    failure: str = ""  # why the recording ended before it was stopped; empty if it did not
    gaps: dict[str, Gaps] = field(default_factory=dict)  # key -> its sender's numbering

    @property
    def missing(self) -> dict[str, Gaps]:
        return {key: gaps for key, gaps in self.gaps.items() if gaps.missing}

    @property
    def undecodable(self) -> int:
        return sum(sum(reasons.values()) for reasons in self.dropped.values())

    def summary(self) -> list[str]:
        """What a recording says when it ends: true to the files, every drop accounted for."""
        files = ", ".join(map(str, self.files))
        derived = (f" ({self.derived} of them derived for Foxglove: frame transforms and the"
                   " gathered log)") if self.derived else ""
        lines = [f"recorded {self.written + self.derived} messages to {files}{derived}"]
        if self.dropped:
            lines.append(f"dropped {self.undecodable} samples that could not be recorded:")
            for key, reasons in sorted(self.dropped.items()):
                lines += [f"  {clipped(key, 120)}: {n} x {reason}"
                          for reason, n in sorted(reasons.items())]
        if missing := self.missing:
            lines.append(f"warning: {sum(g.missing for g in missing.values())} messages never "
                         "reached the recorder, by their senders' sequence numbers (lost on "
                         "the way, or sent before the recorder was heard):")
            lines += [f"  {clipped(key, 120)}: {gaps}" for key, gaps in sorted(missing.items())]
        if self.failure:
            lines.append(f"the recording stopped early: {self.failure}")
        return lines


class Unrecordable(Exception):
    """A sample that cannot go into the file as it is; its message says why."""


class Recorder:
    """Subscribes to a deployment's keys (or all) and writes what arrives to MCAP files."""

    def __init__(self, session: zenoh.Session, path: Path, *, deployment: str = "*",
                 topics: list[str] | None = None, exclude: list[str] | None = None,
                 compression: str = "zstd", split_size_mb: float | None = None,
                 split_duration: float | None = None,
                 metadata: dict[str, str] | None = None,
                 inputs: tuple[Path, ...] = ()) -> None:
        """``inputs``: the files the run reads (its plan, its domain), never to be written."""
        if compression not in COMPRESSION:
            raise RecordingError(f"--compression {compression}: expected one of "
                                 f"{', '.join(COMPRESSION)}")
        self.session, self.path, self.deployment = session, Path(path), deployment
        self.topics, self.exclude = list(topics or []), list(exclude or [])
        self.compression = COMPRESSION[compression]
        self.split_size = split_size_mb * 1e6 if split_size_mb else None
        self.split_duration = split_duration
        self.metadata = metadata or {}
        self.inputs = inputs
        self.stats = RecordStats()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._subscribers: list[zenoh.Subscriber[Any]] = []
        self._from_start = False

    # -- files -----------------------------------------------------------------------------
    def _file_path(self) -> Path:
        if self.split_size is None and self.split_duration is None:
            return self.path
        return self.path.with_name(f"{self.path.stem}-{len(self.stats.files):04d}"
                                   f"{self.path.suffix or '.mcap'}")

    def _open(self) -> None:
        """The next file, written as NAME.partial until it is finished (zccm/files.py)."""
        path = check_output(self._file_path(), "recording", inputs=self.inputs)
        self._stream: IO[bytes] = open_partial(path)
        self._writing = path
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
        finish_partial(self._stream, self._writing)

    # -- the loop --------------------------------------------------------------------------
    def start(self, *, from_start: bool = False) -> None:
        """``from_start``: the run begins after this, so every sender's first message is its
        number 1, and one not heard is missing."""
        self._from_start = from_start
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
        if self._stream.closed:
            return self.stats
        if self.stats.failure:  # a write failed: what follows it cannot make a whole file
            with contextlib.suppress(OSError):
                self._stream.close()
            self.stats.files[-1] = partial_of(self._writing)  # left for `mcap recover`
            return self.stats
        try:
            if missing := self.stats.missing:  # said in the file too, for whoever opens it
                self._writer.add_metadata("zccm.missing", {
                    key: str(gaps) for key, gaps in missing.items()})
            self._close()
        except (OSError, ValueError) as exc:
            self.stats.failure = f"cannot finish the file: {exc}"
            self.stats.files[-1] = partial_of(self._writing)
        return self.stats

    def _loop(self) -> None:
        """Takes samples until stopped; a sample that cannot be written is dropped and the
        rest goes on. Only the file failing (a full disk) ends the loop early: then the
        subscriptions go at once, so nothing queues up in memory behind a dead writer."""
        channels = [subscriber.handler for subscriber in self._subscribers]
        try:
            while True:
                taken = 0
                for channel in channels:
                    for _ in range(256):
                        sample = channel.try_recv()
                        if sample is None:
                            break
                        taken += 1
                        self._take(sample, time.time_ns())
                self._maybe_flush()
                if not taken:
                    if self._stop.is_set():
                        break
                    time.sleep(0.001)
            for channel in channels:  # what arrived before the stop
                while (sample := channel.try_recv()) is not None:
                    self._take(sample, time.time_ns())
        except (OSError, ValueError, ZccmError) as exc:  # the file, or the next split's
            self.stats.failure = f"cannot write {self._writing}: {exc}"
            log.error("recording: %s; the recording ends here", self.stats.failure)
        finally:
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

    def _take(self, sample: zenoh.Sample, received_ns: int) -> None:
        key = str(sample.key_expr)
        if not selected(key, self.topics, self.exclude):
            return
        self.stats.samples += 1
        try:
            records = self._records(key, sample, received_ns)
        except Unrecordable as exc:
            self._drop(key, str(exc))
            return
        except RecursionError:
            self._drop(key, "nested too deep to convert")
            return
        except Exception as exc:  # whatever a stranger's sample does, the recording goes on
            self._drop(key, f"{type(exc).__name__}: {str(exc)[:120]}")
            return
        for channel, data, publish_time, sequence, derived in records:
            self._writer.add_message(channel, log_time=received_ns, data=data,
                                     publish_time=publish_time, sequence=sequence)
            if derived:
                self.stats.derived += 1
            else:
                self.stats.written += 1

    def _drop(self, key: str, reason: str) -> None:
        reasons = self.stats.dropped.setdefault(key, {})
        if not reasons:
            log.warning("recording: dropped a sample on %s: %s (each further drop on this key"
                        " is counted, and listed when the recording ends)", clipped(key, 120),
                        reason)
        reasons[reason] = reasons.get(reason, 0) + 1

    def _records(self, key: str, sample: zenoh.Sample,
                 received_ns: int) -> list[tuple[int, bytes, int, int, bool]]:
        """Every record a sample becomes (a batch, zccm/wire/batch.py, is the messages it
        holds), built whole before any is written: a sample goes in entirely or not at all."""
        try:
            messages = messages_of(sample)
        except DecodeError as exc:
            raise Unrecordable(f"not a sample or batch zccm can read: {exc}") from None
        out = []
        for encoding, payload, head in messages:
            envelope = Envelope.unpack(head) if head is not None else None
            published = envelope.wall_ns if envelope is not None else received_ns
            if not 0 <= published < 2**63:
                raise Unrecordable(f"its envelope's wall time {published} ns is not a time")
            sequence = envelope.seq % 2**32 if envelope is not None else 0
            if envelope is not None and envelope.seq > 0:
                self.stats.gaps.setdefault(key, Gaps()).heard(envelope.seq, self._from_start)
            info = self._channels.get(key) or self._channel(key, encoding, payload, envelope)
            data = foxglove_data(info, payload, envelope)
            if data is None:
                raise Unrecordable(f"does not decode as {info.type_name or 'its type'}")
            out.append((info.id, data, published, sequence, False))
            for derived, schema_name, shape in foxglove_extras(key, info, payload, envelope):
                channel = self._derived.get(derived)
                if channel is None:
                    channel = self._derived[derived] = self._register(
                        derived, schema_name, foxglove.SCHEMAS[schema_name],
                        {"zccm.kind": "derived", "zccm.from": key})
                out.append((channel, json.dumps(shape).encode(), published, sequence, True))
        return out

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


def foxglove_extras(key: str, info: ChannelInfo, payload: bytes,
                    envelope: Envelope | None) -> list[tuple[str, str, dict[str, Any]]]:
    """What a message adds for Foxglove beside itself, each (channel key, schema name, shape);
    written on channels of their own, never replayed: a pose's frame transform under its own
    key, and every log record once more on the deployment's ``@log``, since a Log panel
    shows one topic."""
    extended = info.cls is LogEvent or hasattr(info.cls, "foxglove_extras")
    if info.cls is None or not extended:
        return []
    message = _decode(info.cls, payload, envelope)
    if message is None:
        return []
    extras = [(f"{key}/{suffix}", schema_name, shape) for suffix, schema_name, shape
              in getattr(message, "foxglove_extras", list)()]
    if isinstance(message, LogEvent):
        extras.append((keys.log(keys.deployment_of(key)), *message.to_foxglove()))
    return extras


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
