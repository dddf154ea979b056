"""The script being read: its tree, its scopes, the detection code, and what was found."""

from __future__ import annotations

import ast
from collections.abc import Iterator
from typing import Any

from balloon_cli.firmware.script_import.consteval import Unknown, is_number, show, value_of
from balloon_cli.firmware.script_import.scopes import (
    DEFS,
    Scope,
    function_scope,
    nodes,
    walk_scope,
)

#: The detection function of the seed's script.
DETECTION_FUNCTION = "run_detection"

_INT_KEYS = {"detector.grid_rows", "detector.grid_cols", "detector.close", "detector.open",
             "detector.pixels_threshold", "detector.area_threshold", "detector.margin"}
_BOOL_KEYS = {"detector.merge", "detector.lock_boost", "camera.fov_wide"}


def is_method_call(node: ast.AST, *names: str) -> bool:
    """Whether `node` is a call ``x.name(...)`` of one of `names`."""
    return (isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute)
            and node.func.attr in names)


class Reader:
    """One script being read: its tree and scopes, and what has been found so far.

    `found` and `unresolved` become the ImportResult's; `values` (profile key -> value)
    the profile's; `tried` holds the keys the script sets to values that were not imported.
    """

    def __init__(self, tree: ast.Module, origin: str) -> None:
        self.tree = tree
        self.origin = origin
        self.found: dict[str, tuple[Any, str]] = {}
        self.values: dict[str, Any] = {}
        self.unresolved: list[tuple[str, int, str]] = []
        self.notes: list[str] = []
        self.tried: set[str] = set()
        self.module = Scope(env={})
        walk_scope(self.module, tree.body)
        #: every def, outermost first; module-level ones by name
        self.defs = [n for n in nodes(tree) if isinstance(n, DEFS)]
        self.top = {n.name: n for n in nodes(tree, into_defs=False) if isinstance(n, DEFS)}
        self.owner: dict[int, ast.AST] = {}   # id(node) -> the innermost def holding it
        for fn in self.defs:
            for n in nodes(fn, into_defs=False):
                self.owner[id(n)] = fn
        self.scopes: dict[int, Scope] = {}
        self.detection = self._detection_function()
        self.local = self.scope_of(self.detection)
        self.region = self._region()

    # -- the script ------------------------------------------------------------------------
    def _detection_function(self) -> ast.AST | None:
        """run_detection() (a module-level one first), else the innermost def calling
        find_blobs (a walk lists a nested def after its parent)."""
        named = [fn for fn in self.defs if fn.name == DETECTION_FUNCTION]
        if named:
            return self.top.get(DETECTION_FUNCTION, named[0])
        holders = [fn for fn in self.defs
                   if any(is_method_call(n, "find_blobs") for n in nodes(fn))]
        return holders[-1] if holders else None

    def owner_of(self, node: ast.AST) -> ast.AST | None:
        return self.owner.get(id(node))

    def scope_of(self, fn: ast.AST | None) -> Scope:
        """The names `fn` sees (None: the module's)."""
        if fn is None:
            return self.module
        if id(fn) not in self.scopes:
            outer = self.scope_of(self.owner_of(fn))
            self.scopes[id(fn)] = function_scope(fn, outer.env)  # type: ignore[arg-type]
        return self.scopes[id(fn)]

    def callee(self, call: ast.Call) -> ast.AST | None:
        """The def a call by name runs: one nested in the caller's def, else a module one."""
        if not isinstance(call.func, ast.Name):
            return None
        fn = self.owner_of(call)
        while fn is not None:
            for n in nodes(fn, into_defs=False):
                if isinstance(n, DEFS) and n.name == call.func.id:
                    return n
            fn = self.owner_of(fn)
        return self.top.get(call.func.id)

    def _region(self) -> list[ast.AST]:
        """The detection code: the detection function and the functions it calls by name
        (the whole module when there is no detection function)."""
        if self.detection is None:
            return [self.tree]
        region: list[ast.AST] = [self.detection]
        todo = [self.detection]
        while todo:
            for n in nodes(todo.pop()):
                if isinstance(n, ast.Call):
                    fn = self.callee(n)
                    if fn is not None and all(fn is not r for r in region):
                        region.append(fn)
                        todo.append(fn)
        return region

    def region_nodes(self) -> Iterator[tuple[ast.AST, Scope]]:
        """Every node of the detection code, with the scope its names resolve in."""
        seen: set[int] = set()
        for root in self.region:
            for n in nodes(root):
                if id(n) in seen:
                    continue
                seen.add(id(n))
                yield n, self.scope_of(self.owner_of(n))

    def lookup(self, names: tuple[str, ...]) -> tuple[str, Any, int] | None:
        """(name, value or Unknown, line) of the first of `names` the detection code sees."""
        for scope in (self.local, self.module):
            for name in names:
                if name in scope.bindings:
                    return name, scope.env[name], scope.where(name)
        return None

    # -- recording -------------------------------------------------------------------------
    def put(self, key: str, value: Any, line: int, note: str = "") -> None:
        """Record `key` as found (a profile key, or a script name such as R_GAIN)."""
        self.found[key] = (value, f"line {line}" + (f" ({note})" if note else ""))

    def set(self, key: str, value: Any, line: int, note: str = "") -> None:
        """Record the profile key `key` as found and take it into the profile."""
        self.values[key] = value
        self.put(key, value, line, note)

    def drop(self, name: str, line: int, reason: str, key: str | None = None) -> None:
        """Record `name` as unresolved (and `key`, if given, as tried: not missing)."""
        self.unresolved.append((name, line, reason))
        if key is not None:
            self.tried.add(key)

    def settle(self, key: str, label: str, hits: list[tuple[Any, int]],
               notes: dict[int, str] | None = None) -> None:
        """Set `key` to the one value of its sightings (value or None, line), with the
        note of its line; unresolved when they differ."""
        hits = [h for h in hits if h[0] is not None]
        if not hits:
            return
        if any(h[0] != hits[0][0] for h in hits):
            self.drop(label, hits[0][1], "different values at lines " + ", ".join(
                f"{h[1]} ({show(h[0])})" for h in hits), key)
            return
        value, line = hits[0]
        self.set(key, value, line, (notes or {}).get(line, ""))

    def typed(self, key: str, name: str, value: Any, line: int) -> Any:
        """`value` as the key's type, or None (and an unresolved entry)."""
        if isinstance(value, Unknown):
            self.drop(name, value.line, value.reason, key)
            return None
        if key in _BOOL_KEYS:
            if isinstance(value, bool) or value in (0, 1):
                return bool(value)
            self.drop(name, line, f"{show(value)} is not true or false", key)
            return None
        if key in _INT_KEYS:
            if isinstance(value, int) and not isinstance(value, bool):
                return value
            self.drop(name, line, f"{show(value)} is not an integer", key)
            return None
        if is_number(value):
            return float(value)
        self.drop(name, line, f"{show(value)} is not a number", key)
        return None

    def value_at(self, key: str, name: str, node: ast.AST, scope: Scope, line: int) -> Any:
        """The value of `node` in `scope`, as the key's type (see :meth:`typed`)."""
        return self.typed(key, name, value_of(node, scope.env, line), line)
