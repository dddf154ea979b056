"""The safe constant evaluator: the value of a literal expression, computed without running
any of the script's code."""

from __future__ import annotations

import ast
import math
import operator
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any


class NotLiteral(Exception):
    """An expression :func:`const_eval` cannot reduce without running code (the message
    says why); the importer lists it as ``unresolved``."""


@dataclass(frozen=True)
class Unknown:
    """A name whose value the importer cannot know: why, and the line it was set on."""

    reason: str
    line: int


@dataclass(frozen=True)
class Symbol:
    """A module attribute such as ``sensor.HQVGA``: known by name, not by value."""

    module: str
    attr: str

    def __str__(self) -> str:
        return f"{self.module}.{self.attr}"


_BINOPS: dict[type, Callable[[Any, Any], Any]] = {
    ast.Add: operator.add, ast.Sub: operator.sub, ast.Mult: operator.mul,
    ast.Div: operator.truediv, ast.FloorDiv: operator.floordiv, ast.Mod: operator.mod,
    ast.Pow: operator.pow,
}
_MAX_TEXT = 60


def source_text(node: ast.AST) -> str:
    """`node` as source, cut to 60 characters (for messages)."""
    text = ast.unparse(node)
    return text if len(text) <= _MAX_TEXT else text[:_MAX_TEXT - 3] + "..."


def show(value: Any) -> str:
    """`value` for a message: a Symbol by name, anything else by repr."""
    return str(value) if isinstance(value, Symbol) else repr(value)


def is_number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def const_eval(node: ast.AST, env: dict[str, Any]) -> Any:
    """The value of a constant expression: numbers, strings, booleans, None, tuples and
    lists, ``+ - * / // % **`` and unary minus on numbers, ``+`` on strings, names bound in
    `env` and module attributes (as :class:`Symbol`). Never calls anything.

    Raises:
        NotLiteral: for anything else, with the reason.
    """
    if isinstance(node, ast.Constant):
        if node.value is None or isinstance(node.value, (bool, int, float, str)):
            return node.value
        raise NotLiteral(f"not a number or string: {source_text(node)}")
    if isinstance(node, ast.Name):
        if node.id not in env:
            raise NotLiteral(f"{node.id} is not assigned a value before")
        value = env[node.id]
        if isinstance(value, Unknown):
            raise NotLiteral(f"it depends on {node.id} (line {value.line}: {value.reason})")
        return value
    if isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.UAdd)):
        value = const_eval(node.operand, env)
        if not is_number(value):
            raise NotLiteral(f"not arithmetic on numbers: {source_text(node)}")
        return -value if isinstance(node.op, ast.USub) else +value
    if isinstance(node, ast.BinOp) and type(node.op) in _BINOPS:
        return _binop(node, const_eval(node.left, env), const_eval(node.right, env))
    if isinstance(node, (ast.Tuple, ast.List)):
        items = []
        for elt in node.elts:   # in order: an earlier element's reason comes first
            if isinstance(elt, ast.Starred):
                raise NotLiteral(f"not a literal: {source_text(node)}")
            items.append(const_eval(elt, env))
        return tuple(items) if isinstance(node, ast.Tuple) else items
    if isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name):
        return Symbol(node.value.id, node.attr)
    if isinstance(node, ast.Call):
        raise NotLiteral(f"not a literal: a call, {source_text(node)}")
    raise NotLiteral(f"not a literal: {source_text(node)}")


def _binop(node: ast.BinOp, left: Any, right: Any) -> Any:
    strings = isinstance(node.op, ast.Add) and isinstance(left, str) and isinstance(right, str)
    if not strings and not (is_number(left) and is_number(right)):
        raise NotLiteral(f"not arithmetic on numbers: {source_text(node)}")
    if isinstance(node.op, ast.Pow) and (abs(right) > 1024 or abs(left) > 2 ** 64):
        raise NotLiteral(f"too large a power: {source_text(node)}")
    try:
        value = _BINOPS[type(node.op)](left, right)
    except (ArithmeticError, ValueError) as exc:
        raise NotLiteral(f"{source_text(node)}: {exc}") from None
    if isinstance(value, complex) or (isinstance(value, float) and not math.isfinite(value)):
        raise NotLiteral(f"not a finite real number: {source_text(node)}")
    return value


def value_of(node: ast.AST, env: dict[str, Any], line: int) -> Any:
    """:func:`const_eval`, with what it cannot reduce as an :class:`Unknown` at `line`."""
    try:
        return const_eval(node, env)
    except NotLiteral as exc:
        return Unknown(str(exc), line)
