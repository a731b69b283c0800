"""Deployment plans: the YAML file, every check that can run before launch, and the result.

A plan names instances (type, logical node, attributes, restart policy) and connections
(event source -> sinks, receptacle -> facet). ``load_plan`` returns a checked ``Plan`` or
raises ``PlanError`` with every problem found, each naming file, line and key.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from pydantic import ValidationError

from zccm.deploy import registry
from zccm.deploy.entries import (
    EFFECT_KEYS,
    ClockEntry,
    InstanceEntry,
    LinkEffects,
    PlanEntry,
    RestartPolicy,
)
from zccm.deploy.templates import expand
from zccm.deploy.wiring import Link, NodePart, Wiring
from zccm.deploy.yamlsrc import KeyPath, Located, dotted, parse_value
from zccm.deploy.yamlsrc import load as load_yaml
from zccm.errors import PlanError, clipped, reason_of
from zccm.model.component import Component
from zccm.model.message import Message, number_fields
from zccm.model.ports import EventSink, EventSource, Facet, Port, Receptacle
from zccm.wire import keys

ComponentType = type[Component]


@dataclass
class InstanceSpec:
    name: str
    type: str
    cls: ComponentType
    node: str
    attributes: dict[str, Any]
    restart: RestartPolicy
    max_restarts: int
    backoff: float
    finite: bool
    expendable: bool = False


@dataclass(frozen=True)
class Endpoint:
    instance: str
    port: str

    def __str__(self) -> str:
        return f"{self.instance}.{self.port}"


@dataclass
class Plan:
    """A checked plan: its instances with their resolved types and attributes, its
    connections, its clock; ``wiring`` and ``part`` cut out what one instance or node needs."""

    name: str
    source: Path
    document: dict[str, Any]
    instances: dict[str, InstanceSpec]
    events: dict[Endpoint, list[Endpoint]]
    facets: dict[Endpoint, Endpoint]
    clock: ClockEntry | None
    warnings: list[str] = field(default_factory=list)
    # what a connection does to its messages, by (source, sink), where it does anything
    effects: dict[tuple[Endpoint, Endpoint], LinkEffects] = field(default_factory=dict)
    text: str = ""  # the file as read, before overrides
    overrides: list[str] = field(default_factory=list)  # the --set settings applied to it
    variables: list[str] = field(default_factory=list)  # the --var settings it was expanded with

    @property
    def nodes(self) -> list[str]:
        return sorted({spec.node for spec in self.instances.values()})

    def instances_on(self, node: str) -> list[str]:
        return [name for name, spec in self.instances.items() if spec.node == node]

    def sources_of(self, sink: Endpoint) -> list[Endpoint]:
        return [src for src, sinks in self.events.items() if sink in sinks]

    def start_order(self) -> list[str]:
        """Providers before their users; sinks before their sources where no cycle forbids.

        Activating a sink before its source means no early event meets an inactive
        receiver; an event cycle is broken at the first instance in plan order.
        """
        hard: dict[str, set[str]] = {name: set() for name in self.instances}
        soft: dict[str, set[str]] = {name: set() for name in self.instances}
        for user, provider in self.facets.items():
            if user.instance != provider.instance:
                hard[user.instance].add(provider.instance)
        for source, sinks in self.events.items():
            soft[source.instance] |= {s.instance for s in sinks} - {source.instance}
        order: list[str] = []
        pending = list(self.instances)
        while pending:
            placed = set(order)
            ready = ([n for n in pending if hard[n] | soft[n] <= placed]
                     or [n for n in pending if hard[n] <= placed] or pending)
            order.append(ready[0])
            pending.remove(ready[0])
        return order

    def wiring(self, instance: str) -> Wiring:
        """What ``instance`` needs of the plan to run: the far end of each of its ports."""
        spec = self.instances[instance]

        def link(end: Endpoint, effects: LinkEffects | None = None) -> Link:
            node = self.instances[end.instance].node
            return Link(instance=end.instance, port=end.port, node=node, effects=effects)

        sinks, sources, providers, facets = {}, {}, {}, []
        for port in spec.cls.ports().values():
            here = Endpoint(instance, port.name)
            if isinstance(port, EventSource):
                sinks[port.name] = [link(s, self.effects.get((here, s)))
                                    for s in self.events.get(here, [])]
            elif isinstance(port, EventSink):
                sources[port.name] = [link(s, self.effects.get((s, here)))
                                      for s in self.sources_of(here)]
            elif isinstance(port, Receptacle) and here in self.facets:
                providers[port.name] = link(self.facets[here])
            elif isinstance(port, Facet):
                facets.append(port.name)
        return Wiring(deployment=self.name, instance=instance, node=spec.node, type=spec.type,
                      attributes=spec.attributes, sinks=sinks, sources=sources,
                      providers=providers, facets=facets)

    def part(self, node: str, *, instances: list[str] | None = None,
             absent: Iterable[str] = ()) -> NodePart:
        """What the container of ``node`` hosts (all its instances, or these), in start
        order; ``absent``: instances no container of this launch runs."""
        hosted = set(instances or self.instances_on(node))
        clock_node = self.instances[self.clock.source].node if self.clock else None
        return NodePart(deployment=self.name, node=node, nodes=self.nodes, clock=self.clock,
                        clock_node=clock_node, absent=sorted(absent),
                        instances=[self.wiring(n) for n in self.start_order() if n in hosted])


def apply_overrides(located: Located, overrides: list[str]) -> tuple[list[str], set[KeyPath]]:
    """Apply ``INSTANCE.ATTR=VALUE`` settings; returns problems and the paths they set.

    ``clock.FIELD=VALUE`` sets the plan's clock (rate, step, lead) unless an instance is
    named ``clock``.
    """
    problems: list[str] = []
    touched: set[KeyPath] = set()
    data = located.data if isinstance(located.data, dict) else {}
    instances = data.get("instances")
    for item in overrides:
        target, eq, text = item.partition("=")
        instance, dot, attr = target.partition(".")
        if not eq or not dot or not attr:
            problems.append(f"--set {item}: expected INSTANCE.ATTR=VALUE")
            continue
        if instance == "clock" and isinstance(data.get("clock"), dict) and not (
                isinstance(instances, dict) and "clock" in instances):
            try:
                data["clock"][attr] = parse_value(text)
            except ValueError as exc:
                problems.append(f"--set {item}: {exc}")
                continue
            touched.add(("clock", attr))
            continue
        if not isinstance(instances, dict) or not isinstance(instances.get(instance), dict):
            known = ", ".join(instances) if isinstance(instances, dict) else "none"
            problems.append(f"--set {item}: no instance '{instance}' in the plan (have: {known})")
            continue
        try:
            value = parse_value(text)
        except ValueError as exc:
            problems.append(f"--set {item}: {exc}")
            continue
        attributes = instances[instance].setdefault("attributes", {})
        *parents, leaf = attr.split(".")
        walked: list[str] = []
        for part in parents:
            walked.append(part)
            attributes = attributes.setdefault(part, {})
            if not isinstance(attributes, dict):
                break
        if not isinstance(attributes, dict):
            where = ".".join([instance, *walked]) if walked else f"{instance}.attributes"
            problems.append(f"--set {item}: {where} is a value, not a mapping of attributes")
            continue
        attributes[leaf] = value
        touched.add(("instances", instance, "attributes", *attr.split(".")))
    return problems, touched


def load_plan(path: Path | str, *, overrides: list[str] | None = None,
              variables: list[str] | None = None) -> Plan:
    """The plan at ``path``, its variables (``--var``) and repeats expanded first, then its
    ``--set`` overrides applied (so they may name a repeated instance), then checked."""
    path = Path(path)
    located = load_yaml(path)
    registry.add_search_path(path.parent)
    expand(located, variables or [])
    problems, touched = apply_overrides(located, overrides or [])
    if problems:
        raise PlanError(problems)
    plan = check(located, touched)
    plan.overrides = list(overrides or [])
    plan.variables = list(variables or [])
    return plan


def check(located: Located, touched: set[KeyPath]) -> Plan:
    problems: list[str] = []
    data = located.data
    if not isinstance(data, dict):
        raise PlanError([located.problem((), "a plan is a mapping with name, instances, ...")])
    try:
        entry = PlanEntry.model_validate(data)
    except ValidationError as exc:
        raise PlanError(_validation_problems(located, (), exc, touched)) from None
    if not keys.is_valid_name(entry.name):
        problems.append(located.problem(("name",), f"'{clipped(entry.name)}' is not a valid"
                                        f" name ({keys.NAME_RULE})"))
    specs = _check_instances(located, entry, touched, problems)
    effects: dict[tuple[Endpoint, Endpoint], LinkEffects] = {}
    events, facets = _check_connections(located, entry, specs, problems, effects)
    if entry.clock and entry.clock.source not in entry.instances:
        problems.append(located.problem(
            ("clock", "source"), f"no instance '{entry.clock.source}' to be the clock source"))
    elif entry.clock and entry.instances[entry.clock.source].expendable:
        problems.append(located.problem(
            ("instances", entry.clock.source, "expendable"), "the clock's source cannot be"
            " expendable: without it simulated time stops (make another instance the source)"))
    plan = Plan(entry.name, Path(located.source), data, specs, events, facets, entry.clock,
                text=located.text, effects=effects)
    _check_call_cycles(located, plan, problems)
    _note_unbound_receptacles(located, plan)
    if problems:
        raise PlanError(problems)
    return plan


def _validation_problems(located: Located, prefix: KeyPath, exc: ValidationError,
                         touched: set[KeyPath]) -> list[str]:
    problems = []
    for err in exc.errors():
        path = (*prefix, *err["loc"])
        message = reason_of(err)
        if err["type"] not in ("extra_forbidden", "missing") and "input" in err and not \
                isinstance(err["input"], dict):
            message += f" (got {err['input']!r})"
        origin = next((t for t in touched if path[: len(t)] == t), None)
        if origin is not None:
            target = origin if origin[0] == "clock" else origin[1:2] + origin[3:]
            problems.append(f"--set {dotted(target)}: {message}")
        else:
            problems.append(located.problem(path, message))
    return problems


def _check_instances(located: Located, entry: PlanEntry, touched: set[KeyPath],
                     problems: list[str]) -> dict[str, InstanceSpec]:
    specs: dict[str, InstanceSpec] = {}
    for name, inst in entry.instances.items():
        base: KeyPath = ("instances", name)
        if not keys.is_valid_name(name):
            problems.append(located.problem(base, f"'{clipped(name)}' is not a valid instance"
                                            f" name ({keys.NAME_RULE})"))
        if not keys.is_valid_name(inst.node):
            problems.append(located.problem((*base, "node"), f"'{clipped(inst.node)}' is not a"
                                            f" valid node name ({keys.NAME_RULE})"))
        try:
            cls = registry.resolve(inst.type)
        except registry.UnknownType as exc:
            problems.append(located.problem((*base, "type"), str(exc)))
            continue
        try:
            attributes = cls.Attributes.model_validate(inst.attributes)
        except ValidationError as exc:
            problems += _validation_problems(located, (*base, "attributes"), exc, touched)
            continue
        meaning = cls.attribute_problems(attributes)
        for attr, message in meaning:
            path = (*base, "attributes", attr)
            problems.append(f"--set {name}.{attr}: {message}" if path in touched
                            else located.problem(path, message))
        if meaning:
            continue
        specs[name] = InstanceSpec(
            name, inst.type, cls, inst.node, attributes.model_dump(mode="json"), inst.restart,
            inst.max_restarts, inst.backoff, cls.finite if inst.finite is None else inst.finite,
            inst.expendable,
        )
    return specs


def _endpoint(located: Located, path: KeyPath, text: Any, specs: dict[str, InstanceSpec],
              instances: dict[str, InstanceEntry], kinds: tuple[type[Port], ...], role: str,
              problems: list[str]) -> tuple[Endpoint, Port] | None:
    if not isinstance(text, str) or "." not in text:
        problems.append(located.problem(path, f"expected INSTANCE.PORT, got {text!r}"))
        return None
    instance, _, port_name = text.partition(".")
    if instance not in instances:
        problems.append(located.problem(path, f"dangling connection: no instance '{instance}'"
                                        f" (have: {', '.join(instances)})"))
        return None
    spec = specs.get(instance)
    if spec is None:  # its type did not resolve; already reported
        return None
    port = spec.cls.ports().get(port_name)
    if port is None:
        have = ", ".join(f"{n} ({p.kind})" for n, p in spec.cls.ports().items()) or "no ports"
        problems.append(located.problem(path,
                                        f"{spec.type} has no port '{port_name}' (has: {have})"))
        return None
    if not isinstance(port, kinds):
        wanted = " or ".join(k.kind for k in kinds)
        problems.append(located.problem(path, f"'{text}' is a {port.kind}; {role} needs {wanted}"))
        return None
    return Endpoint(instance, port_name), port


def _check_connections(
    located: Located, entry: PlanEntry, specs: dict[str, InstanceSpec], problems: list[str],
    effects: dict[tuple[Endpoint, Endpoint], LinkEffects]
) -> tuple[dict[Endpoint, list[Endpoint]], dict[Endpoint, Endpoint]]:
    events: dict[Endpoint, list[Endpoint]] = {}
    facets: dict[Endpoint, Endpoint] = {}
    sink_sources: dict[Endpoint, list[tuple[Endpoint, str]]] = {}
    for i, conn in enumerate(entry.connections):
        path: KeyPath = ("connections", i)
        if not isinstance(conn, dict):
            problems.append(located.problem(path, "expected {from: A.PORT, to: B.PORT}"
                                            " or {uses: A.RECEPTACLE, provides: B.FACET}"))
            continue
        shape = set(conn) - EFFECT_KEYS if {"from", "to"} <= set(conn) else set(conn)
        if shape == {"from", "to"}:
            made = _effects(located, path, conn, problems)
            found = _endpoint(located, (*path, "from"), conn["from"], specs, entry.instances,
                              (EventSource,), "'from'", problems)
            targets = conn["to"] if isinstance(conn["to"], list) else [conn["to"]]
            for j, target in enumerate(targets):
                tpath = (*path, "to", j) if isinstance(conn["to"], list) else (*path, "to")
                sink = _endpoint(located, tpath, target, specs, entry.instances, (EventSink,),
                                 "'to'", problems)
                if found is None or sink is None:
                    continue
                (src, src_port), (dst, dst_port) = found, sink
                if src_port.type_name != dst_port.type_name:
                    others = [str(e) for e, s in sink_sources.get(dst, [])]
                    also = f" (it also receives from {', '.join(others)})" if others else ""
                    problems.append(located.problem(
                        tpath, f"type mismatch: {src} sends {src_port.type_name},"
                        f" {dst} expects {dst_port.type_name}{also}"))
                    continue
                if dst in events.get(src, []):
                    problems.append(located.problem(tpath, f"duplicate connection {src} -> {dst}"))
                    continue
                events.setdefault(src, []).append(dst)
                sink_sources.setdefault(dst, []).append((src, src_port.type_name))
                if made is not None and made.describe():
                    if problem := _effects_problem(made, dst_port):
                        problems.append(located.problem(path, problem))
                    effects[(src, dst)] = made
        elif shape == {"uses", "provides"}:
            user = _endpoint(located, (*path, "uses"), conn["uses"], specs, entry.instances,
                             (Receptacle,), "'uses'", problems)
            provider = _endpoint(located, (*path, "provides"), conn["provides"], specs,
                                 entry.instances, (Facet,), "'provides'", problems)
            if user is None or provider is None:
                continue
            (rec, rec_port), (fac, fac_port) = user, provider
            if rec_port.type_name != fac_port.type_name:
                problems.append(located.problem(
                    (*path, "provides"), f"interface mismatch: {rec} uses {rec_port.type_name},"
                    f" {fac} provides {fac_port.type_name}"))
                continue
            if rec in facets:
                problems.append(located.problem(
                    (*path, "uses"), f"receptacle {rec} is already bound to {facets[rec]}"))
                continue
            facets[rec] = fac
        else:
            problems.append(located.problem(
                path, f"unknown connection shape with keys {sorted(shape)}: expected"
                " {from, to} (with any of " + ", ".join(sorted(EFFECT_KEYS)) + ") or"
                " {uses, provides}"))
    return events, facets


def _effects(located: Located, path: KeyPath, conn: dict[str, Any],
             problems: list[str]) -> LinkEffects | None:
    given = {k: v for k, v in conn.items() if k in EFFECT_KEYS}
    try:
        return LinkEffects.model_validate(given)
    except ValidationError as exc:
        problems.extend(_validation_problems(located, path, exc, set()))
        return None


def _effects_problem(effects: LinkEffects, sink: Port) -> str:
    """Why a connection's quantize or offset cannot act on what its sink takes."""
    cls = sink.type
    assert issubclass(cls, Message)  # a sink's port carries messages
    numbers = set(number_fields(cls))
    wanted = set(effects.offset)
    if effects.quantize is not None:
        if effects.quantize.fields is None and not number_fields(cls, floats_only=True):
            return (f"quantize: {sink.type_name} has no float field to round (name the"
                    f" fields to round: {{step: ..., fields: [...]}}; its numeric fields:"
                    f" {', '.join(sorted(numbers)) or 'none'})")
        wanted |= set(effects.quantize.fields or [])
    unknown = sorted(wanted - numbers)
    if unknown:
        return (f"{', '.join(unknown)}: no numeric field of {sink.type_name} (its numeric"
                f" fields: {', '.join(sorted(numbers)) or 'none'})")
    return ""


