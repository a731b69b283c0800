"""Bindings: one class per Zenoh entity a port becomes, as rmw_zenoh has one per publisher,
subscription, service and client.

- ``Publisher`` (an event source): a Zenoh publisher, the envelope, the sequence number.
- ``Subscription`` (an event sink): a Zenoh subscriber with a FIFO channel per key it reads,
  and a pump thread of ours that takes samples out and delivers them under the instance's
  lock (no Python of ours runs on Zenoh's threads for events).
- ``FacetServer`` (a facet): one queryable per operation, with a channel and a pump thread
  that serves its calls under the instance's lock.
- ``Querier`` (a receptacle): the calls to the bound facet, with typed errors.

A runtime builds publishers and queriers before its component (the component's constructor
gets them as plain callables) and the inputs right after, before anything is delivered.
"""

from __future__ import annotations

import itertools
import logging
import threading
import time
from collections.abc import Callable
from functools import partial
from typing import Any, Protocol

import zenoh

from zccm.errors import (
    CallTimeout,
    DecodeError,
    ProviderUnavailable,
    RemoteError,
    Stopped,
    zenoh_reason,
)
from zccm.model.interface import Operation
from zccm.model.lifecycle import LIVE_STATES, State
from zccm.model.message import ENVELOPE, Message, split_encoding
from zccm.model.ports import EventSink, Facet, wrong_type
from zccm.runtime.audience import Audience
from zccm.runtime.batching import Batcher, Flusher
from zccm.runtime.counters import Counters
from zccm.runtime.executor import OnError
from zccm.runtime.handover import LocalSink, deliver_held, enlist, hand_over
from zccm.runtime.link_effects import Channel
from zccm.runtime.lockstep import Activity
from zccm.runtime.shm import SharedMemory
from zccm.wire import keys, protocol
from zccm.wire.batch import batch_encoding, inner_encoding, message_count, unpack_batch

log = logging.getLogger("zccm.bindings")
BLOCK = zenoh.CongestionControl.BLOCK
JSON = zenoh.Encoding("application/json")
# Samples a sink's channel holds before Zenoh holds back the sender: deep for small events,
# shallow for frames so that a slow sink does not hoard gigabytes.
EVENT_DEPTH = 1024
BLOB_DEPTH = 16
BATCH = 64  # events a pump delivers under one taking of the lock


class Lifecycle(Protocol):
    state: State


class DropLog:
    """Drops are counted and logged with key and reason: the first, then every 1000th."""

    def __init__(self, instance: str, counters: Counters) -> None:
        self.instance = instance
        self.counters = counters
        self.last = ""
        self._seen: dict[tuple[str, str], int] = {}

    def __call__(self, key: str, reason: str) -> None:
        self.counters.dropped += 1
        self.last = f"{key}: {reason}"
        seen = self._seen.get((key, reason), 0) + 1
        self._seen[(key, reason)] = seen
        if seen == 1 or seen % 1000 == 0:
            log.warning("%s: dropped a sample on %s: %s (%d so far)", self.instance, key,
                        reason, seen)


