"""What `zccm list/ports/echo/hz/pub/call/config` do, on one session of the domain."""

from __future__ import annotations

import contextlib
import itertools
import json
import queue
import re
import sys
import threading
import time
from collections import deque
from typing import Any, TextIO

import zenoh

from zccm.deploy.yamlsrc import parse_value
from zccm.errors import AdminError, DecodeError, clipped, zenoh_reason
from zccm.model import foxglove
from zccm.model.message import (
    Envelope,
    describe_payload,
    json_depth,
    json_problem,
    load_json,
    message_type,
    split_encoding,
)
from zccm.runtime.audience import heard
from zccm.wire import keys, protocol
from zccm.wire.admin import ANSWER_WAIT, find_instance, info, infos, live_instances, unanswered
from zccm.wire.batch import message_count, messages_of
from zccm.wire.protocol import AttributeValues, EndedRun, InstanceInfo, NodeRuns


def list_instances(session: zenoh.Session, out: TextIO) -> int:
    rows = []
    found = infos(session, live_instances(session))
    for live, details in found.items():
        if isinstance(details, str):
            rows.append((live.deployment, live.node, live.instance, "?", "not answering"))
        else:
            rows.append((live.deployment, live.node, live.instance, details.type,
                         details.state))
    _table(out, ("DEPLOYMENT", "NODE", "INSTANCE", "TYPE", "STATE"), rows)
    if not rows:
        print("no live instances", file=out)
    if silent := unanswered(found):
        print(silent, file=sys.stderr)
    managers = node_managers(session)
    if managers:
        print(f"node managers: {', '.join(managers)}", file=out)
    for node, ended in ended_runs(session, managers):
        at = time.strftime("%Y-%m-%d %H:%M:%S", time.localtime(ended.at))
        print(f"ended by node {node} at {at}: {ended.deployment} (container {ended.handle}):"
              f" {ended.reason}", file=out)
    return 0


def ended_runs(session: zenoh.Session, managers: list[str]) -> list[tuple[str, EndedRun]]:
    """The runs that these node managers ended on their own lately (one that does not
    answer, or is too old to say, is left out)."""
    found = []
    for node in managers:
        with contextlib.suppress(AdminError):
            runs = protocol.ask(session, keys.node_manager(node, "runs"), NodeRuns,
                                timeout=ANSWER_WAIT)
            found += [(node, ended) for ended in runs.ended]
    return sorted(found, key=lambda pair: pair[1].at)


def node_managers(session: zenoh.Session) -> list[str]:
    found = set()
    for reply in session.liveliness().get(keys.node_alive("*"), timeout=ANSWER_WAIT):
        if reply.ok is not None:
            found.add(keys.node_of_manager(str(reply.ok.key_expr)))
    return sorted(found)


def show_ports(session: zenoh.Session, name: str, out: TextIO) -> int:
    details = info(session, find_instance(session, name))
    rows = []
    for port in details.ports:
        links = port.operations if port.kind == "facet" else port.links
        rows.append((port.name, port.kind, port.type, ", ".join(links) or "-"))
    _table(out, ("PORT", "KIND", "TYPE", "CONNECTED / OPERATIONS"), rows)
    counters = " ".join(f"{k}={v}" for k, v in details.counters.items())
    print(f"\n{details.deployment}/{details.instance} on {details.node}:"
          f" {details.state}, restarts={details.restarts}, {counters}", file=out)
    return 0


def resolve_key(session: zenoh.Session, target: str) -> str:
    """A full key expression as it is, or ``INSTANCE.PORT`` looked up among live instances."""
    if not keys.is_carried(target):
        raise AdminError(f"'{clipped(target, 40)}': a key has at most {keys.MAX_KEY}"
                         " characters")
    if keys.is_key_expression(target):
        return target
    instance, dot, port = target.rpartition(".")
    if not dot:
        raise AdminError(f"'{target}': expected a key expression or INSTANCE.PORT")
    live = find_instance(session, instance)
    return keys.data(live.deployment, live.instance, port)


