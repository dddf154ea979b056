"""Checker for the MicroPython-safe subset the portable decision files are written in.

Allowed: functions (positional or keyword parameters, defaults), plain classes
(no bases, no decorators), if/for/while/return/assign/aug-assign, comprehensions,
numbers/strings/lists/tuples/dicts, ``import math`` and ``from .sibling import name``.
Refused: annotations, f-strings, walrus, match, async, decorators, try/with,
lambdas, ``global``/``nonlocal``, star-args, positional-only parameters, any other
import, names that are neither defined in the file nor in :data:`BUILTINS`, and
``math`` attributes outside :data:`MATH_NAMES`.
"""

from __future__ import annotations

import ast

#: Builtins the portable code may call (all exist in MicroPython's default build).
BUILTINS = frozenset({"abs", "min", "max", "int", "float", "range", "len", "list", "tuple",
                      "bool", "sum", "enumerate", "zip", "isinstance", "True", "False", "None",
                      })
#: ``math`` names that MicroPython's math module always has.
MATH_NAMES = frozenset({"sqrt", "floor", "ceil", "fabs", "pi", "exp", "log", "atan2", "cos",
                        "sin"})

_REFUSED = {
    ast.AnnAssign: "annotated assignment",
    ast.JoinedStr: "f-string",
    ast.NamedExpr: "walrus operator",
    ast.Match: "match statement",
    ast.AsyncFunctionDef: "async def",
    ast.Await: "await",
    ast.AsyncFor: "async for",
    ast.AsyncWith: "async with",
    ast.Try: "try statement",
    ast.With: "with statement",
    ast.Lambda: "lambda",
    ast.Global: "global",
    ast.Nonlocal: "nonlocal",
    ast.Starred: "star expression",
    ast.Yield: "generator",
    ast.YieldFrom: "generator",
    ast.Set: "set literal",
    ast.SetComp: "set comprehension",
    ast.Delete: "del",
    ast.Assert: "assert",
    ast.Raise: "raise",
}
if hasattr(ast, "TryStar"):
    _REFUSED[ast.TryStar] = "try/except*"


def check_source(text: str, filename: str = "<portable>",
                 siblings: frozenset[str] | set[str] = frozenset()) -> list[str]:
    """Every violation of the subset in `text`, as ``file:line: what`` strings.

    Args:
        text: Python source of one portable file.
        filename: used in the messages.
        siblings: module names ``from .name import ...`` may use.

    Returns:
        An empty list when the file is inside the subset.
    """
    try:
        tree = ast.parse(text, filename=filename)
    except SyntaxError as exc:
        return [f"{filename}:{exc.lineno}: syntax error: {exc.msg}"]
    problems: list[str] = []

    def bad(node: ast.AST, what: str) -> None:
        problems.append(f"{filename}:{getattr(node, 'lineno', 0)}: {what}")

    defined: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.FunctionDef, ast.ClassDef)):
            defined.add(node.name)
        elif isinstance(node, ast.Name) and isinstance(node.ctx, ast.Store):
            defined.add(node.id)
        elif isinstance(node, ast.arg):
            defined.add(node.arg)
        elif isinstance(node, ast.alias):
            defined.add(node.asname or node.name)

    for node in ast.walk(tree):
        for kind, what in _REFUSED.items():
            if isinstance(node, kind):
                bad(node, what)
        if isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name != "math" or alias.asname:
                    bad(node, f"import {alias.name} (only 'import math' is allowed)")
        elif isinstance(node, ast.ImportFrom):
            if node.level != 1 or node.module not in siblings:
                bad(node, f"from {'.' * node.level}{node.module or ''} import "
                          f"(only sibling portable modules: {', '.join(sorted(siblings))})")
        elif isinstance(node, ast.FunctionDef):
            if node.decorator_list:
                bad(node, f"decorator on {node.name}")
            if node.returns is not None:
                bad(node, f"return annotation on {node.name}")
            args = node.args
            if args.posonlyargs:
                bad(node, f"positional-only parameters in {node.name}")
            if args.vararg or args.kwarg:
                bad(node, f"*args/**kwargs in {node.name}")
            for a in args.args + args.kwonlyargs:
                if a.annotation is not None:
                    bad(a, f"annotation on parameter {a.arg}")
        elif isinstance(node, ast.ClassDef):
            if node.bases or node.keywords:
                bad(node, f"class {node.name} has a base class")
            if node.decorator_list:
                bad(node, f"decorator on class {node.name}")
        elif isinstance(node, ast.Name) and isinstance(node.ctx, ast.Load):
            if node.id not in defined and node.id not in BUILTINS:
                bad(node, f"name {node.id!r} is neither defined here nor an allowed builtin")
        elif isinstance(node, ast.Attribute):
            if isinstance(node.value, ast.Name) and node.value.id == "math" \
                    and node.attr not in MATH_NAMES:
                bad(node, f"math.{node.attr} is not in MicroPython's math")
            if node.attr.startswith("__") and node.attr != "__init__":
                bad(node, f"dunder attribute {node.attr}")
        elif isinstance(node, ast.Constant) and isinstance(node.value, (bytes, complex)):
            bad(node, "bytes/complex literal")
    return problems


def top_level_names(text: str) -> set[str]:
    """Functions, classes and assigned names at module level (they share one namespace
    once the files are inlined)."""
    names: set[str] = set()
    for node in ast.parse(text).body:
        if isinstance(node, (ast.FunctionDef, ast.ClassDef)):
            names.add(node.name)
        elif isinstance(node, ast.Assign):
            names.update(t.id for t in node.targets if isinstance(t, ast.Name))
    return names
