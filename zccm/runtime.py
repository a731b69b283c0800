"""One live instance: its Zenoh entities, its executor thread, its state and counters.

Zenoh's callbacks only enqueue work; the instance's own thread decodes payloads, runs
handlers, timers and facet operations one at a time. A handler that raises sends the
instance to ``error`` and nothing else: the container and its other instances go on.
"""

from __future__ import annotations

import itertools
import json
import logging
import queue
import threading
import time
import traceback
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import zenoh

from . import keys
from .clock import Clock
from .component import Component, Context
from .errors import CallTimeout, LifecycleError, ProviderUnavailable, RemoteError, Stopped
from .interface import Operation
from .lifecycle import LIVE_STATES, State, Transition, target_of
from .message import ENVELOPE, AdminEvent, DecodeError, Message, split_encoding
from .plan import Endpoint, InstanceSpec, Plan
from .ports import EventSink, EventSource, Facet, Receptacle

log = logging.getLogger("zccm.runtime")
BLOCK = zenoh.CongestionControl.BLOCK
JSON = zenoh.Encoding("application/json")
ADMIN_EVENT = zenoh.Encoding(AdminEvent.wire_encoding())
# Samples a sink's channel holds before Zenoh holds back the sender: deep for small events,
# shallow for frames so that a slow sink does not hoard gigabytes.
EVENT_DEPTH = 1024
BLOB_DEPTH = 16
BATCH = 64


@dataclass
class Counters:
    received: int = 0
    sent: int = 0
    dropped: int = 0
    errors: int = 0
    calls: int = 0
    overruns: int = 0
    superseded: int = 0  # events a latest-only sink skipped for a newer one


class RuntimeContext(Context):
    """The context a hosted instance sees: its ports are wired to Zenoh by its runtime."""

    def __init__(self, runtime: InstanceRuntime, clock: Clock, out_dir: Path) -> None:
        super().__init__(runtime.spec.name, runtime.spec.node, runtime.plan.name, clock, out_dir)
        self.runtime = runtime

    def source_sender(self, port: EventSource[Any]) -> Callable[[Any], None]:
        return self.runtime.sender(port)

    def receptacle_invoker(self, port: Receptacle[Any]) -> Any:
        return self.runtime.invoker(port)

    def report_finish(self, result: Any) -> None:
        self.runtime.finished(result)

    def report_progress(self, done: float, total: float, text: str) -> None:
        self.runtime.announce("progress", done=done, total=total, text=text)


