"""YAML that remembers where each value came from, so errors can name file, line and key.

Plans and domains are small hand-written files, so the loader is bounded where YAML is not:
a file of at most ``MAX_BYTES``, nesting at most ``MAX_DEPTH`` deep, and at most
``MAX_VALUES`` values once aliases are expanded (a nine-level "billion laughs" is refused, an
anchor reused for a few instances is fine). Whatever is wrong is a ``PlanError`` naming the
file and line, never a traceback.
"""

from __future__ import annotations

import datetime
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from zccm.errors import PlanError, clipped
from zccm.files import FileRuleError, read_bounded

KeyPath = tuple[str | int, ...]
MAX_BYTES = 1 << 20
MAX_DEPTH = 64
MAX_VALUES = 100_000
PLAIN_TAGS = ("tag:yaml.org,2002:map", "tag:yaml.org,2002:seq")


@dataclass
class Located:
    """A parsed document plus the (line, column) of every key path in it."""

    source: str
    data: Any
    marks: dict[KeyPath, tuple[int, int]] = field(default_factory=dict)
    text: str = ""  # the document as read, for what a recording stores of it
    # what made an expanded part (zccm/deploy/templates.py): "(where i = 3)", by its path
    notes: dict[KeyPath, str] = field(default_factory=dict)

    def where(self, path: KeyPath) -> str:
        """``file:line:col`` of the deepest part of ``path`` that is in the document."""
        for end in range(len(path), -1, -1):
            mark = self.marks.get(tuple(path[:end]))
            if mark:
                return f"{self.source}:{mark[0]}:{mark[1]}"
        return self.source

    def problem(self, path: KeyPath, message: str) -> str:
        key = clipped(dotted(path), 120)
        note = next((self.notes[path[:end]] for end in range(len(path), 0, -1)
                     if path[:end] in self.notes), "")
        if note and not message.endswith(note):
            message += note
        return f"{self.where(path)}: {key + ': ' if key else ''}{message}"


def dotted(path: KeyPath) -> str:
    out = ""
    for part in path:
        out += f"[{part}]" if isinstance(part, int) else (f".{part}" if out else str(part))
    return out


def load(path: Path | str) -> Located:
    path = Path(path)
    try:
        raw = read_bounded(path, MAX_BYTES, "plan or domain file")
    except FileRuleError as exc:
        raise PlanError([str(exc).removeprefix("plan or domain file ")]) from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = raw[:exc.start].count(b"\n") + 1
        raise PlanError([f"{path}:{line}: not UTF-8 text (byte {exc.start} is "
                         f"0x{raw[exc.start]:02x})"]) from None
    return parse(text, str(path))


class _Budget:
    """How many more values the document may expand to."""

    def __init__(self) -> None:
        self.left = MAX_VALUES


def parse(text: str, source: str) -> Located:
    if len(text) > MAX_BYTES:
        raise PlanError([f"{source}: {len(text)} characters; at most {MAX_BYTES}"])
    loader = None
    try:
        loader = yaml.SafeLoader(text)
        node = loader.get_single_node()
        located = Located(source, None, text=text)
        problems: list[str] = []
        if node is not None:
            located.data = _build(node, (), located, loader, problems, _Budget())
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark
        where = f"{source}:{mark.line + 1}:{mark.column + 1}" if mark else source
        lines = text.splitlines()
        written = lines[mark.line] if mark and mark.line < len(lines) else ""
        hint = (" (inside {...} or [...], a text holding ${...} is written in quotes:"
                ' "robot${i}")') if "${" in written else ""
        raise PlanError([f"{where}: invalid YAML: {exc.problem}{hint}"]) from None
    except yaml.reader.ReaderError as exc:
        line = text[:exc.position].count("\n") + 1
        raise PlanError([f"{source}:{line}: invalid YAML: character {exc.character!r} is not"
                         " allowed"]) from None
    except yaml.YAMLError as exc:
        raise PlanError([f"{source}: invalid YAML: {exc}"]) from None
    except RecursionError:
        raise PlanError([f"{source}: nested deeper than {MAX_DEPTH} levels"]) from None
    finally:
        if loader is not None:
            loader.dispose()
    if problems:
        raise PlanError(problems)
    return located