def _check_call_cycles(located: Located, plan: Plan, problems: list[str]) -> None:
    """Each instance serves calls on one thread, so a cycle of calls can deadlock."""
    bound: dict[str, list[Endpoint]] = {}
    for user in plan.facets:
        bound.setdefault(user.instance, []).append(user)
    reported: set[frozenset[Endpoint]] = set()

    def walk(instance: str, via: list[Endpoint], on_path: list[str]) -> None:
        for receptacle in bound.get(instance, []):
            target = plan.facets[receptacle].instance
            chain = [*via, receptacle]
            if target not in on_path:
                walk(target, chain, [*on_path, target])
                continue
            cycle = chain[on_path.index(target):]
            if frozenset(cycle) in reported:
                continue
            reported.add(frozenset(cycle))
            steps = ", ".join(f"{r} -> {plan.facets[r]}" for r in cycle)
            problems.append(located.problem(
                ("connections", _connection_index(plan, cycle[0])),
                f"cycle of synchronous facet calls: {steps}"
                " (each instance serves calls on one thread, so this can deadlock)"))

    for instance in bound:
        walk(instance, [], [instance])


def _connection_index(plan: Plan, user: Endpoint) -> int:
    for i, conn in enumerate(plan.document.get("connections", [])):
        if isinstance(conn, dict) and conn.get("uses") == str(user):
            return i
    return 0


def _note_unbound_receptacles(located: Located, plan: Plan) -> None:
    for name, spec in plan.instances.items():
        for port in spec.cls.ports().values():
            if (isinstance(port, Receptacle) and not port.optional
                    and Endpoint(name, port.name) not in plan.facets):
                plan.warnings.append(located.problem(
                    ("instances", name), f"receptacle {name}.{port.name} is not connected;"
                    " calls through it will raise NotConnected"))
