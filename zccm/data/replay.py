"""Replaying a recording: its samples back on their keys, at recorded timing scaled by a rate.

Each sample goes out as it travelled: the recorded JSON as is, a Foxglove-shaped channel turned
back into its type first, a blob back into raw bytes and header; with a fresh envelope that
keeps the sender's publish time and sequence number, so sinks type-check and count as they
would live. Admin events are never replayed (they would confuse a live launcher); the
deployment clock only with ``clock``. A message that does not decode is skipped and counted.
"""

from __future__ import annotations

import json
import math
import os
import socket
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

import zenoh
from mcap.records import Schema as McapSchema

from zccm.data.mcapfile import RecordingError, Records, messages
from zccm.data.recording import key_matches, selected
from zccm.errors import clipped
from zccm.model import foxglove
from zccm.model.message import Envelope, load_json, message_type
from zccm.wire import keys, protocol
from zccm.wire.protocol import REPLAY_OPS, ReplayStatus

SPIN = 0.002  # s before a sample's time at which the player stops sleeping and spins


@dataclass
class ReplayStats:
    published: int = 0
    skipped: dict[str, int] = field(default_factory=dict)  # reason -> count
    errors_ms: list[float] = field(default_factory=list)  # publish time minus its target

    def skip(self, reason: str) -> None:
        self.skipped[reason] = self.skipped.get(reason, 0) + 1


@dataclass
class Sample:
    key: str
    encoding: str
    payload: bytes
    attachment_header: bytes
    log_ns: int
    publish_ns: int
    sequence: int


class PlayControl:
    """Pause, resume and step for a player, from keys on a terminal or a query on the
    domain, as ros2 bag play's pause, resume and play_next: paused, the player holds the next
    message and its pace; each step lets one message out at once."""

    def __init__(self, *, paused: bool = False) -> None:
        self._changed = threading.Condition()
        self.paused = paused
        self._steps = 0

    def pause(self) -> None:
        with self._changed:
            self.paused = True

    def resume(self) -> None:
        with self._changed:
            self.paused, self._steps = False, 0
            self._changed.notify_all()

    def toggle(self) -> None:
        self.resume() if self.paused else self.pause()

    def step(self) -> None:
        """One message now, the player staying paused (pausing it if it was playing)."""
        with self._changed:
            self.paused = True
            self._steps += 1
            self._changed.notify_all()

    def gate(self, stop: threading.Event) -> tuple[float, bool]:
        """Wait while paused; (seconds waited, whether a step let this message out)."""
        began = time.perf_counter()
        with self._changed:
            while self.paused and not self._steps and not stop.is_set():
                self._changed.wait(0.1)
            stepped = self.paused and self._steps > 0
            if stepped:
                self._steps -= 1
        return time.perf_counter() - began, stepped


def player_name() -> str:
    """This process's name as a player on the domain: host and process id."""
    host = "".join(c if c.isalnum() or c in "-_" else "-" for c in socket.gethostname())
    return f"{host or 'host'}-{os.getpid()}"


def serve_control(session: zenoh.Session, control: PlayControl, name: str,
                  status: Callable[[], tuple[str, float, int]]) -> zenoh.Queryable:
    """Answer ``zccm/@replay/NAME/OP`` (REPLAY_OPS): the op done, then the player's status;
    ``status()`` gives (file, seconds into it, messages published)."""

    def answer(query: zenoh.Query) -> None:
        op = str(query.key_expr).rsplit("/", 1)[-1]
        if op not in REPLAY_OPS:
            protocol.refuse(query, "UnknownOp", f"no replay op '{op}' (ops:"
                                                f" {', '.join(REPLAY_OPS)})")
            return
        if op != "status":
            if not protocol.names_one_key(query):
                return
            getattr(control, op)()
        file, offset, published = status()
        protocol.answer(query, ReplayStatus(player=name, paused=control.paused, file=file,
                                            offset_s=round(offset, 3), published=published))

    return session.declare_queryable(keys.replay_control(name, "*"), answer)


