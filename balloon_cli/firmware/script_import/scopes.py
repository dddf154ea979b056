"""The names a scope of the script (the module, or a function) binds, in source order."""

from __future__ import annotations

import ast
from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import Any

from balloon_cli.firmware.script_import.consteval import Unknown, value_of

DEFS = (ast.FunctionDef, ast.AsyncFunctionDef)


@dataclass
class Binding:
    value: Any          # a value, or Unknown
    line: int
    conditional: bool   # inside an if / for / except: it may not run


@dataclass
class Scope:
    """One scope's names: `env` (name -> value or Unknown) and each name's bindings."""

    env: dict[str, Any]
    bindings: dict[str, list[Binding]] = field(default_factory=dict)

    def bind(self, name: str, value: Any, line: int, conditional: bool) -> None:
        """Bind `name`; different values where one may not run make it Unknown."""
        history = self.bindings.setdefault(name, [])
        if history and (conditional or any(b.conditional for b in history)):
            known = [b.value for b in history] + [value]
            if not all(v == known[0] and not isinstance(v, Unknown) for v in known):
                lines = ", ".join(str(b.line) for b in history) + f", {line}"
                value = Unknown(f"assigned different values (lines {lines}), some only "
                                f"under a condition", line)
        history.append(Binding(value, line, conditional))
        self.env[name] = value

    def where(self, name: str) -> int:
        return self.bindings[name][-1].line

    def rebound(self, name: str) -> bool:
        return len(self.bindings.get(name, ())) > 1


def nodes(node: ast.AST, *, into_defs: bool = True) -> Iterator[ast.AST]:
    """Every node under `node` in source order (not into nested defs unless asked)."""
    for child in ast.iter_child_nodes(node):
        yield child
        if into_defs or not isinstance(child, (*DEFS, ast.ClassDef, ast.Lambda)):
            yield from nodes(child, into_defs=into_defs)


def function_scope(fn: ast.FunctionDef | ast.AsyncFunctionDef, outer: dict[str, Any]) -> Scope:
    """A function's names: the enclosing ones, shadowed by its parameters and bindings."""
    scope = Scope(env=dict(outer))
    args = fn.args
    for arg in args.posonlyargs + args.args + args.kwonlyargs + [
            a for a in (args.vararg, args.kwarg) if a is not None]:
        scope.bind(arg.arg, Unknown(f"{arg.arg} is a parameter of {fn.name}()", fn.lineno),
                   fn.lineno, False)
    walk_scope(scope, fn.body)
    return scope


def walk_scope(scope: Scope, body: list[ast.stmt], cond: bool = False) -> None:
    """Bind the names of `body` in order, into compound statements, not into defs."""
    for stmt in body:
        line = stmt.lineno
        if isinstance(stmt, ast.Assign):
            value = value_of(stmt.value, scope.env, line)
            for target in stmt.targets:
                _assign(scope, target, value, line, cond)
        elif isinstance(stmt, ast.AnnAssign) and stmt.value is not None:
            _assign(scope, stmt.target, value_of(stmt.value, scope.env, line), line, cond)
        elif isinstance(stmt, ast.AugAssign) and isinstance(stmt.target, ast.Name):
            node = ast.BinOp(left=ast.Name(stmt.target.id, ast.Load()), op=stmt.op,
                             right=stmt.value)
            scope.bind(stmt.target.id, value_of(node, scope.env, line), line, cond)
        elif isinstance(stmt, (*DEFS, ast.ClassDef)):
            scope.bind(stmt.name, Unknown(f"{stmt.name} is a def", line), line, cond)
        elif isinstance(stmt, (ast.Import, ast.ImportFrom)):
            for alias in stmt.names:
                name = alias.asname or alias.name.split(".")[0]
                scope.bind(name, Unknown(f"{name} is an import", line), line, cond)
        elif isinstance(stmt, ast.If):
            walk_scope(scope, stmt.body, cond or not _is_main_guard(stmt.test))
            walk_scope(scope, stmt.orelse, True)
        elif isinstance(stmt, (ast.For, ast.AsyncFor)):
            for name in _target_names(stmt.target):
                scope.bind(name, Unknown(f"{name} is a loop variable", line), line, True)
            walk_scope(scope, stmt.body, True)
            walk_scope(scope, stmt.orelse, True)
        elif isinstance(stmt, ast.While):
            forever = isinstance(stmt.test, ast.Constant) and bool(stmt.test.value)
            walk_scope(scope, stmt.body, cond or not forever)
            walk_scope(scope, stmt.orelse, True)
        elif isinstance(stmt, (ast.With, ast.AsyncWith)):
            for item in stmt.items:
                if item.optional_vars is not None:
                    for name in _target_names(item.optional_vars):
                        scope.bind(name, Unknown(f"{name} is bound by a with", line), line, cond)
            walk_scope(scope, stmt.body, cond)
        elif isinstance(stmt, ast.Try):
            walk_scope(scope, stmt.body, cond)
            for handler in stmt.handlers:
                if handler.name:
                    scope.bind(handler.name, Unknown("an exception", line), line, True)
                walk_scope(scope, handler.body, True)
            walk_scope(scope, stmt.orelse, True)
            walk_scope(scope, stmt.finalbody, cond)


def _is_main_guard(test: ast.AST) -> bool:
    return (isinstance(test, ast.Compare) and isinstance(test.left, ast.Name)
            and test.left.id == "__name__" and len(test.comparators) == 1
            and isinstance(test.comparators[0], ast.Constant)
            and test.comparators[0].value == "__main__")


def _target_names(target: ast.AST) -> Iterator[str]:
    if isinstance(target, ast.Name):
        yield target.id
    elif isinstance(target, (ast.Tuple, ast.List)):
        for elt in target.elts:
            yield from _target_names(elt.value if isinstance(elt, ast.Starred) else elt)


def _assign(scope: Scope, target: ast.AST, value: Any, line: int, cond: bool) -> None:
    """Bind `target` (a name, or a tuple of names) to `value` (a value or Unknown)."""
    if isinstance(target, ast.Name):
        scope.bind(target.id, value, line, cond)
    elif isinstance(target, (ast.Tuple, ast.List)):
        elts = target.elts
        if (isinstance(value, (tuple, list)) and len(value) == len(elts)
                and not any(isinstance(e, ast.Starred) for e in elts)):
            for elt, item in zip(elts, value):
                _assign(scope, elt, item, line, cond)
        else:
            why = value if isinstance(value, Unknown) else Unknown(
                f"cannot unpack {value!r} into {len(elts)} names", line)
            for name in _target_names(target):
                scope.bind(name, why, line, cond)
    # attributes and subscripts (self.X = ..., grid[r][c] = ...) bind no name
