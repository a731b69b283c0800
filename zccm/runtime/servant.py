"""The admin facet of one instance: what launchers and `zccm list/ports/config` ask of it.

Reads (``state``, ``counters``, ``get``, ``info``) are answered on Zenoh's thread from what is
cheap to read: the ports' description, with their JSON Schemas, is built once, on the first
``info``. Writes (``set`` and the lifecycle transitions) are queued to the instance's executor,
so they hold its lock like everything else that touches the component. ``restart`` is the
container's (it replaces the instance) and is not answered here.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any, Protocol

import zenoh

from zccm.deploy.wiring import Wiring
from zccm.errors import DecodeError, LifecycleError
from zccm.model.component import Component
from zccm.model.lifecycle import State, Transition
from zccm.model.message import short_reason
from zccm.model.ports import EventSink, EventSource, Facet, Receptacle
from zccm.runtime.counters import Counters
from zccm.wire import keys, protocol
from zccm.wire.protocol import (
    ADMIN_READS,
    ADMIN_WRITES,
    AttributeValues,
    CountersReply,
    InstanceInfo,
    PortInfo,
    StateReply,
)

TRANSITIONS = {t.value: t for t in Transition}
WRITES = {"set", *TRANSITIONS}


class Served(Protocol):
    """What the servant reads of its instance, and what it asks the instance to do."""

    wiring: Wiring
    cls: type[Component]
    component: Component
    state: State
    state_text: str
    restarts: int
    counters: Counters
    last_error: str
    result: Any

    @property
    def last_drop(self) -> str: ...

    def submit(self, work: Callable[..., None], *args: Any) -> None:
        """Queue ``work`` to the instance's worker, where it holds the instance's lock."""

    def fail(self, exc: BaseException, where: str) -> None: ...

    def run_transition(self, transition: Transition) -> State: ...


class Servant:
    """Serves the admin key of one instance: reads on Zenoh's thread, writes queued to
    the instance's worker."""

    def __init__(self, session: zenoh.Session, runtime: Served) -> None:
        self.runtime = runtime
        self._ports: list[PortInfo] | None = None
        self._queryable = session.declare_queryable(
            keys.admin(runtime.wiring.deployment, runtime.wiring.instance, "*"),
            self._on_query)

    def _on_query(self, query: zenoh.Query) -> None:
        """A read may name many instances (each answers on its own key); a write one."""
        _, op = keys.admin_op(str(query.key_expr))
        runtime = self.runtime
        own = keys.admin(runtime.wiring.deployment, runtime.wiring.instance, op)
        if op == "state":
            protocol.answer(query, StateReply(
                state=runtime.state.value, restarts=runtime.restarts,
                text=runtime.state_text, result=runtime.result), key=own)
        elif op == "counters":
            protocol.answer(query, CountersReply(
                counters=dataclasses.asdict(runtime.counters)), key=own)
        elif op == "get":
            protocol.answer(query, AttributeValues(values=self._attributes()), key=own)
        elif op == "info":
            protocol.answer(query, self.info(), key=own)
        elif op == "restart":
            return  # the container's, which answers it
        elif op not in WRITES:
            protocol.refuse(query, "UnknownOperation", f"no admin operation '{op}' (reads: "
                            f"{', '.join(ADMIN_READS)}; writes: {', '.join(ADMIN_WRITES)})")
        elif not protocol.names_one_key(query):
            return
        elif op == "set":
            runtime.submit(self._set, query)
        else:
            runtime.submit(self._transition, query, TRANSITIONS[op])

    def _attributes(self) -> dict[str, Any]:
        return self.runtime.component.attributes.model_dump(mode="json")

    def info(self) -> InstanceInfo:
        runtime, wiring = self.runtime, self.runtime.wiring
        if self._ports is None:
            self._ports = self._describe_ports()
        return InstanceInfo(
            deployment=wiring.deployment, instance=wiring.instance, node=wiring.node,
            type=wiring.type, cls=runtime.cls.type_name(), state=runtime.state.value,
            restarts=runtime.restarts, counters=dataclasses.asdict(runtime.counters),
            ports=self._ports, attributes=self._attributes(), last_error=runtime.last_error,
            last_drop=runtime.last_drop, result=runtime.result)

    def _describe_ports(self) -> list[PortInfo]:
        wiring = self.runtime.wiring
        described = []
        for port in self.runtime.cls.ports().values():
            entry: dict[str, Any] = {"name": port.name, "kind": port.kind,
                                     "type": port.type_name,
                                     "key": keys.data(wiring.deployment, wiring.instance,
                                                      port.name)}
            if isinstance(port, EventSink):
                entry["links"] = [str(s) for s in wiring.sources_of(port.name)]
            if isinstance(port, EventSource):
                entry["links"] = [str(s) for s in wiring.sinks_of(port.name)]
            if isinstance(port, Receptacle) and (bound := wiring.providers.get(port.name)):
                entry["links"] = [str(bound)]
            if isinstance(port, Facet):
                entry["operations"] = list(port.type.operations())
            if isinstance(port, (EventSink, EventSource)):
                entry["encoding"] = port.type.wire_encoding()
                entry["json_schema"] = port.type.model_json_schema()
            described.append(PortInfo(**entry))
        return described

    def _set(self, query: zenoh.Query) -> None:
        component = self.runtime.component
        try:
            changes = protocol.request_of(query, AttributeValues).values
            current = component.attributes.model_dump()
            unknown = set(changes) - set(current)
            if unknown:
                raise ValueError(f"unknown attributes: {', '.join(sorted(unknown))}"
                                 f" (have: {', '.join(current)})")
            updated = type(component.attributes).model_validate(current | changes)
            meaning = type(component).attribute_problems(updated)
            if meaning:
                raise ValueError("; ".join(f"{attr}: {text}" for attr, text in meaning))
        except (ValueError, DecodeError) as exc:
            protocol.refuse(query, "InvalidAttributes", short_reason(exc))
            return
        component.attributes = updated
        try:
            component.attributes_changed(set(changes))
        except Exception as exc:
            self.runtime.fail(exc, "attributes_changed()")
        protocol.answer(query, AttributeValues(values=self._attributes()))

    def _transition(self, query: zenoh.Query, transition: Transition) -> None:
        try:
            state = self.runtime.run_transition(transition)
        except LifecycleError as exc:
            protocol.refuse(query, "LifecycleError", str(exc))
            return
        protocol.answer(query, StateReply(state=state.value, restarts=self.runtime.restarts))

    def undeclare(self) -> None:
        self._queryable.undeclare()
