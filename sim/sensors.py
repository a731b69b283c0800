"""Sensor maps s = H(q): the thesis's H1-H3 and any map written as three expressions.

An expression map is parsed with Python's ``ast`` and evaluated from a whitelist of nodes and
functions, so a plan file can never run code; anything else is refused naming the token and
its position.
"""

from __future__ import annotations

import ast
from collections.abc import Callable

import numpy as np

NAMED = {
    "H1": "[x, y, theta]",
    "H2": "[sinh(y), exp(x), arctan(theta)]",
    "H3": "[x + exp(y), exp(x) - y, theta**3]",
}
FUNCTIONS: dict[str, Callable[[np.ndarray], np.ndarray]] = {
    name: getattr(np, name) for name in (
        "exp", "log", "sqrt", "abs", "sin", "cos", "tan", "arcsin", "arccos", "arctan",
        "sinh", "cosh", "tanh")
}
VARIABLES = ("x", "y", "theta")
OPERATORS = {ast.Add: np.add, ast.Sub: np.subtract, ast.Mult: np.multiply,
             ast.Div: np.divide, ast.Pow: np.power}


class SensorMapError(ValueError):
    pass


class SensorModel:
    """A parsed map; call it with poses of shape (..., 3)."""

    def __init__(self, spec: str) -> None:
        self.spec = spec
        self.expression = NAMED.get(spec.strip(), spec)
        self._terms = parse(self.expression)

    @property
    def expressions(self) -> list[str]:
        """Each coordinate's expression as written, for labels."""
        return [ast.unparse(term) for term in self._terms]

    def __call__(self, q: np.ndarray) -> np.ndarray:
        q = np.asarray(q, dtype=float)
        scope = {"x": q[..., 0], "y": q[..., 1], "theta": q[..., 2]}
        with np.errstate(all="ignore"):
            values = [np.broadcast_to(_evaluate(term, scope), q.shape[:-1]) for term in self._terms]
        return np.stack(values, axis=-1)

    def jacobian(self, q: np.ndarray, h: float = 1e-6) -> np.ndarray:
        """Central differences; for tests and reports, never for the method itself."""
        q = np.asarray(q, dtype=float)
        columns = []
        for i in range(3):
            step = np.zeros(3)
            step[i] = h
            columns.append((self(q + step) - self(q - step)) / (2 * h))
        return np.stack(columns, axis=-1)


def add_noise(s: np.ndarray, noise: float, rng: np.random.Generator,
              floor: float = 1.0) -> np.ndarray:
    """Gaussian noise of std. dev. ``noise`` x max(|s_i|, floor) per axis: 0.01 is 1 % of the
    value, and never less than 1 % of ``floor`` where a sensor reads near zero."""
    if not noise:
        return s
    return s + rng.normal(0, noise, np.shape(s)) * np.maximum(np.abs(s), floor)


def parse(text: str) -> list[ast.expr]:
    try:
        tree = ast.parse(text.strip(), mode="eval")
    except SyntaxError as exc:
        raise SensorMapError(f"sensor map {text!r}: syntax error at column {exc.offset}:"
                             f" {exc.msg}") from None
    body = tree.body
    if not isinstance(body, ast.List) or len(body.elts) != 3:
        raise SensorMapError(f"sensor map {text!r}: expected a bracketed list of three"
                             " expressions in x, y, theta, or H1, H2, H3")
    for node in ast.walk(body):
        _check(node, text)
    return body.elts


def _check(node: ast.AST, text: str) -> None:
    allowed = (ast.List, ast.Load, ast.BinOp, ast.UnaryOp, ast.USub, ast.UAdd, ast.Constant,
               ast.Name, ast.Call, *OPERATORS)
    where = f"column {getattr(node, 'col_offset', 0) + 1}"
    if not isinstance(node, allowed):
        token = ast.get_source_segment(text.strip(), node) or type(node).__name__
        raise SensorMapError(f"sensor map: '{token}' at {where} is not allowed"
                             " (use + - * / **, numbers, x, y, theta and "
                             f"{', '.join(FUNCTIONS)})")
    if isinstance(node, ast.Constant) and not isinstance(node.value, int | float):
        raise SensorMapError(f"sensor map: constant {node.value!r} at {where} is not a number")
    if isinstance(node, ast.Name) and node.id not in VARIABLES and node.id not in FUNCTIONS:
        raise SensorMapError(f"sensor map: unknown name '{node.id}' at {where}"
                             f" (variables: x, y, theta)")
    if isinstance(node, ast.Call):
        name = ast.get_source_segment(text.strip(), node.func) or "?"
        if name not in FUNCTIONS:
            raise SensorMapError(f"sensor map: '{name}' at {where} is not allowed"
                                 f" (functions: {', '.join(FUNCTIONS)})")
        if node.keywords or len(node.args) != 1:
            raise SensorMapError(f"sensor map: {name}() at {where} takes one argument")


def _evaluate(node: ast.expr, scope: dict[str, np.ndarray]) -> np.ndarray:
    match node:
        case ast.Constant(value=int() | float() as value):
            return np.asarray(float(value))
        case ast.Name(id=name):
            return scope[name]
        case ast.UnaryOp(op=ast.USub(), operand=operand):
            return -_evaluate(operand, scope)
        case ast.UnaryOp(operand=operand):
            return _evaluate(operand, scope)
        case ast.BinOp(left=left, op=op, right=right):
            return OPERATORS[type(op)](_evaluate(left, scope), _evaluate(right, scope))
        case ast.Call(func=ast.Name(id=name), args=[argument]):
            return FUNCTIONS[name](_evaluate(argument, scope))
    raise SensorMapError(f"cannot evaluate {ast.dump(node)}")
