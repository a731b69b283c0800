"""Foxglove layouts: their message paths read as Foxglove reads them, and checked against a
recording's channels, so a shipped or edited layout is known to show something before anyone
opens it.

The grammar is Foxglove's published message-path grammar: a topic (slash-separated names of
``[a-zA-Z0-9_-]``, or any text in double quotes), then ``.field`` parts, each with an optional
``[index]`` or ``[start:end]`` slice and ``{field==value}`` filter, and ``.@modifier`` parts. A
zccm key with ``@`` in it (``@admin``, ``@log``) must therefore be quoted.
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from mcap.records import Channel, Schema

from zccm.data.mcapfile import Records, check_input, read_summary
from zccm.deploy.plan import Plan
from zccm.errors import UsageError
from zccm.files import read_bounded
from zccm.model import foxglove
from zccm.wire import keys

ID = re.compile(r"[a-zA-Z0-9_-]+")
TOPIC_PART = re.compile(r"/[a-zA-Z0-9_-]*")
SLICE_VALUE = r"(?:-?[0-9]+|\$[a-zA-Z0-9_-]*)"
SLICE = re.compile(rf"\[(?:{SLICE_VALUE}|{SLICE_VALUE}?:{SLICE_VALUE}?)\]")
SIMPLE_PATH = r"[a-zA-Z0-9_-]+(?:\.[a-zA-Z0-9_-]+)*"
FILTER_VALUE = (r"(?:-?[0-9]+(?:\.[0-9]+)?|'[^']*'|\"[^\"]*\"|true|false|\$[a-zA-Z0-9_-]*"
                r"|[a-zA-Z_][a-zA-Z0-9_]*)")
FILTER = re.compile(rf"\{{(?:{SIMPLE_PATH})?(?:(?:==|!=|>=|<=|>|<){FILTER_VALUE})?\}}")
MODIFIER = re.compile(r"\.@[a-zA-Z0-9_-]*(?:\( *[^()]* *\))?")
# where panels keep message paths and topics, by the config key that holds them
PATH_KEYS = ("value", "path", "topicPath", "xAxisPath")
TOPIC_KEYS = ("imageTopic", "calibrationTopic", "topicToRender")
TOPIC_MAPS = ("topics", "annotations")


class MessagePathError(ValueError):
    pass


@dataclass
class MessagePath:
    topic: str
    fields: list[str] = field(default_factory=list)  # names, in order; slices and filters left out
    sliced: list[bool] = field(default_factory=list)  # whether each field is indexed


def parse_message_path(text: str) -> MessagePath:
    """``text`` as Foxglove's parser reads it; MessagePathError names the column where it
    stops and what it expected there."""
    at, topic = _topic(text)
    path = MessagePath(topic)
    while at < len(text):
        if text.startswith(".@", at):
            found = MODIFIER.match(text, at)
            at = _advance(text, at, found, "a modifier such as .@abs")
        elif text[at] == ".":
            at += 1
            if at < len(text) and text[at] == '"':
                at, name = _quoted(text, at)
            else:
                found = ID.match(text, at)
                at = _advance(text, at, found, "a field name of [a-zA-Z0-9_-]")
                name = found.group() if found else ""
            path.fields.append(name)
            found = SLICE.match(text, at)
            path.sliced.append(found is not None)
            at = found.end() if found else at
            found = FILTER.match(text, at)
            at = found.end() if found else at
        elif text[at] == "{":
            at = _advance(text, at, FILTER.match(text, at), "a filter such as {id==3}")
        else:
            raise MessagePathError(f"column {at + 1}: {text[at]!r} cannot follow here (a "
                                   "topic with characters other than [a-zA-Z0-9_-/] is "
                                   'written in double quotes, "zccm/plan/@log")')
    return path


def _topic(text: str) -> tuple[int, str]:
    if text.startswith('"'):
        return _quoted(text, 0)
    at = 0
    found = ID.match(text)
    if found:
        at = found.end()
    while (part := TOPIC_PART.match(text, at)) is not None and part.end() > at:
        at = part.end()
    if at == 0:
        raise MessagePathError("column 1: expected a topic name")
    return at, text[:at]


def _quoted(text: str, at: int) -> tuple[int, str]:
    found = re.compile(r'"((?:[^"\\]|\\\\|\\")*)"').match(text, at)
    if found is None:
        raise MessagePathError(f"column {at + 1}: a quoted name is not closed")
    return found.end(), found.group(1).replace('\\"', '"').replace("\\\\", "\\")


def _advance(text: str, at: int, found: re.Match[str] | None, expected: str) -> int:
    if found is None or found.end() == at:
        raise MessagePathError(f"column {at + 1}: expected {expected}")
    return found.end()


@dataclass
class LayoutEntry:
    panel: str
    where: str  # the config key's path inside the panel
    text: str
    is_path: bool  # a message path, not a bare topic name


def layout_entries(layout: dict[str, Any]) -> list[LayoutEntry]:
    """Every message path and topic a layout's panels name."""
    entries: list[LayoutEntry] = []

    def walk(panel: str, node: Any, where: str) -> None:
        if isinstance(node, dict):
            for key, value in node.items():
                inner = f"{where}.{key}" if where else key
                if key in TOPIC_MAPS and isinstance(value, dict):
                    entries.extend(LayoutEntry(panel, inner, topic, False) for topic in value)
                if isinstance(value, str) and value and key in PATH_KEYS + TOPIC_KEYS:
                    entries.append(LayoutEntry(panel, inner, value, key in PATH_KEYS))
                else:
                    walk(panel, value, inner)
        elif isinstance(node, list):
            for index, value in enumerate(node):
                walk(panel, value, f"{where}[{index}]")

    for panel, config in layout.get("configById", {}).items():
        walk(panel, config, "")
    return entries