class InstanceRuntime:
    def __init__(self, session: zenoh.Session, plan: Plan, spec: InstanceSpec, clock: Clock,
                 out_dir: Path, restarts: int = 0,
                 on_progress: Callable[[], None] | None = None) -> None:
        """``on_progress``: called as the instance works through ticks (a clock with a lead)."""
        self.session = session
        self.plan = plan
        self.spec = spec
        self.clock = clock
        self.state = State.CREATED
        self.counters = Counters()
        self.restarts = restarts
        self.result: Any = None
        self.last_error = ""
        self._work: queue.SimpleQueue[tuple[Callable[..., Any], tuple[Any, ...]] | None] = (
            queue.SimpleQueue())
        self._entities: list[Any] = []
        self._drop_reports: dict[tuple[str, str], int] = {}
        self._threads: list[threading.Thread] = []
        self._pumps: list[threading.Thread] = []
        # following the clock (container._on_tick): how far the queue and each pump have got
        self.on_progress = on_progress
        self._pump_state: list[tuple[bool, float]] = []  # (busy, sim time it was last empty)
        self._marked = 0.0
        self._marking = False
        self._mark_lock = threading.Lock()
        self._lock = threading.Lock()
        self._worker = threading.Thread(target=self._serve, name=f"zccm-{spec.name}", daemon=True)
        self.context = RuntimeContext(self, clock, out_dir)
        self.component: Component = spec.cls(spec.attributes, self.context)
        self._declare_inputs()
        self._token = session.liveliness().declare_token(
            keys.alive(plan.name, spec.node, spec.name))
        self._worker.start()
        for pump in self._pumps:
            pump.start()
        self.announce("state", state=self.state.value)

    # -- wiring --------------------------------------------------------------------------
    def sender(self, port: EventSource[Any]) -> Callable[[Message], None]:
        publisher = self.session.declare_publisher(
            keys.data(self.plan.name, self.spec.name, port.name),
            encoding=zenoh.Encoding(port.type.wire_encoding()),
            congestion_control=BLOCK,
        )
        self._entities.append(publisher)
        sequence = itertools.count(1)
        counters, clock, pack = self.counters, self.clock, ENVELOPE.pack

        def send(message: Message) -> None:
            payload, header = message.encode()
            envelope = pack(time.time_ns(), int(clock.now() * 1e9), next(sequence))
            publisher.put(payload, attachment=envelope + header if header else envelope)
            counters.sent += 1

        return send

    def invoker(self, port: Receptacle[Any]) -> Callable[[Operation, bytes, float], bytes] | None:
        provider = self.plan.facets.get(Endpoint(self.spec.name, port.name))
        if provider is None:
            return None
        prefix = keys.data(self.plan.name, provider.instance, provider.port)
        session = self.session

        def invoke(operation: Operation, request: bytes, timeout: float) -> bytes:
            key = f"{prefix}/{operation.name}"
            started = time.monotonic()
            for reply in session.get(key, payload=request, encoding=JSON, timeout=timeout):
                if reply.ok is not None:
                    return reply.ok.payload.to_bytes()
                error = _error_of(reply.err.payload.to_bytes())
                if "type" not in error:  # not the provider's: Zenoh's own word, a timeout
                    raise CallTimeout(f"{key}: no reply within {timeout:g} s"
                                      f" ({error.get('message', '')})")
                raise RemoteError(key, error["type"], error.get("message", ""))
            if time.monotonic() - started < timeout * 0.9:
                raise ProviderUnavailable(f"{key}: no live instance provides it")
            raise CallTimeout(f"{key}: no reply within {timeout:g} s")

        return invoke

    def _declare_inputs(self) -> None:
        plan, name = self.plan, self.spec.name
        for port in self.spec.cls.ports().values():
            if isinstance(port, EventSink):
                handler = getattr(self.component, port.handler_name)
                own = keys.data(plan.name, name, port.name)
                sources = [keys.data(plan.name, s.instance, s.port)
                           for s in plan.sources_of(Endpoint(name, port.name))]
                for key in [own, *sources]:
                    self._subscribe(key, port, handler)
            elif isinstance(port, Facet):
                for op_name, operation in port.type.operations().items():
                    key = keys.operation(plan.name, name, port.name, op_name)
                    method = getattr(self.component, op_name)
                    self._entities.append(self.session.declare_queryable(
                        key, self._enqueuer(self._serve_call, operation, method)))
        self._entities.append(self.session.declare_queryable(
            keys.admin(plan.name, name, "*"), self._on_admin))

    def _subscribe(self, key: str, port: EventSink[Any], handler: Callable[[Any], None]) -> None:
        """Samples wait in a Zenoh channel; a pump thread of ours takes them out.

        No Python runs on Zenoh's threads for events, so they never wait for the GIL, and
        the pump delivers under the instance's lock, which keeps handlers one at a time.
        """
        expected = zenoh.Encoding(port.type.wire_encoding())
        depth = BLOB_DEPTH if port.type.__blob_field__ else EVENT_DEPTH
        subscriber = self.session.declare_subscriber(key, zenoh.handlers.FifoChannel(depth))
        self._entities.append(subscriber)
        self._pump_state.append((False, 0.0))
        pump = threading.Thread(target=self._pump, args=(subscriber, port, handler, expected,
                                                         len(self._pump_state) - 1),
                                name=f"zccm-{self.spec.name}-{port.name}", daemon=True)
        self._pumps.append(pump)

    def _pump(self, subscriber: zenoh.Subscriber[Any], port: EventSink[Any],
              handler: Callable[[Any], None], expected: zenoh.Encoding, index: int) -> None:
        lock, channel, counters = self._lock, subscriber.handler, self.counters
        deliver = self._delivery(port, handler, expected)
        try:
            sample = None
            while True:
                if sample is None and self.on_progress is not None:  # all sent is handled
                    self._pump_state[index] = (False, self.clock.now())
                    self.on_progress()
                if sample is None:
                    sample = channel.recv()
                    self._pump_state[index] = (True, self._pump_state[index][1])
                if port.latest_only:
                    while (newer := channel.try_recv()) is not None:
                        sample = newer
                        counters.superseded += 1
                    with lock:
                        deliver(sample)
                    sample = channel.try_recv()
                    continue
                with lock:
                    deliver(sample)
                    for _ in range(BATCH):  # what queued meanwhile, without waking again
                        sample = channel.try_recv()
                        if sample is None:
                            break
                        deliver(sample)
                    else:
                        sample = channel.try_recv()
        except zenoh.ZError:  # the subscriber was undeclared: the instance is closing
            return

    # -- following the clock -------------------------------------------------------------
    def follow(self, t: float) -> None:
        """Send a mark for tick t through the work queue, unless one is on its way."""
        with self._mark_lock:
            if self._marking or self.state is State.REMOVED:
                return
            self._marking = True
        self.submit(self._mark, t)

    def _mark(self, t: float) -> None:
        with self._mark_lock:
            self._marked = t
            now = self.clock.now()
            self._marking = now > t
        if now > t:  # ticks came meanwhile: the next mark carries the newest
            self.submit(self._mark, now)
        if self.on_progress is not None:
            self.on_progress()

    def reached(self) -> float:
        """Sim time up to which the instance has handled its work queue and every sink.

        A pump counts from the last instant its channel was empty; one woken a moment ago
        may still show as empty, so this is right to within the event in hand.
        """
        busy = [since for working, since in self._pump_state if working]
        return min([self._marked, *busy])

    def _enqueuer(self, fn: Callable[..., None], *bound: Any) -> Callable[[Any], None]:
        put = self._work.put

        def enqueue(item: Any) -> None:
            put((fn, (*bound, item)))

        return enqueue

    # -- the executor --------------------------------------------------------------------
    def submit(self, fn: Callable[..., Any], *args: Any) -> None:
        self._work.put((fn, args))

    def call(self, fn: Callable[..., Any], *args: Any, timeout: float = 60.0) -> Any:
        """Run fn on the instance's thread and wait for its result."""
        done = threading.Event()
        outcome: list[Any] = []

        def task() -> None:
            try:
                outcome.append((True, fn(*args)))
            except BaseException as exc:  # handed back to the caller's thread
                outcome.append((False, exc))
            done.set()

        self.submit(task)
        if not done.wait(timeout):
            raise TimeoutError(f"{self.spec.name}: busy for more than {timeout:g} s")
        ok, value = outcome[0]
        if not ok:
            raise value
        return value

    def _serve(self) -> None:
        while (item := self._work.get()) is not None:
            fn, args = item
            try:
                with self._lock:
                    fn(*args)
            except Exception as exc:
                self._fail(exc, f"{getattr(fn, '__name__', fn)}")
            # A held zenoh.Query is only finalised when the last reference goes.
            del item, fn, args

    def _delivery(self, port: EventSink[Any], handler: Callable[[Any], None],
                  expected: zenoh.Encoding) -> Callable[[zenoh.Sample], None]:
        """The per-sample path of one sink, with its lookups done once: it is the hot loop."""
        cls, counters, live = port.type, self.counters, LIVE_STATES
        decode, assemble, blob = cls.decode, cls._assemble, cls.__blob_field__
        bare_blob = blob is not None and cls.__header_model__ is None
        skip = ENVELOPE.size

        def deliver(sample: zenoh.Sample) -> None:
            if self.state not in live:
                self._drop(sample, f"instance is {self.state.value}")
                return
            if sample.encoding != expected:
                _, type_name = split_encoding(str(sample.encoding))
                self._drop(sample, f"message type '{type_name}', port '{port.name}' takes "
                                   f"'{port.type_name}'")
                return
            if bare_blob:
                message = assemble({blob: sample.payload.to_bytes()})
            else:
                attachment = sample.attachment
                header = attachment.to_bytes()[skip:] if attachment is not None else b""
                try:
                    message = decode(sample.payload.to_bytes(), header)
                except DecodeError as exc:
                    self._drop(sample, f"invalid {port.type_name}: {exc}")
                    return
            counters.received += 1
            try:
                handler(message)
            except Stopped:
                pass
            except Exception as exc:
                self._fail(exc, f"handler of sink '{port.name}'")

        return deliver

    def _serve_call(self, operation: Operation, method: Callable[..., Any],
                    query: zenoh.Query) -> None:
        self.counters.calls += 1
        if self.state not in LIVE_STATES:
            query.reply_err(_error("NotActive", f"{self.spec.name} is {self.state.value}"))
            return
        try:
            arguments = operation.decode_call(query.payload.to_bytes() if query.payload else b"")
        except ValueError as exc:
            query.reply_err(_error("InvalidArguments", str(exc)))
            return
        try:
            result = method(**arguments)
            payload = operation.result.dump_json(result)
        except Exception as exc:
            self.counters.errors += 1
            query.reply_err(_error(type(exc).__name__, str(exc)))
            return
        query.reply(query.key_expr, payload, encoding=JSON)

    def _drop(self, sample: zenoh.Sample, reason: str) -> None:
        key = str(sample.key_expr)
        self.counters.dropped += 1
        seen = self._drop_reports.get((key, reason), 0)
        self._drop_reports[(key, reason)] = seen + 1
        if seen == 0 or (seen + 1) % 1000 == 0:
            log.warning("%s: dropped a sample on %s: %s (%d so far)", self.spec.name, key, reason,
                        seen + 1)

    def _fail(self, exc: BaseException, where: str) -> None:
        self.counters.errors += 1
        self.last_error = f"{type(exc).__name__}: {exc}"
        log.error("%s: %s raised %s\n%s", self.spec.name, where, self.last_error,
                  "".join(traceback.format_exception(exc)).rstrip())
        self._stop_activity()
        self._set_state(State.ERROR, text=f"{where}: {self.last_error}")

    # -- lifecycle -----------------------------------------------------------------------
    def transition(self, transition: Transition) -> State:
        """Run a transition on the instance's thread; LifecycleError if it is not allowed."""
        return self.call(self._transition, transition)

    def _transition(self, transition: Transition) -> State:
        target = target_of(self.state, transition)
        hook = getattr(self.component, transition.value)
        try:
            if transition is Transition.PASSIVATE:
                self._stop_activity()
            if transition is Transition.ACTIVATE:
                self.context.stop.clear()
            hook()
        except Exception as exc:
            self._fail(exc, f"{transition.value}()")
            raise LifecycleError(f"{self.spec.name}: {transition.value}() raised "
                                 f"{self.last_error}") from None
        self._set_state(target)
        if transition is Transition.ACTIVATE:
            self._start_activity()
        if transition is Transition.REMOVE:
            self.close()
        return target

    def _start_activity(self) -> None:
        for method, rate in self.spec.cls.__periodic__.items():
            thread = threading.Thread(target=self._tick, args=(getattr(self.component, method),
                                      rate), name=f"zccm-{self.spec.name}-{method}", daemon=True)
            self._threads.append(thread)
        if callable(getattr(self.component, "run", None)):
            self._threads.append(threading.Thread(target=self._run_script, daemon=True,
                                                  name=f"zccm-{self.spec.name}-run"))
        for thread in self._threads:
            thread.start()

    def _stop_activity(self) -> None:
        self.context.stop.set()
        wake = getattr(self.clock, "wake", None)
        if wake:
            wake()
        current = threading.current_thread()
        for thread in self._threads:
            if thread is not current:
                thread.join(timeout=5.0)
        self._threads = []

    def _period(self, rate: float | str) -> float:
        """A rate named by an attribute is read again each period, so `config set` applies."""
        hz = float(getattr(self.component.attributes, rate)) if isinstance(rate, str) else rate
        return 1.0 / hz if hz > 0 else 1.0

    def _tick(self, method: Callable[[], None], rate: float | str) -> None:
        pending = threading.Event()
        stop = self.context.stop

        def fire() -> None:  # a finished instance's work is done: its timers stop
            pending.clear()
            if self.state is State.ACTIVE and not stop.is_set():
                method()

        deadline = self.clock.now() + self._period(rate)
        while self.clock.wait_until(deadline, stop):
            if pending.is_set():
                self.counters.overruns += 1
            else:
                pending.set()
                self.submit(fire)
            period = self._period(rate)
            deadline += period
            now = self.clock.now()
            if deadline < now - period:
                deadline = now + period

    def _run_script(self) -> None:
        try:
            self.component.run()  # type: ignore[attr-defined]
        except Stopped:
            pass
        except Exception as exc:
            self.submit(self._fail, exc, "run()")

    def finished(self, result: Any) -> None:
        self.result = result
        if self.state is State.ACTIVE:
            self._set_state(State.FINISHED, result=result)

    def _set_state(self, state: State, text: str = "", result: Any = None) -> None:
        self.state = state
        self.announce("state", state=state.value, text=text, result=result)

    def announce(self, kind: str, **fields: Any) -> None:
        event = AdminEvent(instance=self.spec.name, node=self.spec.node, kind=kind, **fields)
        self.session.put(keys.admin_events(self.plan.name, self.spec.name, kind),
                         event.model_dump_json(), encoding=ADMIN_EVENT)

    # -- the admin facet -----------------------------------------------------------------
    def info(self) -> dict[str, Any]:
        ports = []
        for port in self.spec.cls.ports().values():
            entry = {"name": port.name, "kind": port.kind, "type": port.type_name,
                     "key": keys.data(self.plan.name, self.spec.name, port.name)}
            if isinstance(port, EventSink):
                entry["sources"] = [str(s) for s in self.plan.sources_of(
                    Endpoint(self.spec.name, port.name))]
            if isinstance(port, EventSource):
                entry["sinks"] = [str(s) for s in self.plan.events.get(
                    Endpoint(self.spec.name, port.name), [])]
            if isinstance(port, Receptacle):
                bound = self.plan.facets.get(Endpoint(self.spec.name, port.name))
                entry["provider"] = str(bound) if bound else None
            if isinstance(port, Facet):
                entry["operations"] = list(port.type.operations())
            if isinstance(port, (EventSink, EventSource)):
                entry["encoding"] = port.type.wire_encoding()
                entry["schema"] = port.type.model_json_schema()
            ports.append(entry)
        return {
            "deployment": self.plan.name, "instance": self.spec.name, "node": self.spec.node,
            "type": self.spec.type, "class": self.spec.cls.type_name(), "state": self.state.value,
            "restarts": self.restarts, "counters": asdict(self.counters), "ports": ports,
            "attributes": self.component.attributes.model_dump(mode="json"),
            "last_error": self.last_error, "result": self.result,
        }

    def _on_admin(self, query: zenoh.Query) -> None:
        op = str(query.key_expr).rsplit("/", 1)[-1]
        payload = query.payload.to_bytes() if query.payload else b""
        if op in ("info", "state", "counters", "get"):
            info = self.info()
            body = {"info": info, "state": info["state"], "counters": info["counters"],
                    "get": info["attributes"]}[op]
            query.reply(query.key_expr, json.dumps(body), encoding=JSON)
        elif op == "set":
            self.submit(self._admin_set, query, payload)
        elif op in {t.value for t in Transition}:
            self.submit(self._admin_transition, query, Transition(op))
        elif op != "restart":  # restart is the container's, which answers it
            query.reply_err(_error("UnknownOperation", f"no admin operation '{op}'"))

    def _admin_set(self, query: zenoh.Query, payload: bytes) -> None:
        try:
            changes = json.loads(payload or b"{}")
            if not isinstance(changes, dict):
                raise ValueError("expected a JSON object of attribute: value")
            current = self.component.attributes.model_dump()
            unknown = set(changes) - set(current)
            if unknown:
                raise ValueError(f"unknown attributes: {', '.join(sorted(unknown))}"
                                 f" (have: {', '.join(current)})")
            updated = type(self.component.attributes).model_validate(current | changes)
        except ValueError as exc:
            query.reply_err(_error("InvalidAttributes", str(exc)))
            return
        self.component.attributes = updated
        try:
            self.component.attributes_changed(set(changes))
        except Exception as exc:
            self._fail(exc, "attributes_changed()")
        query.reply(query.key_expr, updated.model_dump_json(), encoding=JSON)

    def _admin_transition(self, query: zenoh.Query, transition: Transition) -> None:
        try:
            state = self._transition(transition)
        except LifecycleError as exc:
            query.reply_err(_error("LifecycleError", str(exc)))
            return
        query.reply(query.key_expr, json.dumps({"state": state.value}), encoding=JSON)

    def close(self) -> None:
        """Undeclare everything and end the executor thread."""
        self._stop_activity()
        for entity in self._entities:
            entity.undeclare()
        self._entities = []
        if self._token is not None:
            self._token.undeclare()
            self._token = None
        self._work.put(None)


def _error(kind: str, message: str) -> bytes:
    return json.dumps({"type": kind, "message": message}).encode()


def _error_of(raw: bytes) -> dict[str, str]:
    try:
        value = json.loads(raw)
        return value if isinstance(value, dict) else {"message": str(value)}
    except ValueError:
        return {"message": raw.decode("utf-8", "replace")}