def echo(session: zenoh.Session, target: str, out: TextIO, *, count: int | None = None,
         timeout: float | None = None, field: str | None = None) -> int:
    """Each message as a JSON line; with ``field``, only that field of its data, which the
    first message must have (a misspelt field is said at once, not printed as nulls)."""
    key = resolve_key(session, target)
    path = field_path(field) if field else None
    samples: queue.SimpleQueue[zenoh.Sample] = queue.SimpleQueue()
    subscriber = session.declare_subscriber(key, samples.put)
    seen = 0
    deadline = None if timeout is None else time.monotonic() + timeout
    try:
        while count is None or seen < count:
            try:
                sample = samples.get(timeout=0.2)
            except queue.Empty:
                if deadline is not None and time.monotonic() > deadline:
                    print(f"nothing on {key} within {timeout:g} s", file=sys.stderr)
                    return 1
                continue
            try:
                messages = messages_of(sample)
            except DecodeError as exc:
                print(f"{sample.key_expr}: a batch that does not split: {exc}", file=sys.stderr)
                continue
            for encoding, payload, head in messages[:None if count is None else count - seen]:
                described = _describe(str(sample.key_expr), encoding, payload, head)
                shown = described if path is None else field_of(
                    described["data"], path, f"{described['type']} on {described['key']}")
                print(json.dumps(shown), file=out, flush=True)
                seen += 1
    finally:
        subscriber.undeclare()
    return 0


def field_path(text: str) -> list[str | int]:
    """``a.b.0`` or ``a.b[0]`` as the names and indexes it walks."""
    parts: list[str | int] = []
    for part in text.replace("[", ".").replace("]", "").split("."):
        if not part:
            raise AdminError(f"--field {text}: an empty part (expected a.b, a.0 or a[0])")
        parts.append(int(part) if part.lstrip("-").isdigit() else part)
    return parts


def field_of(data: Any, path: list[str | int], what: str) -> Any:
    """The value at ``path`` in a message's data; AdminError naming what is there instead."""
    value = data
    for depth, part in enumerate(path):
        walked = ".".join(map(str, path[:depth])) or "the message"
        indexed = isinstance(part, int) and isinstance(value, list) \
            and -len(value) <= part < len(value)
        if indexed or (isinstance(part, str) and isinstance(value, dict) and part in value):
            value = value[part]
        elif isinstance(value, dict):
            raise AdminError(f"--field: {walked} of {what} has no field '{part}' (fields:"
                             f" {', '.join(map(str, value)) or 'none'})")
        elif isinstance(value, list):
            raise AdminError(f"--field: {walked} of {what} is a list of {len(value)}, so"
                             f" '{part}' is not an index of it")
        else:
            raise AdminError(f"--field: {walked} of {what} is {json.dumps(value)[:40]}, which"
                             f" has no '{part}'")
    return value


def _describe(key: str, encoding: str, payload: bytes, head: bytes | None) -> dict[str, Any]:
    envelope = Envelope.unpack(head)
    known = envelope.seq > 0
    return {"key": key, "type": split_encoding(encoding)[1],
            "seq": envelope.seq if known else None,
            "stamp": envelope.stamp_ns / 1e9 if known else None,
            "data": describe_payload(encoding, payload, envelope.header)}


