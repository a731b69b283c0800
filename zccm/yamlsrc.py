"""YAML that remembers where each value came from, so errors can name file, line and key."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from .errors import PlanError

KeyPath = tuple[str | int, ...]


@dataclass
class Located:
    """A parsed document plus the (line, column) of every key path in it."""

    source: str
    data: Any
    marks: dict[KeyPath, tuple[int, int]] = field(default_factory=dict)

    def where(self, path: KeyPath) -> str:
        """``file:line:col`` of the deepest part of ``path`` that is in the document."""
        for end in range(len(path), -1, -1):
            mark = self.marks.get(tuple(path[:end]))
            if mark:
                return f"{self.source}:{mark[0]}:{mark[1]}"
        return self.source

    def problem(self, path: KeyPath, message: str) -> str:
        key = dotted(path)
        return f"{self.where(path)}: {key + ': ' if key else ''}{message}"


def dotted(path: KeyPath) -> str:
    out = ""
    for part in path:
        out += f"[{part}]" if isinstance(part, int) else (f".{part}" if out else str(part))
    return out


def load(path: Path | str) -> Located:
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as exc:
        raise PlanError([f"{path}: cannot read: {exc.strerror}"]) from None
    return parse(text, str(path))


def parse(text: str, source: str) -> Located:
    loader = yaml.SafeLoader(text)
    try:
        node = loader.get_single_node()
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark
        where = f"{source}:{mark.line + 1}:{mark.column + 1}" if mark else source
        raise PlanError([f"{where}: invalid YAML: {exc.problem}"]) from None
    except yaml.YAMLError as exc:
        raise PlanError([f"{source}: invalid YAML: {exc}"]) from None
    finally:
        loader.dispose()
    located = Located(source, None)
    problems: list[str] = []
    located.data = _build(node, (), located, loader, problems) if node is not None else None
    if problems:
        raise PlanError(problems)
    return located


def _build(node: yaml.Node, path: KeyPath, out: Located, loader: yaml.SafeLoader,
           problems: list[str]) -> Any:
    out.marks[path] = (node.start_mark.line + 1, node.start_mark.column + 1)
    if isinstance(node, yaml.MappingNode):
        result: dict[Any, Any] = {}
        for key_node, value_node in node.value:
            key = loader.construct_object(key_node, deep=True)
            child = (*path, key)
            if key in result:
                first = out.marks[child][0]
                problems.append(
                    f"{out.source}:{key_node.start_mark.line + 1}:{key_node.start_mark.column + 1}:"
                    f" {dotted(child)}: duplicate key (first defined on line {first})"
                )
                continue
            out.marks[child] = (key_node.start_mark.line + 1, key_node.start_mark.column + 1)
            result[key] = _build(value_node, child, out, loader, problems)
            out.marks[child] = (key_node.start_mark.line + 1, key_node.start_mark.column + 1)
        return result
    if isinstance(node, yaml.SequenceNode):
        return [_build(item, (*path, i), out, loader, problems)
                for i, item in enumerate(node.value)]
    return loader.construct_object(node, deep=True)


def parse_value(text: str) -> Any:
    """A --set value: YAML, so `3`, `[1, 2]` and `H1` all mean what they look like."""
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise ValueError(f"not valid YAML: {exc}") from None
