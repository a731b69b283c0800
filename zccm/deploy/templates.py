"""Plan variables and repetition: a plan says N once (``vars: {robots: 5}``, set with
``--var robots=10``) and repeats instances and connections over a range (``repeat: {i:
robots}``, ``${i}`` in names and values), expanded before the plan is checked.

Every expanded value keeps the line of the template it came from, and a problem in it names
the value of each repeat variable (``... (where i = 3)``), so a mistake in robot 3 of 20 is
found in the one line that wrote all twenty.

``${EXPR}`` holds a variable, an item of a list variable (``${starts[i]}``) or arithmetic
on them (``${i + 1}``, ``${-0.3 * i}``, ``+ - * /``, and ``// %`` on whole numbers); a
string that is one ``${EXPR}`` becomes its value, one with text around it the text with the
value in it. ``repeat: {i: N}`` gives i = 0 .. N-1, ``{i: [A, B]}``
i = A .. B-1 (as Python's range), several names their every combination.
"""

from __future__ import annotations

import ast
import itertools
import operator
import re
from collections.abc import Callable
from typing import Any

from zccm.deploy.yamlsrc import KeyPath, Located, parse_value
from zccm.errors import PlanError

REFERENCE = re.compile(r"\$\{([^{}]*)\}")
NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")
MAX_COPIES = 10_000  # instances or connections one repeat may make
MAX_EXPRESSION = 200  # characters in one ${...}
LIMIT = 2**63  # what an expression's value stays under, so no arithmetic runs away
OPERATORS: dict[type, Callable[[Any, Any], Any]] = {
    ast.Add: operator.add, ast.Sub: operator.sub, ast.Mult: operator.mul,
    ast.Div: operator.truediv, ast.FloorDiv: operator.floordiv, ast.Mod: operator.mod}
WHOLE_ONLY = (ast.FloorDiv, ast.Mod)


class TemplateError(ValueError):
    pass


def evaluate(text: str, scope: dict[str, Any]) -> Any:
    """An expression of ``${...}``: a variable, a number, or integer arithmetic on them."""
    if len(text) > MAX_EXPRESSION:
        raise TemplateError(f"'${{{text[:40]}...}}': longer than {MAX_EXPRESSION} characters")
    try:
        tree = ast.parse(text.strip(), mode="eval")
    except (SyntaxError, ValueError, RecursionError, MemoryError):
        raise TemplateError(f"'${{{text}}}' is not an expression") from None

    def value(node: ast.AST) -> Any:
        if isinstance(node, ast.Constant) and isinstance(node.value, int | float) \
                and not isinstance(node.value, bool):
            return node.value
        if isinstance(node, ast.Name):
            if node.id not in scope:
                known = ", ".join(sorted(scope)) or "none"
                raise TemplateError(f"'${{{text}}}': no variable '{node.id}' (have: {known})")
            return scope[node.id]
        if isinstance(node, ast.UnaryOp) and isinstance(node.op, ast.USub):
            operand = value(node.operand)
            if isinstance(operand, bool) or not isinstance(operand, int | float):
                raise TemplateError(f"'${{{text}}}': - of {operand!r}")
            return -operand
        if isinstance(node, ast.Subscript):  # one item of a list variable: ${starts[i]}
            items, index = value(node.value), value(node.slice)
            if not isinstance(items, list) or not isinstance(index, int) \
                    or not -len(items) <= index < len(items):
                raise TemplateError(f"'${{{text}}}': no item {index!r} in"
                                    f" {str(items)[:40]}")
            return items[index]
        if isinstance(node, ast.BinOp) and type(node.op) in OPERATORS:
            left, right = value(node.left), value(node.right)
            kinds = int if isinstance(node.op, WHOLE_ONLY) else int | float
            if not all(isinstance(v, kinds) and not isinstance(v, bool) for v in (left, right)):
                what = "whole numbers" if kinds is int else "numbers"
                raise TemplateError(f"'${{{text}}}': {type(node.op).__name__} is on {what}"
                                    " only")
            if isinstance(node.op, ast.Div | ast.FloorDiv | ast.Mod) and right == 0:
                raise TemplateError(f"'${{{text}}}': division by zero")
            result = OPERATORS[type(node.op)](left, right)
            if abs(result) >= LIMIT:
                raise TemplateError(f"'${{{text}}}': {result:.3g} is beyond 2**63")
            return result
        raise TemplateError(f"'${{{text}}}': only variables, numbers, items of a list"
                            " ([i]) and + - * // % are allowed")

    try:
        return value(tree.body)
    except RecursionError:
        raise TemplateError(f"'${{{text[:40]}}}': nested too deep") from None


def substitute(value: Any, scope: dict[str, Any]) -> Any:
    """``value`` with every ``${...}`` in its strings (keys too) replaced."""
    if isinstance(value, str):
        whole = REFERENCE.fullmatch(value)
        if whole:
            return evaluate(whole.group(1), scope)
        return REFERENCE.sub(lambda m: str(evaluate(m.group(1), scope)), value)
    if isinstance(value, dict):
        return {substitute(k, scope): substitute(v, scope) for k, v in value.items()}
    if isinstance(value, list):
        return [substitute(item, scope) for item in value]
    return value