def hz(session: zenoh.Session, target: str, out: TextIO, *, duration: float | None = None,
       every: float = 1.0, window: int = 10000) -> int:
    """The rate over the last ``window`` messages, reported every ``every`` s, as ros2
    topic hz does (its -w is a number of messages too)."""
    key = resolve_key(session, target)
    arrivals: deque[float] = deque(maxlen=window)
    lock = threading.Lock()
    reported = 0.0  # the newest arrival the last report saw

    def on_sample(sample: zenoh.Sample) -> None:
        now, messages = time.monotonic(), message_count(sample)
        with lock:
            arrivals.extend([now] * messages)

    subscriber = session.declare_subscriber(key, on_sample)
    started = time.monotonic()
    try:
        while duration is None or time.monotonic() - started < duration:
            time.sleep(every)
            with lock:
                recent = list(arrivals)
            if len(recent) < 2 or recent[-1] == reported:
                print(f"{key}: no {'new ' if recent else ''}messages", file=out, flush=True)
                continue
            reported = recent[-1]
            gaps = [b - a for a, b in itertools.pairwise(recent)]
            mean = sum(gaps) / len(gaps)
            spread = (sum((g - mean) ** 2 for g in gaps) / len(gaps)) ** 0.5
            print(f"{key}: {1 / mean:.2f} Hz  (window {len(recent)} msgs: min gap"
                  f" {min(gaps) * 1e3:.2f} ms, max {max(gaps) * 1e3:.2f} ms, std dev"
                  f" {spread * 1e3:.2f} ms)", file=out, flush=True)
    finally:
        subscriber.undeclare()
    return 0


MAX_JSON_DEPTH = 64  # of JSON typed by a user: deeper is a mistake, or an attack on a parser


def user_json(text: str, what: str) -> Any:
    depth = json_depth(text)
    if depth > MAX_JSON_DEPTH:
        raise AdminError(f"{what}: nested {depth} deep; JSON given here nests at most"
                         f" {MAX_JSON_DEPTH} deep")
    try:
        return json.loads(text)
    except ValueError as exc:
        raise AdminError(f"{what}: not JSON: {exc}") from None


DROP_PATIENCE = 1.0  # s pub watches the receiving instance for a drop of what it sent
TYPE_NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_.:-]{0,199}$")


MATCH_PATIENCE = 2.0  # s a publication waits to see a subscriber


def pub(session: zenoh.Session, target: str, text: str, out: TextIO, *,
        type_name: str | None = None, count: int = 1, rate: float = 10.0) -> int:
    """Publish a JSON message, checked: against its class where this host can import it,
    and, on a port of a live instance, by whether that instance dropped it."""
    key = resolve_key(session, target)
    data = user_json(text, "payload")
    if type_name is not None and not TYPE_NAME.match(type_name):
        raise AdminError(f"--type {type_name[:40]!r}: a type name is letters, digits, '.', "
                         "'_', ':' and '-', at most 200 of them")
    type_name = type_name or _port_type(session, key)
    if problem := json_problem(type_name, data):
        raise AdminError(problem)
    receiver = keys.split_data_key(key)
    before = _receipt(session, receiver)
    encoding = zenoh.Encoding(f"application/json;{type_name}")
    publisher = session.declare_publisher(key, encoding=encoding,
                                          congestion_control=zenoh.CongestionControl.BLOCK)
    deadline = time.monotonic() + MATCH_PATIENCE  # subscribers' declarations, on their way
    while not heard(publisher) and time.monotonic() < deadline:
        time.sleep(0.05)
    if not heard(publisher):
        publisher.undeclare()
        raise AdminError(f"nobody may receive on {key}: no subscriber in reach declares it"
                         " (nothing reads it, or this identity may not publish there)")
    payload = json.dumps(data).encode()
    for seq in range(1, count + 1):
        publisher.put(payload, attachment=Envelope(time.time_ns(), time.time_ns(), seq).pack())
        if seq < count:
            time.sleep(1.0 / rate)
    time.sleep(0.1)
    publisher.undeclare()
    if receiver is not None:
        _confirm(session, receiver, before, count, key)
    print(f"published {count} x {type_name} on {key}", file=out)
    return 0


def _confirm(session: zenoh.Session, receiver: tuple[str, str, str],
             before: tuple[int, int, str] | None, count: int, key: str) -> None:
    """That the instance whose port ``key`` is took what was sent, or why it did not."""
    instance = receiver[1]
    if before is None:
        raise AdminError(f"sent {count} on {key}, but {instance} does not answer (not live, or this"
                         " identity may not ask it), so nothing confirms they arrived (in a"
                         " locked-down domain only the operator may ask)")
    after = before
    deadline = time.monotonic() + DROP_PATIENCE  # a busy sink handles it a little later
    while time.monotonic() < deadline:
        time.sleep(0.1)
        after = _receipt(session, receiver) or after
        if after[1] > before[1]:
            raise AdminError(f"{instance} dropped {after[1] - before[1]} of {count}: {after[2]}")
        if after[0] - before[0] >= count:
            return
    if after[0] == before[0]:
        raise AdminError(f"{instance} received none of the {count} sent on {key}: the domain's "
                         "access rules keep this identity from publishing there")


