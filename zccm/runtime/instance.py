"""One live instance: its component, the bindings of its ports, its executor and servant,
its lifecycle state and counters.

The instance is built in one order, so that no code runs against a half-built instance: the
bindings of its outputs (publishers, queriers), then its context and executor, then the
subscribers and facet queryables of its inputs (nothing is delivered yet), then the
component, then the pumps, the admin servant, the liveliness token and the worker thread.
Which thread runs what, and the one locking rule, are in zccm/runtime/executor.py. A handler, timer,
hook or ``run()`` that raises sends this instance to ``error`` and nothing else.
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable
from pathlib import Path
from typing import Any

import zenoh

from zccm.deploy.wiring import Wiring
from zccm.errors import DeviceError, LifecycleError
from zccm.model.clock import Clock, SimClock, WallClock
from zccm.model.component import Component, Context
from zccm.model.interface import Operation
from zccm.model.lifecycle import LIVE_STATES, State, Transition, target_of
from zccm.model.ports import EventSink, EventSource, Facet, Receptacle
from zccm.runtime.batching import Batcher, Flusher, flush_opened
from zccm.runtime.bindings import (
    BLOB_DEPTH,
    JSON,
    DropLog,
    FacetServer,
    Publisher,
    Querier,
    Subscription,
)
from zccm.runtime.counters import Counters
from zccm.runtime.executor import Executor, format_failure
from zccm.runtime.handover import LocalSink, deliver_held
from zccm.runtime.link_effects import Channel
from zccm.runtime.lockstep import Activity
from zccm.runtime.servant import Servant
from zccm.runtime.shm import SharedMemory
from zccm.wire import keys, protocol
from zccm.wire.protocol import AdminEvent

log = logging.getLogger("zccm.runtime")
ADMIN_EVENT = protocol.encoding_of(AdminEvent)


class HostedContext(Context):
    """The context of a hosted instance: finishing and progress go to its runtime."""

    def __init__(self, runtime: InstanceRuntime, out_dir: Path, **transport: Any) -> None:
        super().__init__(name=runtime.name, node=runtime.node, deployment=runtime.deployment,
                         clock=runtime.clock, out_dir=out_dir, **transport)
        self.runtime = runtime

    def report_finish(self, result: Any) -> None:
        self.runtime.executor.submit(self.runtime.finish, result)

    def report_progress(self, done: float, total: float, text: str) -> None:
        self.runtime.announce("progress", done=done, total=total, text=text)

    def report_rejected(self, port: str, reason: str) -> None:
        self.runtime.drops(keys.data(self.deployment, self.name, port), reason)


class InstanceRuntime:
    """One live instance: its component, the bindings of its ports from its wiring, its
    executor and admin servant, and its lifecycle; the container owns one per instance."""

    def __init__(self, session: zenoh.Session, wiring: Wiring, cls: type[Component],
                 clock: Clock, out_dir: Path, *, restarts: int = 0,
                 activity: Activity | None = None,
                 shared_nodes: frozenset[str] = frozenset(),
                 flusher: Flusher | None = None,
                 absent: frozenset[str] = frozenset(),
                 nearby: frozenset[str] = frozenset()) -> None:
        """``activity``: the container's work in hand, for the lockstep clock.
        ``shared_nodes``: the plan's nodes whose containers share memory with this one.
        ``flusher``: the container's, for batches of pushes in a burst; None, no batches.
        ``absent``: the plan's instances no container of this launch runs (a replay stands
        in for them): the lockstep counts no delivery to or from them.
        ``nearby``: the instances of this container, whose events are handed over directly
        (zccm/runtime/handover.py): the container links them once both ends exist."""
        self.session, self.wiring, self.cls, self.clock = session, wiring, cls, clock
        self.name, self.node, self.deployment = wiring.instance, wiring.node, wiring.deployment
        self.shared_nodes, self.flusher = shared_nodes, flusher
        self.activity, self.absent, self.nearby = activity, absent, nearby
        self.publishers: dict[str, Publisher] = {}
        self.local_sinks: dict[str, LocalSink] = {}
        self.state = State.CREATED
        self.state_text = ""  # what the last state event said (an error's reason)
        self.counters = Counters()
        self.restarts = restarts
        self.result: Any = None
        self.last_error = ""
        self.configured = False  # configure() completed: remove() has something to undo
        self._outputs: list[Publisher] = []
        self._opened: list[Batcher] = []  # the publishers with a batch open
        senders, invokers = self._bind_outputs()
        self.context = HostedContext(self, out_dir, senders=senders, invokers=invokers)
        self.executor = Executor(self.name, self.context.lock, clock, self.context.stop,
                                 self.counters, self.fail, after_each=self.flush_outputs,
                                 busy=activity)
        self._inputs = self._bind_inputs()
        self.component: Component = cls(wiring.attributes, self.context)
        self._bind_local_sinks()
        for binding in self._inputs:
            if isinstance(binding, Subscription):
                handler = getattr(self.component, binding.port.handler_name)
                binding.start(handler, self.context.lock, self, self.fail, self.flush_outputs)
            else:
                binding.start(self._server_of(binding.port), self.context.lock, self.fail,
                              activity=activity)
        self.servant = Servant(session, self)
        self._token: Any = session.liveliness().declare_token(
            keys.alive(self.deployment, self.node, self.name))
        self.executor.start()
        self.announce("state", state=self.state.value)

    # -- bindings ------------------------------------------------------------------------
    def _bind_outputs(self) -> tuple[dict[str, Callable[[Any], None]], dict[str, Any]]:
        senders, invokers = {}, {}
        for port in self.cls.ports().values():
            if isinstance(port, EventSource):
                key = keys.data(self.deployment, self.name, port.name)
                now = None if isinstance(self.clock, WallClock) else self.clock.now
                fanout: dict[str, int] = {}
                for sink in self.wiring.sinks_of(port.name):
                    if sink.instance not in self.absent | self.nearby or sink.effects:
                        fanout[sink.node] = fanout.get(sink.node, 0) + 1
                publisher = Publisher(self.session, key, port.type, now, self.counters,
                                      shared=self._shared_memory(key, port),
                                      flusher=self.flusher, opened=self._opened,
                                      fanout=fanout, busy=self.activity)
                self._outputs.append(publisher)
                self.publishers[port.name] = publisher
                if self.activity is not None:
                    self.activity.add_sender(publisher)
                senders[port.name] = publisher.send
            elif isinstance(port, Receptacle):
                provider = self.wiring.providers.get(port.name)
                if provider is not None:
                    invokers[port.name] = Querier(self.session, self.deployment,
                                                  provider.instance, provider.port).invoke
        return senders, invokers

    def _shared_memory(self, key: str, port: EventSource[Any]) -> SharedMemory | None:
        """A pool for a frame source with a sink in another process of this host (another
        node's container; one of its own container gets the frame without any copy)."""
        nearby = self.shared_nodes - {self.node}
        if port.type.__blob_field__ is None or not any(
                sink.node in nearby for sink in self.wiring.sinks_of(port.name)):
            return None
        return SharedMemory(key, BLOB_DEPTH + 2, self.counters,
                            declared_bytes=lambda: port.declared_bytes(self.component.attributes))

    def _bind_inputs(self) -> list[Subscription | FacetServer]:
        deployment, name = self.deployment, self.name
        drops = self.drops = DropLog(name, self.counters)
        inputs: list[Subscription | FacetServer] = []
        for port in self.cls.ports().values():
            if isinstance(port, EventSink):
                # a connection with effects always comes through Zenoh, where they act
                wired = [s for s in self.wiring.sources_of(port.name)
                         if s.instance not in self.nearby or s.effects]
                ordered = [s for s in wired if s.instance in self.absent]
                ordered += [s for s in wired if s.instance not in self.absent]
                sources = [keys.data(deployment, s.instance, s.port) for s in ordered]
                channels = {index: Channel(s.effects, port.type, str(s), self.clock.now,
                                           self._later, self.counters)
                            for index, s in enumerate(ordered, 1) if s.effects}
                inputs.append(Subscription(self.session, name, port,
                                           [keys.data(deployment, name, port.name), *sources],
                                           self.counters, drops, self.activity,
                                           counted=len(sources) - sum(
                                               s.instance in self.absent for s in wired),
                                           channels=channels))
            elif isinstance(port, Facet):
                inputs.append(FacetServer(self.session, deployment, name, port))
        return inputs

    def _later(self, deadline: float, fn: Callable[[], None]) -> None:
        """Run ``fn`` under the instance's lock at ``deadline`` of its clock: a connection's
        held message, as a timer fires (zccm/runtime/link_effects.py)."""
        clock = self.clock
        if isinstance(clock, SimClock):
            clock.call_at(deadline, lambda: self.executor.run_soon(fn))
            return
        timer = threading.Timer(max(0.0, deadline - clock.now()), self.executor.submit, (fn,))
        timer.daemon = True
        timer.start()

    def _bind_local_sinks(self) -> None:
        """A hand-over for each sink with a source in this container."""
        for port in self.cls.ports().values():
            if isinstance(port, EventSink) and any(
                    s.instance in self.nearby and not s.effects
                    for s in self.wiring.sources_of(port.name)):
                self.local_sinks[port.name] = LocalSink(
                    keys.data(self.deployment, self.name, port.name),
                    getattr(self.component, port.handler_name), self.context.lock, self,
                    self.counters, self.drops, self.fail, lambda: flush_opened(self._opened),
                    port.name)

    def _server_of(self, facet: Facet[Any]) -> Callable[[Operation, zenoh.Query], None]:
        """The path of every call, with its lookups done once: each step on it is paid
        again on a core that has just woken, several times its warm cost."""
        methods = {name: getattr(self.component, facet.method_name(name))
                   for name in facet.type.operations()}
        # a call names one key, its operation's: the reply goes on that key, built once
        replies = {name: zenoh.KeyExpr(keys.operation(self.deployment, self.name,
                                                      facet.name, name))
                   for name in facet.type.operations()}
        active, counters = State.ACTIVE, self.counters

        def serve(operation: Operation, query: zenoh.Query) -> None:
            counters.calls += 1
            if not protocol.names_one_key(query):
                return
            state = self.state  # an enum's hash is Python code: ACTIVE is checked first
            if state is not active and state not in LIVE_STATES:
                protocol.refuse(query, "NotActive", f"{self.name} is {state.value}")
                return
            request = query.payload
            try:
                arguments = operation.decode_call(
                    request.to_bytes() if request is not None else b"")
            except ValueError as exc:
                protocol.refuse(query, "InvalidArguments", str(exc))
                return
            try:
                payload = operation.result.dump_json(methods[operation.name](**arguments))
            except Exception as exc:
                counters.errors += 1
                flush_opened(self._opened)
                protocol.refuse(query, type(exc).__name__, str(exc))
                return
            flush_opened(self._opened)  # what the call pushed goes before its reply
            query.reply(replies[operation.name], payload, encoding=JSON)

        return serve

    def submit(self, work: Callable[..., None], *args: Any) -> None:
        self.executor.submit(work, *args)

    @property
    def last_drop(self) -> str:
        return self.drops.last

    def flush_outputs(self) -> None:
        """A step of this instance has ended, out of its lock: put the batches its pushes
        opened, and hand over what went to this container's sinks."""
        flush_opened(self._opened)
        deliver_held()

    # -- lifecycle -----------------------------------------------------------------------
    def transition(self, transition: Transition) -> State:
        """Run a transition on the worker; LifecycleError if it is not allowed."""
        return self.executor.call(self.run_transition, transition)

    def run_transition(self, transition: Transition) -> State:
        """On the worker, holding the lock."""
        target = target_of(self.state, transition)
        hook = getattr(self.component, transition.value)
        try:
            if transition is Transition.PASSIVATE:
                self.executor.stop_activity()
            if transition is Transition.ACTIVATE:
                self.context.stop.clear()
            # remove() undoes configure(): for one that never completed there is nothing to
            # undo (and what it would close was never opened)
            if transition is not Transition.REMOVE or self.configured:
                hook()
            if transition is Transition.CONFIGURE:
                self.configured = True
        except Exception as exc:
            self.fail(exc, f"{transition.value}()")
            raise LifecycleError(f"{self.name}: {transition.value}() raised "
                                 f"{self.last_error}") from None
        self._set_state(target)
        if transition is Transition.ACTIVATE:
            self.executor.start_activity(self.component, lambda: self.state is State.ACTIVE)
        if transition is Transition.REMOVE:
            self.close()
        return target

    def finish(self, result: Any) -> None:
        """On the worker: the component declared its work done."""
        self.result = result
        if self.state is State.ACTIVE:
            self._set_state(State.FINISHED, result=result)

    def fail(self, exc: BaseException, where: str) -> None:
        self.counters.errors += 1
        self.last_error = f"{type(exc).__name__}: {exc}"
        if isinstance(exc, DeviceError):
            log.error("%s: %s: %s", self.name, where, exc)
        else:
            log.error("%s: %s raised %s\n%s", self.name, where, self.last_error,
                      format_failure(exc))
        self.executor.stop_activity()
        self._set_state(State.ERROR, text=f"{where}: {self.last_error}")

    def _set_state(self, state: State, text: str = "", result: Any = None) -> None:
        self.state, self.state_text = state, text
        self.announce("state", state=state.value, text=text, result=result)

    def announce(self, kind: str, **fields: Any) -> None:
        event = AdminEvent(instance=self.name, node=self.node, kind=kind, **fields)
        self.session.put(keys.admin_events(self.deployment, self.name, kind),
                         event.encode()[0], encoding=ADMIN_EVENT)

    def close(self) -> None:
        """Undeclare everything and end the worker once its queue is done."""
        if self._token is None:
            return
        self.executor.stop_activity()
        if self.activity is not None:
            for publisher in self._outputs:
                self.activity.retire_sender(publisher)
        for binding in [*self._outputs, *self._inputs, self.servant]:
            binding.undeclare()
        self._token.undeclare()
        self._token = None
        self.executor.close()

    def join(self, timeout: float = 2.0) -> None:
        """After ``close``, and without the instance's lock (a pump may be waiting for it):
        wait for the threads that ran in Zenoh to be out of it."""
        for binding in self._inputs:
            binding.join(timeout)
        self.executor.join(timeout)