def variables(located: Located, given: list[str]) -> dict[str, Any]:
    """The plan's ``vars`` with ``--var NAME=VALUE`` applied: each given must be declared."""
    data = located.data if isinstance(located.data, dict) else {}
    declared = data.get("vars", {})
    if not isinstance(declared, dict):
        raise PlanError([located.problem(("vars",), "a mapping of NAME: VALUE")])
    problems = []
    scope: dict[str, Any] = {}
    for name, value in declared.items():
        if not isinstance(name, str) or not NAME.fullmatch(name):
            problems.append(located.problem(("vars", name), "a variable's name is letters,"
                                            " digits and _, not starting with a digit"))
        elif isinstance(value, bool) or not isinstance(value, int | float | str | list):
            problems.append(located.problem(("vars", name), "a variable is a number, a text"
                                            " or a list"))
        else:
            scope[name] = value
    for item in given:
        name, eq, text = item.partition("=")
        if not eq or not name:
            problems.append(f"--var {item}: expected NAME=VALUE")
        elif name not in declared:
            known = ", ".join(declared) or "none"
            problems.append(f"--var {item}: the plan declares no variable '{name}' under vars"
                            f" (have: {known})")
        else:
            try:
                scope[name] = parse_value(text)
            except ValueError as exc:
                problems.append(f"--var {item}: {exc}")
    if problems:
        raise PlanError(problems)
    return scope


def expand(located: Located, given: list[str] | None = None) -> dict[str, Any]:
    """Expand the plan's repeats and ``${...}`` in place (its data and the marks of every
    expanded path); the variables it used. PlanError names each template's line."""
    data = located.data
    if not isinstance(data, dict):
        return {}
    scope = variables(located, given or [])
    problems: list[str] = []
    marks = dict(located.marks)
    notes: dict[KeyPath, str] = {}

    def copy_marks(old: KeyPath, new: KeyPath, note: str) -> None:
        for path, mark in located.marks.items():
            if path[:len(old)] == old:
                marks[new + path[len(old):]] = mark
        if note:
            notes[new] = note

    instances = data.get("instances")
    if isinstance(instances, dict):
        expanded: dict[Any, Any] = {}
        for name, entry in instances.items():
            for here, note in _copies(located, ("instances", name), entry, scope, problems):
                try:
                    new_name = substitute(name, here)
                    new_entry = substitute(_without_repeat(entry), here)
                except TemplateError as exc:
                    problems.append(located.problem(("instances", name), f"{exc}{note}"))
                    continue
                if new_name in expanded:
                    problems.append(located.problem(("instances", name), f"makes instance"
                                                    f" '{new_name}' a second time{note}"))
                    continue
                expanded[new_name] = new_entry
                copy_marks(("instances", name), ("instances", new_name), note)
        data["instances"] = expanded
    connections = data.get("connections")
    if isinstance(connections, list):
        made: list[Any] = []
        for index, entry in enumerate(connections):
            for here, note in _copies(located, ("connections", index), entry, scope, problems):
                try:
                    made.append(substitute(_without_repeat(entry), here))
                except TemplateError as exc:
                    problems.append(located.problem(("connections", index), f"{exc}{note}"))
                    continue
                copy_marks(("connections", index), ("connections", len(made) - 1), note)
        data["connections"] = made
    for key in [k for k in data if k not in ("instances", "connections", "vars")]:
        try:
            data[key] = substitute(data[key], scope)
        except TemplateError as exc:
            problems.append(located.problem((key,), str(exc)))
    data.pop("vars", None)
    if problems:
        raise PlanError(problems)
    located.marks = marks
    located.notes = notes
    return scope


def _without_repeat(entry: Any) -> Any:
    return {k: v for k, v in entry.items() if k != "repeat"} if isinstance(entry, dict) \
        else entry


def _copies(located: Located, path: KeyPath, entry: Any, scope: dict[str, Any],
            problems: list[str]) -> list[tuple[dict[str, Any], str]]:
    """(scope, note) for each copy an entry makes: itself once without a ``repeat``."""
    repeat = entry.get("repeat") if isinstance(entry, dict) else None
    if repeat is None:
        return [(scope, "")]
    where = (*path, "repeat")
    if not isinstance(repeat, dict) or not repeat:
        problems.append(located.problem(where, "expected a mapping of NAME: COUNT or"
                                        " NAME: [FROM, TO]"))
        return []
    ranges: list[tuple[str, range]] = []
    for name, spec in repeat.items():
        if not isinstance(name, str) or not NAME.fullmatch(name):
            problems.append(located.problem((*where, str(name)), "a repeat variable's name is"
                                            " letters, digits and _"))
            return []
        try:
            bounds = [_bound(item, scope) for item in (spec if isinstance(spec, list)
                                                       else [0, spec])]
        except TemplateError as exc:
            problems.append(located.problem((*where, name), str(exc)))
            return []
        if len(bounds) != 2:
            problems.append(located.problem((*where, name), "a range is COUNT or [FROM, TO]"))
            return []
        ranges.append((name, range(*bounds)))
    count = 1
    for _, values in ranges:
        count *= len(values)
    if count > MAX_COPIES:
        problems.append(located.problem(where, f"makes {count} copies; at most {MAX_COPIES}"))
        return []
    names = [name for name, _ in ranges]
    return [({**scope, **dict(zip(names, values, strict=True))},
             " (where " + ", ".join(f"{n} = {v}" for n, v in zip(names, values,
                                                                   strict=True)) + ")")
            for values in itertools.product(*(r for _, r in ranges))]


def _bound(item: Any, scope: dict[str, Any]) -> int:
    if isinstance(item, str):
        whole = REFERENCE.fullmatch(item)
        item = evaluate(whole.group(1) if whole else item, scope)
    if isinstance(item, bool) or not isinstance(item, int):
        raise TemplateError(f"a repeat's bound is a whole number or an expression of"
                            f" variables, got {item!r}")
    return item