def _receipt(session: zenoh.Session,
             receiver: tuple[str, str, str] | None) -> tuple[int, int, str] | None:
    """(received, dropped, last drop's reason) of the instance a port key belongs to, if it
    answers."""
    if receiver is None:
        return None
    try:
        details = protocol.ask(session, keys.admin(receiver[0], receiver[1], "info"),
                               InstanceInfo, timeout=ANSWER_WAIT)
    except AdminError:
        return None
    counters = details.counters
    return counters.get("received", 0), counters.get("dropped", 0), details.last_drop


def _port_type(session: zenoh.Session, key: str) -> str:
    parts = keys.split_data_key(key)
    if parts is None:
        raise AdminError(f"{key}: not a port key; give --type")
    deployment, instance, port = parts
    details = protocol.ask(session, keys.admin(deployment, instance, "info"), InstanceInfo,
                           timeout=ANSWER_WAIT)
    for entry in details.ports:
        if entry.name == port and entry.kind in ("source", "sink"):
            return entry.type
    raise AdminError(f"{deployment}/{instance} has no event port '{port}'")


def call(session: zenoh.Session, target: str, text: str, out: TextIO, *,
         timeout: float = 5.0) -> int:
    path, _, op = target.rpartition(".")
    instance, _, facet = path.rpartition(".")
    if not instance or not facet or not op:
        raise AdminError(f"'{target}': expected INSTANCE.FACET.OPERATION")
    arguments = user_json(text or "{}", "arguments")
    live = find_instance(session, instance)
    key = keys.operation(live.deployment, live.instance, facet, op)
    for reply in session.get(key, payload=json.dumps(arguments).encode(), timeout=timeout):
        if reply.ok is None:
            raw = protocol.error_payload(reply)
            error = protocol.error_of(raw)
            raise AdminError(f"{error.type}: {error.message}" if error
                             else f"{key}: {zenoh_reason(raw.decode('utf-8', 'replace'))}")
        try:
            result = load_json(reply.ok.payload.to_bytes())
        except ValueError as exc:
            raise AdminError(f"{key} answered with what is not JSON: {exc}") from None
        print(json.dumps(result), file=out)
        return 0
    raise AdminError(f"no answer on {key} (is {instance} providing facet '{facet}'?)")


def config(session: zenoh.Session, action: str, name: str, out: TextIO, *,
           attr: str | None = None, value: str | None = None) -> int:
    live = find_instance(session, name)
    if action == "get":
        attributes = protocol.ask(session, keys.admin(live.deployment, live.instance, "get"),
                                  AttributeValues).values
        if attr is None:
            print(json.dumps(attributes, indent=2), file=out)
        elif attr not in attributes:
            raise AdminError(f"{name} has no attribute '{attr}' (has: {', '.join(attributes)})")
        else:
            print(json.dumps(attributes[attr]), file=out)
        return 0
    if attr is None or value is None:
        raise AdminError("config set needs INSTANCE ATTR VALUE")
    try:
        parsed = parse_value(value)
    except ValueError as exc:
        raise AdminError(f"{attr}: {exc}") from None
    updated = protocol.ask(session, keys.admin(live.deployment, live.instance, "set"),
                           AttributeValues,
                           request=AttributeValues(values={attr: parsed})).values
    print(json.dumps({attr: updated[attr]}), file=out)
    return 0