class Publisher:
    """``now`` stamps each message on the deployment clock; None where that clock is the
    wall clock, whose stamp is then the wall time already taken for the envelope. With a
    ``flusher``, pushes in a burst travel in batches (zccm/runtime/batching.py); a source with a
    shared-memory pool puts each frame alone."""

    def __init__(self, session: zenoh.Session, key: str, cls: type[Message],
                 now: Callable[[], float] | None, counters: Counters,
                 *, shared: SharedMemory | None = None, flusher: Flusher | None = None,
                 opened: list[Batcher] | None = None, fanout: dict[str, int] | None = None,
                 busy: Activity | None = None) -> None:
        """``fanout``: the sinks of this launch in other containers wired to the source, by
        node, each of which takes every push once (what the lockstep counts as sent,
        ``deliveries``). ``local``: the sinks in this container, handed every push
        directly (zccm/runtime/handover.py); the container fills it in once they exist."""
        encoding = cls.wire_encoding()
        self.fanout = fanout or {}
        self.local: list[LocalSink] = []
        self._sequence = itertools.count(1)
        self._publisher = session.declare_publisher(
            key, encoding=zenoh.Encoding(encoding), congestion_control=BLOCK)
        self.audience = Audience(self._publisher)
        self.shared = shared
        self.batcher = (Batcher(self.audience.put, encoding, flusher, counters,
                                opened if opened is not None else [])
                        if flusher is not None and shared is None else None)
        self.send = self._sender(self._publisher, self.audience, cls, now, counters, shared,
                                 self.batcher, self._sequence, self.local, busy)

    def deliveries(self) -> dict[str, int]:
        """Pushes so far times the fan-out, by node: the count is read off the sequence
        itself (its repr, ``count(N)``), so the hot path pays nothing for it."""
        if not self.fanout:
            return {}
        pushes = int(repr(self._sequence)[6:-1]) - 1
        return {node: pushes * sinks for node, sinks in self.fanout.items()}

    @staticmethod
    def _sender(publisher: zenoh.Publisher, audience: Audience, cls: type[Message],
                now: Callable[[], float] | None,
                counters: Counters, shared: SharedMemory | None,
                batcher: Batcher | None, sequence: itertools.count[int],
                local: list[LocalSink], busy: Activity | None) -> Callable[[Message], None]:
        """The hot path, as a closure over its locals: the type check, the envelope's struct
        (message.ENVELOPE) packed inline, and for a bare blob its bytes taken as they are."""
        pack, wall = ENVELOPE.pack, time.time_ns
        put, push = audience.put, batcher.push if batcher is not None else None
        load = shared.load if shared is not None else None
        blob = cls.__blob_field__ if cls.__header_model__ is None else None
        port = keys.port_of(str(publisher.key_expr))

        def send(message: Message) -> None:
            if type(message) is not cls:
                raise wrong_type(port, cls, message)
            if blob is not None:
                payload, header = message.__dict__[blob], b""
            else:
                payload, header = message.encode()
            wall_ns = wall()
            envelope = pack(wall_ns, wall_ns if now is None else int(now() * 1e9),
                            next(sequence))
            if push is not None:
                push(payload, envelope + header if header else envelope, wall_ns)
            else:
                put(payload if load is None else load(payload),
                    attachment=envelope + header if header else envelope)
            counters.sent += 1
            if local:
                hand_over(local, message, busy)

        send.checks_type = True  # type: ignore[attr-defined]  # OutPort calls it directly
        return send

    def undeclare(self) -> None:
        if self.batcher is not None:  # what is held for a batch goes before the publisher
            self.batcher.flush()
        self.audience.undeclare()
        self._publisher.undeclare()


class Querier:
    """Calls to one bound facet: ``invoke(operation, request, timeout)`` returns the reply."""

    def __init__(self, session: zenoh.Session, deployment: str, instance: str,
                 facet: str) -> None:
        self.session = session
        self.deployment, self.instance, self.facet = deployment, instance, facet
        self._keys: dict[str, str] = {}

    def invoke(self, operation: Operation, request: bytes, timeout: float) -> bytes:
        key = self._keys.get(operation.name)
        if key is None:
            key = self._keys[operation.name] = keys.operation(
                self.deployment, self.instance, self.facet, operation.name)
        started = time.monotonic()
        for reply in self.session.get(key, payload=request, encoding=JSON, timeout=timeout):
            ok = reply.ok
            if ok is not None:
                return ok.payload.to_bytes()
            raw = protocol.error_payload(reply)
            error = protocol.error_of(raw)
            if error is None:  # not the provider's: Zenoh's own word, a timeout
                raise CallTimeout(f"{key}: no reply within {timeout:g} s"
                                  f" ({zenoh_reason(raw.decode('utf-8', 'replace'))})")
            raise RemoteError(key, error.type, error.message)
        if time.monotonic() - started < timeout * 0.9:
            raise ProviderUnavailable(f"{key}: no live instance provides it")
        raise CallTimeout(f"{key}: no reply within {timeout:g} s")