def load_layout(path: Path) -> dict[str, Any]:
    try:
        layout = json.loads(read_bounded(path, 16 * 2**20, "layout"))
    except json.JSONDecodeError as exc:
        raise UsageError(f"{path}:{exc.lineno}:{exc.colno}: not JSON: {exc.msg}") from None
    if not isinstance(layout, dict) or not isinstance(layout.get("configById"), dict) \
            or "layout" not in layout:
        raise UsageError(f"{path}: not a Foxglove layout (expected an object with "
                         "'configById' and 'layout')")
    return layout


def layout_problems(layout: dict[str, Any], *, channels: dict[str, dict[str, Any]] | None = None,
                    against: str = "the recording") -> list[str]:
    """What in a layout Foxglove would not show: a path that does not parse, a panel the
    arrangement names but does not configure; with ``channels`` (the topics of ``against``, a
    recording or a plan, and their JSON schemas), a topic that is not among them or a field
    its schema lacks."""
    problems = []
    for entry in layout_entries(layout):
        where = f"panel {entry.panel}, {entry.where}"
        if not entry.is_path:
            if channels is not None and entry.text not in channels:
                problems.append(f"{where}: no topic {entry.text!r} in {against}")
            continue
        try:
            path = parse_message_path(entry.text)
        except MessagePathError as exc:
            problems.append(f"{where}: {entry.text!r} does not parse: {exc}")
            continue
        if channels is None:
            continue
        schema = channels.get(path.topic)
        if schema is None:
            problems.append(f"{where}: no topic {path.topic!r} in {against}")
            continue
        missing = _missing_field(schema, path)
        if missing:
            problems.append(f"{where}: {entry.text!r}: {missing}")
    placed = set(_panels_placed(layout.get("layout")))
    problems += [f"the arrangement names panel {name}, which configById does not configure"
                 for name in sorted(placed - set(layout["configById"]))]
    return problems


def _missing_field(schema: dict[str, Any], path: MessagePath) -> str:
    if "properties" not in schema:  # a channel whose fields are not known here
        return ""
    node = schema
    for name, sliced in zip(path.fields, path.sliced, strict=True):
        properties = node.get("properties")
        if not isinstance(properties, dict) or name not in properties:
            known = ", ".join(sorted(properties)) if isinstance(properties, dict) else "none"
            return f"no field {name!r} in {node.get('title', 'the message')} (fields: {known})"
        node = properties[name]
        if sliced:
            if node.get("type") != "array":
                return f"{name} is not an array, so it takes no index"
            node = node.get("items", {})
    return ""


def _panels_placed(node: Any) -> list[str]:
    if isinstance(node, str):
        return [node]
    if isinstance(node, dict):
        return _panels_placed(node.get("first")) + _panels_placed(node.get("second"))
    return []


def renamed(layout: dict[str, Any], old: str, new: str) -> dict[str, Any]:
    """The layout with every topic of deployment ``old`` moved to deployment ``new``: a layout
    written for one plan serves another of the same shape."""
    text = json.dumps(layout)
    for quote in ('"', '\\"'):
        text = text.replace(f"{quote}zccm/{old}/", f"{quote}zccm/{new}/")
    return json.loads(text)


def channel_schemas(path: Path) -> dict[str, dict[str, Any]]:
    """Each topic of a recording and its JSON schema ({} for another encoding): from the
    summary when the file has one, else read through up to where it breaks."""
    check_input(path)
    schemas: dict[int, Schema] = {}
    channels: list[Channel] = []
    summary = read_summary(path)
    if summary is not None and summary.channels:
        schemas, channels = dict(summary.schemas), list(summary.channels.values())
    else:
        for record in Records(path):
            if isinstance(record, Schema):
                schemas[record.id] = record
            elif isinstance(record, Channel):
                channels.append(record)
    found = {}
    for channel in channels:
        schema = schemas.get(channel.schema_id)
        try:
            found[channel.topic] = json.loads(schema.data) if schema is not None \
                and schema.encoding == "jsonschema" else {}
        except ValueError:
            found[channel.topic] = {}
    return found


def plan_channels(plan: Plan) -> dict[str, dict[str, Any]]:
    """The topics a run of ``plan`` records, each with its JSON schema where it follows from
    the port's type ({} where each message picks its shape, an image's JPEG or raw): every
    source port, the gathered log, the clock and each instance's admin events."""
    found: dict[str, dict[str, Any]] = {keys.log(plan.name): foxglove.SCHEMAS["foxglove.Log"],
                                        keys.clock(plan.name): {}}
    for name, spec in plan.instances.items():
        for event in ("state", "progress", "log"):
            found[keys.admin_events(plan.name, name, event)] = {}
        for port in spec.cls.ports().values():
            if port.kind != "source":
                continue
            key = keys.data(plan.name, name, port.name)
            cls = port.type
            shown = getattr(cls, "__foxglove_schemas__", ())
            if not shown:
                found[key] = foxglove.shaped(
                    cls.model_json_schema(mode="serialization"))  # type: ignore[union-attr]
            else:  # one of Foxglove's shapes; which one, if several, each message decides
                found[key] = foxglove.SCHEMAS[shown[0]] if len(shown) == 1 else {}
    return found