def topics(session: zenoh.Session) -> dict[str, dict[str, Any]]:
    """Every data key of the live instances: its type, who puts on it, who reads it."""
    found: dict[str, dict[str, Any]] = {}
    answers = infos(session, live_instances(session))
    if silent := unanswered(answers):
        print(silent, file=sys.stderr)
    for details in answers.values():
        if isinstance(details, str):
            continue
        for port in details.ports:
            if port.kind != "source":
                continue
            entry = found.setdefault(port.key, {"key": port.key, "type": port.type,
                                                "publishers": [], "subscribers": []})
            entry["publishers"].append(f"{details.deployment}/{details.instance}.{port.name}")
            entry["subscribers"] += [f"{details.deployment}/{link}" for link in port.links]
    return dict(sorted(found.items()))


def topic_list(session: zenoh.Session, out: TextIO, *, as_json: bool = False,
               names: bool = False) -> int:
    found = topics(session)
    if names:
        for key in found:
            print(key, file=out)
        return 0
    if as_json:
        print(json.dumps(list(found.values()), indent=1), file=out)
        return 0
    _table(out, ("KEY", "TYPE", "PUBLISHERS", "SUBSCRIBERS"),
           [(t["key"], t["type"], len(t["publishers"]), len(t["subscribers"]))
            for t in found.values()])
    if not found:
        print("no live instances publish anything", file=out)
    return 0


def topic_info(session: zenoh.Session, target: str, out: TextIO, *, as_json: bool = False) -> int:
    key = resolve_key(session, target)
    found = topics(session).get(key)
    if found is None:
        raise AdminError(f"{target}: no live instance publishes on {key}"
                         " (`zccm topic list` shows what is published)")
    if as_json:
        print(json.dumps(found, indent=1), file=out)
        return 0
    print(f"key: {found['key']}\ntype: {found['type']}", file=out)
    for role in ("publishers", "subscribers"):
        print(f"{role} ({len(found[role])}): {', '.join(found[role]) or '-'}", file=out)
    return 0


def foxglove_writers() -> dict[str, list[str]]:
    """Each Foxglove schema zccm writes, and the zccm types written in it."""
    found: dict[str, list[str]] = {}
    for name in protocol.known_message_types():
        cls = message_type(name)
        if cls is None or cls.type_name() != name:  # an older name of a type: listed once
            continue
        for schema in cls.__foxglove_schemas__:
            found.setdefault(schema, []).append(name)
    return found


def interface_list(out: TextIO) -> int:
    for name in protocol.known_message_types():
        shown = getattr(message_type(name), "__foxglove_schemas__", ())
        print(name + (f"  (in Foxglove: {', '.join(shown)})" if shown else ""), file=out)
    for schema, writers in sorted(foxglove_writers().items()):
        print(f"{schema}  (Foxglove's; zccm writes {', '.join(writers)} in it)", file=out)
    return 0


def interface_show(name: str, out: TextIO) -> int:
    """A zccm type's JSON Schema, or one of Foxglove's by the name Foxglove shows for a
    channel, with the zccm types written in it."""
    cls = message_type(name)
    if cls is None and name in foxglove.SCHEMAS:
        writers = foxglove_writers().get(name, [])
        print(f"Foxglove's {name}; zccm writes {', '.join(writers) or 'no type'} in it"
              " (`zccm interface show TYPE` for the type itself)", file=sys.stderr)
        print(json.dumps(foxglove.SCHEMAS[name], indent=1), file=out)
        return 0
    if cls is None:
        known = ", ".join([*protocol.known_message_types(), *sorted(foxglove.SCHEMAS)])
        raise AdminError(f"{name}: no such message type here (known: {known})")
    shown = cls.__foxglove_schemas__
    if shown:
        print(f"in recordings and the live view, Foxglove shows it as {' or '.join(shown)}"
              f" (`zccm interface show {shown[0]}`)", file=sys.stderr)
    print(json.dumps(cls.model_json_schema(), indent=1), file=out)
    return 0


def _table(out: TextIO, header: tuple[str, ...], rows: list[tuple[Any, ...]]) -> None:
    widths = [max(len(str(r[i])) for r in [header, *rows]) for i in range(len(header))]
    for row in [header, *rows]:
        print("  ".join(str(c).ljust(w) for c, w in zip(row, widths, strict=True)).rstrip(),
              file=out)