class Subscription:
    """One event sink: its own key and each connected source's, each with a channel and a
    pump. Declared before the component exists; ``start`` gives it the handler."""

    def __init__(self, session: zenoh.Session, name: str, port: EventSink[Any],
                 sources: list[str], counters: Counters, drop: DropLog,
                 activity: Activity | None, *, counted: int = 0,
                 channels: dict[int, Channel] | None = None) -> None:
        """``sources``: the sink's own key first, then its connections' keys, of which the
        last ``counted`` are sources of this launch: what the lockstep counts as taken;
        ``channels``: by index in ``sources``, the connections whose effects act on their
        messages (zccm/runtime/link_effects.py)."""
        self.name, self.port, self.counters, self.drop, self.activity = (
            name, port, counters, drop, activity)
        self.channels = channels or {}
        self._counted = set(range(len(sources) - counted, len(sources)))
        depth = BLOB_DEPTH if port.type.__blob_field__ else EVENT_DEPTH
        self._subscribers = [session.declare_subscriber(key, zenoh.handlers.FifoChannel(depth))
                             for key in sources]
        self._pumps: list[threading.Thread] = []

    def start(self, handler: Callable[[Any], None], lock: threading.Lock, host: Lifecycle,
              fail: OnError, flush: Callable[[], None]) -> None:
        """``host.state`` is read for every event: only a live instance handles one.
        ``flush`` puts the batches the handlers' pushes opened, after each wake."""
        deliver = self._delivery(handler, host, fail)
        for index, subscriber in enumerate(self._subscribers):
            channel = self.channels.get(index)
            through = deliver if channel is None else self._delivery(
                partial(channel.take, handler=handler), host, fail)
            pump = threading.Thread(target=self._pump, args=(subscriber.handler, through, lock,
                                                             index in self._counted, flush),
                                    name=f"zccm-{self.name}-{self.port.name}", daemon=True)
            self._pumps.append(pump)
            pump.start()

    def _pump(self, channel: Any, deliver: Callable[[zenoh.Sample], int],
              lock: threading.Lock, counted: bool, flush: Callable[[], None]) -> None:
        """Wakes on a sample and delivers until the channel is empty: with an ``activity``,
        that span is work in hand, and what it took is reported as it goes idle."""
        counters, latest_only, activity = self.counters, self.port.latest_only, self.activity
        acquire, release = lock.acquire, lock.release  # half a with block's cost, per wake
        enlist()
        if activity is not None:
            activity.enter()  # balanced by the leave before the first wait
        try:
            sample = None
            taken = 0
            while True:
                if sample is None:
                    if activity is not None:  # all that was sent is handled
                        activity.leave(taken if counted else 0)
                    taken = 0
                    sample = channel.recv()
                    if activity is not None:
                        activity.enter()
                if latest_only:
                    while (newer := channel.try_recv()) is not None:
                        skipped = message_count(sample)
                        counters.superseded += skipped
                        taken += skipped
                        sample = newer
                    acquire()
                    try:
                        taken += deliver(sample)
                    finally:
                        release()
                    flush()
                    sample = channel.try_recv()
                    continue
                acquire()
                try:
                    taken += deliver(sample)
                    for _ in range(BATCH):  # what queued meanwhile, without waking again
                        sample = channel.try_recv()
                        if sample is None:
                            break
                        taken += deliver(sample)
                    else:
                        sample = channel.try_recv()
                finally:
                    release()
                flush()
        except zenoh.ZError:  # the subscriber was undeclared: the instance is closing
            if activity is not None and sample is not None:
                activity.leave(taken if counted else 0)
            return

    def _delivery(self, handler: Callable[[Any], None], host: Lifecycle,
                  fail: OnError) -> Callable[[zenoh.Sample], int]:
        """The per-sample path, with its lookups done once: it is the hot loop. A batch
        (zccm/wire/batch.py) is its messages one after another, each checked as if alone."""
        port, counters, drop = self.port, self.counters, self.drop
        cls = port.type
        expected = zenoh.Encoding(cls.wire_encoding())
        batched = zenoh.Encoding(batch_encoding(cls.wire_encoding()))
        decode, assemble, blob = cls.decode, cls._assemble, cls.__blob_field__
        bare_blob = blob is not None and cls.__header_model__ is None
        skip, live, active = ENVELOPE.size, LIVE_STATES, State.ACTIVE

        def handle(sample: zenoh.Sample, payload: bytes, attachment: bytes | None) -> None:
            """The sample only names the key of a drop: its key is not built otherwise."""
            state = host.state  # an enum's hash is Python code: ACTIVE is checked first
            if state is not active and state not in live:
                drop(str(sample.key_expr), f"instance is {host.state.value}")
                return
            if bare_blob:
                message = assemble({blob: payload})
            else:
                try:
                    message = decode(payload, attachment[skip:] if attachment else b"")
                except DecodeError as exc:
                    drop(str(sample.key_expr), f"invalid {port.type_name}: {exc}")
                    return
            counters.received += 1
            try:
                handler(message)
            except Stopped:
                pass
            except Exception as exc:
                fail(exc, f"handler of sink '{port.name}'")

        def one(sample: zenoh.Sample) -> int:
            attachment = None if bare_blob else sample.attachment
            handle(sample, sample.payload.to_bytes(),
                   attachment.to_bytes() if attachment is not None else None)
            return 1

        def several(sample: zenoh.Sample) -> int:
            try:
                records = unpack_batch(sample.payload.to_bytes())
            except DecodeError as exc:
                drop(str(sample.key_expr), f"invalid batch of {port.type_name}: {exc}")
                return 1
            count = len(records)
            if port.latest_only:
                counters.superseded += count - 1
                records = records[-1:]
            for attachment, payload in records:
                handle(sample, payload, attachment)
            return count

        def deliver(sample: zenoh.Sample) -> int:
            """Handles the sample; how many messages it held (what the lockstep counts)."""
            encoding = sample.encoding
            if encoding == expected:
                return one(sample)
            if encoding == batched:
                return several(sample)
            text = str(encoding)
            inner = inner_encoding(text)
            if not self._former_name(inner if inner is not None else text):
                drop(str(sample.key_expr), f"message type "
                     f"'{split_encoding(inner or text)[1]}', port '{port.name}' takes "
                     f"'{port.type_name}'")
                return message_count(sample)
            return one(sample) if inner is None else several(sample)

        return deliver

    def _former_name(self, encoding: str) -> bool:
        """A sender of an older release may still use a name the type had before."""
        base, type_name = split_encoding(encoding)
        cls = self.port.type
        return (type_name in cls.wire_names()
                and base == split_encoding(cls.wire_encoding())[0])

    def undeclare(self) -> None:
        for subscriber in self._subscribers:
            subscriber.undeclare()

    def join(self, timeout: float) -> None:
        """Wait for the pumps to leave Zenoh (they do once undeclared). One still blocked in
        Zenoh when Python exits is ended by CPython inside Rust's frames, and the process
        aborts with ``FATAL: exception not rethrown`` (cpython#87135)."""
        for pump in self._pumps:
            pump.join(timeout)