class Player:
    """Reads a recording back (``samples``) and, with a session, puts each message on its
    key again at the recorded timing scaled by ``rate`` (``run``)."""

    def __init__(self, session: zenoh.Session | None, path: Path, *, rate: float = 1.0,
                 topics: list[str] | None = None, exclude: list[str] | None = None,
                 start: float | None = None, end: float | None = None, loop: bool = False,
                 remap: dict[str, str] | None = None, clock: bool = False,
                 stop: threading.Event | None = None, within: list[str] | None = None,
                 timing: str = "log", admin: bool = False,
                 control: PlayControl | None = None,
                 announce: Callable[[], None] | None = None) -> None:
        """``within``: keys must also match one of these (the outputs of replaced instances);
        ``admin``: read the instances' admin events and logs too (an export; replay leaves
        them out, since the instances that made them are not running);
        ``timing``: pace by the MCAP log time ("log", wall time when recorded) or by each
        message's own stamp ("stamp", the deployment clock, simulated time in a plan with a
        clock source); a message without a stamp keeps the pace of the one before it;
        ``control``: pause and step it while it plays; ``announce``: called once, before
        the first message goes out (a replay that selects nothing says only that)."""
        if timing not in ("log", "stamp"):
            raise RecordingError(f"--timing {timing}: expected log or stamp")
        self.timing = timing
        if not rate >= 0 or rate == float("inf"):
            raise RecordingError(f"--rate {rate}: must be 0 (as fast as possible) or more")
        if start is not None and end is not None and end <= start:
            raise RecordingError(f"--end {end:g} must come after --start {start:g}")
        self.session, self.path, self.rate = session, Path(path), rate
        self.topics = list(topics or [])
        self.exclude = [*(exclude or []), *(() if admin else (keys.ADMIN_GLOB,))]
        if not clock:
            self.exclude.append(keys.CLOCK_GLOB)
        self.within = within
        if within is not None and clock:
            self.within = [*within, keys.CLOCK_GLOB]
        self.start, self.end, self.loop = start, end, loop
        self.remap = remap or {}
        self.stop = stop or threading.Event()
        self.stats = ReplayStats()
        self.control = control
        self.announce = announce
        self._publishers: dict[tuple[str, str], zenoh.Publisher] = {}
        self._keys_checked: dict[str, bool] = {}
        self._schemas: dict[int, dict] = {}
        self.span = 0.0  # s from the file's first message to the last one read

    def samples(self) -> Iterator[Sample]:
        """The selected samples of the file, in recorded order, ready for the wire: read as
        they are played, so a recording of any size replays in the memory of one sample."""
        records = Records(self.path)
        first: int | None = None
        for schema, channel, record in messages(records):
            first = record.log_time if first is None else first
            offset = self.span = (record.log_time - first) / 1e9
            if self.start is not None and offset < self.start:
                continue
            if self.end is not None and offset > self.end:
                break
            if not selected(channel.topic, self.topics, self.exclude):
                continue
            if self.within is not None and not key_matches(channel.topic, self.within):
                continue
            if channel.metadata.get("zccm.kind") == "derived":
                continue  # written for Foxglove beside a message (a pose's frame): not data
            if not self._publishable(channel.topic):
                continue
            sample = self._to_wire(schema, channel.topic, channel.message_encoding,
                                   dict(channel.metadata), record)
            if sample is not None:
                yield sample
        if records.problem:
            self.stats.skip(f"the file {records.problem}; replayed what precedes")

    def _schema(self, schema: McapSchema | None) -> dict:
        """A channel's schema as written, parsed once."""
        if schema is None:
            return {}
        if schema.id not in self._schemas:
            self._schemas[schema.id] = json.loads(schema.data)
        return self._schemas[schema.id]

    def _to_wire(self, schema: McapSchema | None, topic: str, message_encoding: str,
                 metadata: dict[str, str], record: object) -> Sample | None:
        schema_name = schema.name if schema is not None else ""
        channel = f"channel {clipped(topic, 120)}"  # as the skips name it
        if message_encoding != "json":
            self.stats.skip(f"{channel}: message encoding '{message_encoding}' is not json")
            return None
        kind = metadata.get("zccm.kind", "json")
        cls = message_type(metadata.get("zccm.type", ""))
        # the type's current wire name, also for a recording made under a former one
        encoding = (cls.wire_encoding() if cls is not None
                    else metadata.get("zccm.encoding", "application/json"))
        data: bytes = record.data  # type: ignore[attr-defined]
        header = b""
        try:
            if kind == "blob":
                shape = json.loads(data)
                recorded = shape["header"]  # JSON text; an object in files of release 0.1
                recorded = json.loads(recorded) if isinstance(recorded, str) else recorded
                header = json.dumps(recorded).encode() if recorded else b""
                data = foxglove.decode_bytes(shape["data"])
            elif kind == "wrapped":
                data = json.loads(data)["json"].encode()
            elif kind == "shaped" and cls is None:  # undone by the file's own schema
                data = json.dumps(foxglove.from_file(json.loads(data),
                                                     self._schema(schema))).encode()
            elif kind == "shaped":
                data, header = cls.model_validate(  # type: ignore[union-attr]
                    foxglove.from_file(json.loads(data), self._schema(schema))).encode()
            elif kind == "foxglove":
                if cls is None:
                    self.stats.skip(f"{channel}: type {metadata.get('zccm.type')}"
                                    " is not registered here")
                    return None
                shaped = cls.from_foxglove(json.loads(data))  # type: ignore[attr-defined]
                data, header = shaped.encode()
            elif cls is not None:
                cls.decode(data)  # validated, as a receiver would
        except Exception as exc:  # a recorded message that does not match its schema
            self.stats.skip(f"{channel}: a message does not match {schema_name}: "
                            f"{type(exc).__name__}")
            return None
        return Sample(self._remapped(topic), encoding, data, header,
                      record.log_time, record.publish_time,  # type: ignore[attr-defined]
                      record.sequence)  # type: ignore[attr-defined]

    def _publishable(self, topic: str) -> bool:
        """A channel is published on its (remapped) key only if that is one valid key."""
        known = self._keys_checked.get(topic)
        if known is None:
            key = self._remapped(topic)
            try:
                zenoh.KeyExpr(key)
                known = keys.is_concrete(key) and keys.is_carried(key)
            except zenoh.ZError:
                known = False
            self._keys_checked[topic] = known
        if not known:
            self.stats.skip(f"channel {clipped(topic, 120)}: not a key that can be published on")
        return known

    def _remapped(self, key: str) -> str:
        """OLD=NEW renames a key, or every key under OLD as a prefix."""
        for old, new in self.remap.items():
            prefix = old.rstrip("/")
            if key == prefix or key.startswith(prefix + "/"):
                return new.rstrip("/") + key[len(prefix):]
        return key

    def _publisher(self, key: str, encoding: str) -> zenoh.Publisher:
        found = self._publishers.get((key, encoding))
        if found is None:
            assert self.session is not None, "a Player without a session only reads"
            found = self.session.declare_publisher(  # express: timing is the point here
                key, encoding=zenoh.Encoding(encoding),
                congestion_control=zenoh.CongestionControl.BLOCK, express=self.rate > 0)
            self._publishers[(key, encoding)] = found
        return found

    def run(self) -> ReplayStats:
        try:
            while self._play(self.samples()) and self.loop and not self.stop.is_set():
                pass
        finally:
            for publisher in self._publishers.values():
                publisher.undeclare()
        if self.stats.published == 0 and self.start is not None and self.start > self.span:
            raise RecordingError(f"--start {self.start:g} is past the end of {self.path}"
                                 f" ({self.span:.3f} s long)")
        return self.stats

    def _play(self, samples: Iterator[Sample]) -> bool:
        """Publish at the recorded pace; False if there was nothing to publish."""
        origin_log: int | None = None
        origin_wall = time.perf_counter() + 0.05
        paced, target = 0, 0.0
        for sample in samples:
            if self.stop.is_set():
                return True
            if self.timing == "stamp":
                stamp = stamp_ns(sample)
                paced = stamp if stamp is not None else paced
            else:
                paced = sample.log_ns
            if origin_log is None:
                origin_log = paced
                if self.announce is not None:
                    self.announce()
                    self.announce = None
            while True:  # until this sample's turn: its time come, or a step
                stepped = False
                if self.control is not None:
                    waited, stepped = self.control.gate(self.stop)
                    # paused time is no part of the recording's pace; a stepped message goes
                    # now, and the pace goes on from it
                    origin_wall += waited
                    if stepped and self.rate > 0:
                        origin_wall = time.perf_counter() - (paced - origin_log) / 1e9 / \
                            self.rate
                if self.stop.is_set():
                    return True
                if self.rate == 0 or stepped:
                    break
                target = origin_wall + (paced - origin_log) / 1e9 / self.rate
                if self._wait_until(target):
                    break
            attachment = Envelope(time.time_ns(), sample.publish_ns, sample.sequence,
                                  sample.attachment_header).pack()
            self._publisher(sample.key, sample.encoding).put(sample.payload,
                                                             attachment=attachment)
            if self.rate > 0 and not stepped:
                self.stats.errors_ms.append((time.perf_counter() - target) * 1e3)
            self.stats.published += 1
        return origin_log is not None

    def _wait_until(self, target: float) -> bool:
        """Sleep, then spin, to ``target``; False if paused or stopped on the way."""
        while (ahead := target - time.perf_counter()) > SPIN:
            if self.stop.is_set() or (self.control is not None and self.control.paused):
                return False
            time.sleep(min(ahead - SPIN, 0.1))
        while time.perf_counter() < target:
            pass
        return True


def stamp_ns(sample: Sample) -> int | None:
    """A sample's own stamp (its ``stamp`` field, in its JSON or a blob's header), in ns."""
    text = sample.attachment_header if sample.attachment_header else sample.payload
    try:
        value = load_json(text).get("stamp")
    except (ValueError, AttributeError):
        return None
    finite = isinstance(value, int | float) and math.isfinite(value) and 0 <= value < 9e9
    return round(value * 1e9) if finite else None
