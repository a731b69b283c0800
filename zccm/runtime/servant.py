"""The admin facet of one instance: what launchers and `zccm list/ports/config` ask of it.

Reads (``state``, ``counters``, ``get``, ``info``) are answered on Zenoh's thread from what is
cheap to read: the ports' description, with their JSON Schemas, is built once, on the first
``info``. Writes (``set`` and the lifecycle transitions) are queued to the instance's executor,
so they hold its lock like everything else that touches the component. ``restart`` is the
container's (it replaces the instance) and is not answered here.
"""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING, Any

import zenoh

from zccm.deploy.plan import Endpoint
from zccm.errors import DecodeError, LifecycleError
from zccm.model.lifecycle import Transition
from zccm.model.message import short_reason
from zccm.model.ports import EventSink, EventSource, Facet, Receptacle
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

if TYPE_CHECKING:
    from zccm.runtime.instance import InstanceRuntime

TRANSITIONS = {t.value: t for t in Transition}
WRITES = {"set", *TRANSITIONS}


class Servant:
    def __init__(self, session: zenoh.Session, runtime: InstanceRuntime) -> None:
        self.runtime = runtime
        self._ports: list[PortInfo] | None = None
        self._queryable = session.declare_queryable(
            keys.admin(runtime.plan.name, runtime.spec.name, "*"), self._on_query)

    def _on_query(self, query: zenoh.Query) -> None:
        """A read may name many instances (each answers on its own key); a write one."""
        _, op = keys.admin_op(str(query.key_expr))
        runtime = self.runtime
        own = keys.admin(runtime.plan.name, runtime.spec.name, op)
        if op == "state":
            protocol.answer(query, StateReply(state=runtime.state.value,
                                              restarts=runtime.restarts), own)
        elif op == "counters":
            protocol.answer(query, CountersReply(
                counters=dataclasses.asdict(runtime.counters)), own)
        elif op == "get":
            protocol.answer(query, AttributeValues(values=self._attributes()), own)
        elif op == "info":
            protocol.answer(query, self.info(), own)
        elif op == "restart":
            return  # the container's, which answers it
        elif op not in WRITES:
            protocol.refuse(query, "UnknownOperation", f"no admin operation '{op}' (reads: "
                            f"{', '.join(ADMIN_READS)}; writes: {', '.join(ADMIN_WRITES)})")
        elif not protocol.names_one_key(query):
            return
        elif op == "set":
            runtime.executor.submit(self._set, query)
        else:
            runtime.executor.submit(self._transition, query, TRANSITIONS[op])

    def _attributes(self) -> dict[str, Any]:
        return self.runtime.component.attributes.model_dump(mode="json")

    def info(self) -> InstanceInfo:
        runtime, spec = self.runtime, self.runtime.spec
        if self._ports is None:
            self._ports = self._describe_ports()
        return InstanceInfo(
            deployment=runtime.plan.name, instance=spec.name, node=spec.node, type=spec.type,
            cls=spec.cls.type_name(), state=runtime.state.value, restarts=runtime.restarts,
            counters=dataclasses.asdict(runtime.counters), ports=self._ports,
            attributes=self._attributes(), last_error=runtime.last_error,
            last_drop=runtime.drops.last, result=runtime.result)

    def _describe_ports(self) -> list[PortInfo]:
        plan, name = self.runtime.plan, self.runtime.spec.name
        described = []
        for port in self.runtime.spec.cls.ports().values():
            here = Endpoint(name, port.name)
            entry: dict[str, Any] = {"name": port.name, "kind": port.kind,
                                     "type": port.type_name,
                                     "key": keys.data(plan.name, name, port.name)}
            if isinstance(port, EventSink):
                entry["links"] = [str(s) for s in plan.sources_of(here)]
            if isinstance(port, EventSource):
                entry["links"] = [str(s) for s in plan.events.get(here, [])]
            if isinstance(port, Receptacle) and (bound := plan.facets.get(here)):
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