class FacetServer:
    """One queryable per operation of a facet, each with a channel and a pump thread that
    serves its calls under the instance's lock, as a sink's pump delivers events: a Zenoh
    thread never waits for the interpreter, and a call does not queue behind the worker's
    timers (a Python callback handing calls to the worker took 12-25 µs more a round trip).
    Declared before the component exists; calls wait in the channel until ``start``."""

    def __init__(self, session: zenoh.Session, deployment: str, instance: str,
                 port: Facet[Any]) -> None:
        self.port, self.name = port, f"{instance}-{port.name}"
        self._queryables = {
            operation: session.declare_queryable(
                keys.operation(deployment, instance, port.name, name),
                zenoh.handlers.FifoChannel(EVENT_DEPTH))
            for name, operation in port.type.operations().items()}
        self._pumps: list[threading.Thread] = []

    def start(self, serve: Callable[[Operation, zenoh.Query], None], lock: threading.Lock,
              fail: OnError, *, activity: Activity | None = None) -> None:
        """With an ``activity``, a call is work in hand while it is served."""
        for operation, queryable in self._queryables.items():
            pump = threading.Thread(target=self._pump, args=(
                queryable.handler, operation, serve, lock, fail, activity),
                name=f"zccm-{self.name}.{operation.name}", daemon=True)
            self._pumps.append(pump)
            pump.start()

    @staticmethod
    def _pump(channel: Any, operation: Operation, serve: Callable[[Operation, zenoh.Query], None],
              lock: threading.Lock, fail: OnError, activity: Activity | None) -> None:
        enlist()
        try:
            while True:
                query = channel.recv()
                if activity is not None:
                    activity.enter()
                try:
                    with lock:
                        serve(operation, query)
                except Exception as exc:
                    fail(exc, f"call of '{operation.name}'")
                del query  # its final reply goes when the last reference does
                deliver_held()  # out of the lock: what the call pushed to this container
                if activity is not None:
                    activity.leave()
        except zenoh.ZError:  # the queryable was undeclared: the instance is closing
            return

    def undeclare(self) -> None:
        for queryable in self._queryables.values():
            queryable.undeclare()

    def join(self, timeout: float) -> None:
        for pump in self._pumps:
            pump.join(timeout)