def _build(node: yaml.Node, path: KeyPath, out: Located, loader: yaml.SafeLoader,
           problems: list[str], budget: _Budget) -> Any:
    where = f"{out.source}:{node.start_mark.line + 1}:{node.start_mark.column + 1}"
    budget.left -= 1
    if budget.left < 0:
        raise PlanError([f"{where}: the document expands to more than {MAX_VALUES} values"
                         " (aliases of aliases?)"])
    if len(path) > MAX_DEPTH:
        raise PlanError([f"{where}: nested deeper than {MAX_DEPTH} levels"])
    out.marks[path] = (node.start_mark.line + 1, node.start_mark.column + 1)
    if isinstance(node, yaml.MappingNode | yaml.SequenceNode) and node.tag not in PLAIN_TAGS:
        problems.append(f"{where}: {dotted(path) or 'document'}: the tag {_tag(node.tag)} is"
                        " not supported on a mapping or a list (a plan holds plain values)")
        return None
    if isinstance(node, yaml.MappingNode):
        result: dict[Any, Any] = {}
        for key_node, value_node in node.value:
            if not isinstance(key_node, yaml.ScalarNode):
                problems.append(f"{out.source}:{key_node.start_mark.line + 1}:"
                                f"{key_node.start_mark.column + 1}: {dotted(path) or 'key'}:"
                                " a mapping key must be a plain value, not a list or mapping")
                continue
            key = _scalar(key_node, path, out, loader, problems)
            child = (*path, key)
            if key in result:
                first = out.marks[child][0]
                problems.append(
                    f"{out.source}:{key_node.start_mark.line + 1}:{key_node.start_mark.column + 1}:"
                    f" {dotted(child)}: duplicate key (first defined on line {first})"
                )
                continue
            out.marks[child] = (key_node.start_mark.line + 1, key_node.start_mark.column + 1)
            result[key] = _build(value_node, child, out, loader, problems, budget)
            out.marks[child] = (key_node.start_mark.line + 1, key_node.start_mark.column + 1)
        return result
    if isinstance(node, yaml.SequenceNode):
        return [_build(item, (*path, i), out, loader, problems, budget)
                for i, item in enumerate(node.value)]
    assert isinstance(node, yaml.ScalarNode)
    return _scalar(node, path, out, loader, problems)


def _scalar(node: yaml.ScalarNode, path: KeyPath, out: Located, loader: yaml.SafeLoader,
            problems: list[str]) -> Any:
    """A scalar as a JSON value (text, number, bool or null), or a problem at its place.

    A timestamp stays the text it was written as (a recording stores the plan as JSON), and a
    number outside 64 bits is refused: every consumer of a plan (pydantic, Zenoh's config,
    sleeps and timers) would fail on it later, further from the line that said it.
    """
    where = f"{out.source}:{node.start_mark.line + 1}:{node.start_mark.column + 1}"
    name = f"{dotted(path) + ': ' if path else ''}"
    try:
        value = loader.construct_object(node, deep=True)
    except Exception:  # a tagged or resolved scalar whose constructor refuses its text
        problems.append(f"{where}: {name}'{_clip(node.value)}' is not a valid {_tag(node.tag)}")
        return None
    if isinstance(value, datetime.date):
        return node.value
    if isinstance(value, bytes):
        problems.append(f"{where}: {name}binary values are not supported in a plan")
        return None
    if isinstance(value, int) and not isinstance(value, bool) and \
            not -(1 << 63) <= value < (1 << 64):
        problems.append(f"{where}: {name}the integer {_clip(node.value)} does not fit in 64"
                        " bits")
        return None
    return value


def _tag(tag: str) -> str:
    return tag.removeprefix("tag:yaml.org,2002:")


def _clip(text: str) -> str:
    return clipped(text, 40)


def parse_value(text: str) -> Any:
    """A --set value: YAML, so `3`, `[1, 2]` and `H1` all mean what they look like; bounded
    like a file."""
    try:
        return parse(text, "value").data
    except PlanError as exc:
        reason = exc.problems[0].split(": ", 1)[-1]
        raise ValueError(f"not valid YAML: {reason}") from None
