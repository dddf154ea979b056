"""`balloon profile import`: a legacy profile from the seed's OpenMV script, read and never run.

Teams that run the original tracker keep their tuned constants inside its ``detection.py``.
:func:`import_script` parses such a script with :mod:`ast` (literals only: no ``eval``, no
import, nothing of the script runs) and builds a profile with ``legacy = true`` with which
``balloon eval`` reproduces the script frame for frame:

* module-level constants (``SENSITIVITY = 2.7``, ``CONFIDENCE_THRESHOLD = 0.35 * (1.0 /
  SENSITIVITY)``, ``DECAY``, ``DT``, ``Q``, ``R``, ``VEL_ALPHA``, ``VEL_DECAY``,
  ``POS_SMOOTH_ALPHA``, ``MAX_COV_TRACE``, ``R_GAIN``...), evaluated by a small constant
  evaluator (numbers, strings, ``+ - * / // % **``, unary minus, tuples and lists, and names
  assigned earlier to such values);
* inside the detection function (``run_detection()``): ``GAUSSIAN_INFO`` (the string
  ``"[mu_a, mu_b] , [[p00, p01], [p10, p11]]"``, each part read with
  :func:`ast.literal_eval`) and ``N_ROWS, N_COLS = 12, 18``;
* call arguments and comparisons of the detection code: ``mask.close(2)``, ``mask.open(2)``,
  ``mask.find_blobs(..., pixels_threshold=50, area_threshold=50, merge=True)``,
  ``0.5 <= blob.w() / blob.h() <= 2.0``, ``blob.solidity() >= 0.4``,
  ``blob.elongation() <= 2.0``, ``if dist < 20: score *= 1.8`` and the lock boost
  ``min(c + 1.0, 1.0)``;
* the camera set-up: ``sensor.set_framesize(sensor.HQVGA)`` (through a name or a parameter
  default too) and ``sensor.ioctl(sensor.IOCTL_SET_FOV_WIDE, True)``.

Nothing is guessed: a value the evaluator cannot know (``SENSITIVITY = read_config()``, or an
expression that depends on one) is listed in :attr:`ImportResult.unresolved` and its profile
key keeps the seed's default, as does every key the script does not define
(:attr:`ImportResult.missing`).

Example:
    >>> r = import_script("detection.py")                    # doctest: +SKIP
    >>> r.found["detector.sensitivity"]                      # doctest: +SKIP
    (2.7, 'line 10')
    >>> profiles.dump(r.profile, "profiles/detection.toml")  # doctest: +SKIP
"""

from __future__ import annotations

import ast
import dataclasses
import math
import operator
import os
import re
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from balloon_cli import profile as profiles
from balloon_cli.errors import ProfileError

#: The detection function of the seed's script.
DETECTION_FUNCTION = "run_detection"

#: Profile key -> the script names that set it (the seed's first; a few spellings teams use).
NAMES: dict[str, tuple[str, ...]] = {
    "detector.grid_rows": ("N_ROWS", "GRID_ROWS", "NUM_ROWS"),
    "detector.grid_cols": ("N_COLS", "GRID_COLS", "NUM_COLS"),
    "detector.sensitivity": ("SENSITIVITY",),
    "detector.decay": ("DECAY", "CONFIDENCE_DECAY", "CONF_DECAY"),
    "tracker.dt": ("DT",),
    "tracker.q": ("Q", "Q_NOISE", "PROCESS_NOISE"),
    "tracker.r": ("R", "R_NOISE", "MEASUREMENT_NOISE"),
    "tracker.vel_alpha": ("VEL_ALPHA",),
    "tracker.vel_decay": ("VEL_DECAY",),
    "tracker.pos_smooth_alpha": ("POS_SMOOTH_ALPHA", "SMOOTH_ALPHA"),
    "tracker.max_cov_trace": ("MAX_COV_TRACE",),
}
#: The seed's ``CONFIDENCE_THRESHOLD = 0.35 * (1.0 / SENSITIVITY)`` (T itself, not the factor).
THRESHOLD_NAMES = ("CONFIDENCE_THRESHOLD", "CONF_THRESHOLD", "THRESHOLD")
GAUSSIAN_NAMES = ("GAUSSIAN_INFO",)
MEAN_NAMES = ("GAUSSIAN_MEAN", "MEAN")
PRECISION_NAMES = ("GAUSSIAN_PRECISION", "PRECISION", "INV_COV")
GAIN_NAMES = ("R_GAIN", "G_GAIN", "B_GAIN")

#: Every profile key the importer can read from a script (the seed's parameters).
KEYS = (
    "colour.mean", "colour.precision", "camera.framesize", "camera.fov_wide",
    "detector.grid_rows", "detector.grid_cols", "detector.sensitivity",
    "detector.threshold_factor", "detector.decay", "detector.close", "detector.open",
    "detector.pixels_threshold", "detector.area_threshold", "detector.merge",
    "detector.margin", "detector.aspect_min", "detector.aspect_max", "detector.solidity_min",
    "detector.elongation_max", "detector.near_radius", "detector.near_boost",
    "detector.lock_boost",
    "tracker.dt", "tracker.q", "tracker.r", "tracker.vel_alpha", "tracker.vel_decay",
    "tracker.pos_smooth_alpha", "tracker.max_cov_trace",
)
#: OpenMV's ``find_blobs`` defaults, which a call without the keyword uses.
FIND_BLOBS_DEFAULTS = {"pixels_threshold": 10, "area_threshold": 10, "merge": False,
                       "margin": 0}
#: The register values the seed's main.py template writes to 0xAD/0xAE/0xAF.
SEED_GAINS = (84, 64, 88)

_INT_KEYS = {"detector.grid_rows", "detector.grid_cols", "detector.close", "detector.open",
             "detector.pixels_threshold", "detector.area_threshold", "detector.margin"}
_BOOL_KEYS = {"detector.merge", "detector.lock_boost", "camera.fov_wide"}


class ScriptImportError(ProfileError):
    """A script cannot be imported: unreadable, not Python, or without a colour model."""


@dataclass(frozen=True)
class ImportResult:
    """What :func:`import_script` read from a script.

    Attributes:
        profile: the profile (``legacy = true``), with the values found and the seed's
            defaults for the rest.
        found: profile key (or script name, for values that are not importable, such as
            ``R_GAIN``) -> (value, where), where is ``"line N"`` with a note in brackets
            when the value is derived or is OpenMV's default for an omitted keyword.
        missing: profile keys the script does not define: they keep the seed's default.
        unresolved: (name, line, reason) of every value that was found but cannot be
            imported: not a literal, depends on one, invalid, or not expressible in a
            profile. Their keys keep the seed's default; nothing is guessed.
        notes: differences between the script and what ``legacy = true`` reproduces that
            no profile key can express (e.g. white-balance gains other than main.py's).
        script: the script's path, or ``<string>``.
    """

    profile: profiles.Profile
    found: dict[str, tuple[Any, str]] = field(default_factory=dict)
    missing: list[str] = field(default_factory=list)
    unresolved: list[tuple[str, int, str]] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    script: str = "<string>"

    def to_dict(self) -> dict[str, Any]:
        """Plain data (what ``balloon profile import --json`` prints)."""
        return {
            "script": self.script,
            "name": self.profile.name,
            "legacy": bool(self.profile.profile.legacy),
            "found": {k: {"value": _plain(v), "where": w} for k, (v, w) in self.found.items()},
            "missing": list(self.missing),
            "unresolved": [{"name": n, "line": line, "reason": r}
                           for n, line, r in self.unresolved],
            "notes": list(self.notes),
        }


def _plain(value: Any) -> Any:
    if isinstance(value, (tuple, list)):
        return [_plain(v) for v in value]
    return value


# --------------------------------------------------------------------------- the evaluator

class NotLiteral(Exception):
    """An expression :func:`const_eval` cannot reduce without running code (the message
    says why). Internal: :func:`import_script` turns it into an ``unresolved`` entry."""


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


def _text(node: ast.AST) -> str:
    text = ast.unparse(node)
    return text if len(text) <= _MAX_TEXT else text[:_MAX_TEXT - 3] + "..."


def _is_number(v: Any) -> bool:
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
        raise NotLiteral(f"not a number or string: {_text(node)}")
    if isinstance(node, ast.Name):
        if node.id not in env:
            raise NotLiteral(f"{node.id} is not assigned a value before")
        value = env[node.id]
        if isinstance(value, Unknown):
            raise NotLiteral(f"it depends on {node.id} (line {value.line}: {value.reason})")
        return value
    if isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.UAdd)):
        value = const_eval(node.operand, env)
        if not _is_number(value):
            raise NotLiteral(f"not arithmetic on numbers: {_text(node)}")
        return -value if isinstance(node.op, ast.USub) else +value
    if isinstance(node, ast.BinOp) and type(node.op) in _BINOPS:
        left, right = const_eval(node.left, env), const_eval(node.right, env)
        strings = isinstance(node.op, ast.Add) and isinstance(left, str) and isinstance(right, str)
        if not strings and not (_is_number(left) and _is_number(right)):
            raise NotLiteral(f"not arithmetic on numbers: {_text(node)}")
        if isinstance(node.op, ast.Pow) and (abs(right) > 1024 or abs(left) > 2 ** 64):
            raise NotLiteral(f"too large a power: {_text(node)}")
        try:
            value = _BINOPS[type(node.op)](left, right)
        except (ArithmeticError, ValueError) as exc:
            raise NotLiteral(f"{_text(node)}: {exc}") from None
        if isinstance(value, complex) or (isinstance(value, float) and not math.isfinite(value)):
            raise NotLiteral(f"not a finite real number: {_text(node)}")
        return value
    if isinstance(node, (ast.Tuple, ast.List)):
        items = []
        for elt in node.elts:
            if isinstance(elt, ast.Starred):
                raise NotLiteral(f"not a literal: {_text(node)}")
            items.append(const_eval(elt, env))
        return tuple(items) if isinstance(node, ast.Tuple) else items
    if isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name):
        return Symbol(node.value.id, node.attr)
    if isinstance(node, ast.Call):
        raise NotLiteral(f"not a literal: a call, {_text(node)}")
    raise NotLiteral(f"not a literal: {_text(node)}")


# --------------------------------------------------------------------------- scopes

@dataclass
class _Binding:
    value: Any          # a value, or Unknown
    line: int
    conditional: bool   # inside an if / for / except: it may not run


@dataclass
class _Scope:
    """The names one scope (the module, or a function) binds, evaluated in source order."""

    env: dict[str, Any]
    bindings: dict[str, list[_Binding]] = field(default_factory=dict)

    def bind(self, name: str, value: Any, line: int, conditional: bool) -> None:
        history = self.bindings.setdefault(name, [])
        if conditional or any(b.conditional for b in history):
            known = [b.value for b in history] + [value]
            if history and not all(v == known[0] and not isinstance(v, Unknown)
                                   for v in known):
                lines = ", ".join(str(b.line) for b in history + [_Binding(value, line, True)])
                value = Unknown(f"assigned different values (lines {lines}), some only "
                                f"under a condition", line)
        history.append(_Binding(value, line, conditional))
        self.env[name] = value

    def where(self, name: str) -> int:
        return self.bindings[name][-1].line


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


def _assign(scope: _Scope, target: ast.AST, value: Any, line: int, cond: bool) -> None:
    """Bind `target` (a name, or a tuple of names) to `value` (a value or Unknown)."""
    if isinstance(target, ast.Name):
        scope.bind(target.id, value, line, cond)
    elif isinstance(target, (ast.Tuple, ast.List)):
        elts = target.elts
        if (not isinstance(value, Unknown) and isinstance(value, (tuple, list))
                and len(value) == len(elts) and not any(isinstance(e, ast.Starred) for e in elts)):
            for elt, item in zip(elts, value):
                _assign(scope, elt, item, line, cond)
        else:
            why = value if isinstance(value, Unknown) else Unknown(
                f"cannot unpack {value!r} into {len(elts)} names", line)
            for name in _target_names(target):
                scope.bind(name, why, line, cond)
    # attributes and subscripts (self.X = ..., grid[r][c] = ...) bind no name


def _value_of(node: ast.AST, env: dict[str, Any], line: int) -> Any:
    try:
        return const_eval(node, env)
    except NotLiteral as exc:
        return Unknown(str(exc), line)


def _walk_scope(scope: _Scope, body: list[ast.stmt], cond: bool = False) -> None:
    """Bind the names of `body` in order, into compound statements, not into defs."""
    for stmt in body:
        line = stmt.lineno
        if isinstance(stmt, ast.Assign):
            value = _value_of(stmt.value, scope.env, line)
            for target in stmt.targets:
                _assign(scope, target, value, line, cond)
        elif isinstance(stmt, ast.AnnAssign) and stmt.value is not None:
            _assign(scope, stmt.target, _value_of(stmt.value, scope.env, line), line, cond)
        elif isinstance(stmt, ast.AugAssign) and isinstance(stmt.target, ast.Name):
            node = ast.BinOp(left=ast.Name(stmt.target.id, ast.Load()), op=stmt.op,
                             right=stmt.value)
            scope.bind(stmt.target.id, _value_of(node, scope.env, line), line, cond)
        elif isinstance(stmt, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            scope.bind(stmt.name, Unknown(f"{stmt.name} is a def", line), line, cond)
        elif isinstance(stmt, (ast.Import, ast.ImportFrom)):
            for alias in stmt.names:
                name = alias.asname or alias.name.split(".")[0]
                scope.bind(name, Unknown(f"{name} is an import", line), line, cond)
        elif isinstance(stmt, ast.If):
            guard = _is_main_guard(stmt.test)
            _walk_scope(scope, stmt.body, cond or not guard)
            _walk_scope(scope, stmt.orelse, True)
        elif isinstance(stmt, (ast.For, ast.AsyncFor)):
            for name in _target_names(stmt.target):
                scope.bind(name, Unknown(f"{name} is a loop variable", line), line, True)
            _walk_scope(scope, stmt.body, True)
            _walk_scope(scope, stmt.orelse, True)
        elif isinstance(stmt, ast.While):
            forever = isinstance(stmt.test, ast.Constant) and bool(stmt.test.value)
            _walk_scope(scope, stmt.body, cond or not forever)
            _walk_scope(scope, stmt.orelse, True)
        elif isinstance(stmt, (ast.With, ast.AsyncWith)):
            for item in stmt.items:
                if item.optional_vars is not None:
                    for name in _target_names(item.optional_vars):
                        scope.bind(name, Unknown(f"{name} is bound by a with", line), line, cond)
            _walk_scope(scope, stmt.body, cond)
        elif isinstance(stmt, ast.Try):
            _walk_scope(scope, stmt.body, cond)
            for handler in stmt.handlers:
                if handler.name:
                    scope.bind(handler.name, Unknown("an exception", line), line, True)
                _walk_scope(scope, handler.body, True)
            _walk_scope(scope, stmt.orelse, True)
            _walk_scope(scope, stmt.finalbody, cond)


def _function_scope(fn: ast.FunctionDef, outer: dict[str, Any]) -> _Scope:
    """A function's names: the module's, shadowed by its parameters and its own bindings."""
    scope = _Scope(env=dict(outer))
    args = fn.args
    for arg in args.posonlyargs + args.args + args.kwonlyargs + [
            a for a in (args.vararg, args.kwarg) if a is not None]:
        scope.bind(arg.arg, Unknown(f"{arg.arg} is a parameter of {fn.name}()", fn.lineno),
                   fn.lineno, False)
    _walk_scope(scope, fn.body)
    return scope


def _nodes(node: ast.AST, *, into_defs: bool = True) -> Iterator[ast.AST]:
    """Every node under `node` in source order (not into nested defs unless asked)."""
    for child in ast.iter_child_nodes(node):
        yield child
        if into_defs or not isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef,
                                               ast.ClassDef, ast.Lambda)):
            yield from _nodes(child, into_defs=into_defs)


def _calls(node: ast.AST, attr: str) -> Iterator[ast.Call]:
    for n in _nodes(node):
        if isinstance(n, ast.Call) and isinstance(n.func, ast.Attribute) and n.func.attr == attr:
            yield n


# --------------------------------------------------------------------------- the importer

class _Reader:
    """One script being read: its tree, scopes and what has been found so far."""

    def __init__(self, tree: ast.Module, origin: str) -> None:
        self.tree = tree
        self.origin = origin
        self.found: dict[str, tuple[Any, str]] = {}
        self.unresolved: list[tuple[str, int, str]] = []
        self.notes: list[str] = []
        self.tried: set[str] = set()   # keys the script sets, to values that were not imported
        self.module = _Scope(env={})
        _walk_scope(self.module, tree.body)
        #: every def, outermost first; module-level ones by name
        self.defs = [n for n in _nodes(tree) if isinstance(n, (ast.FunctionDef,
                                                              ast.AsyncFunctionDef))]
        self.top = {n.name: n for n in _nodes(tree, into_defs=False)
                    if isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef))}
        self.owner: dict[int, ast.AST] = {}   # id(node) -> the innermost def holding it
        for fn in self.defs:
            for n in _nodes(fn, into_defs=False):
                self.owner[id(n)] = fn
        self.detection = self._detection_function()
        self.scopes: dict[int, _Scope] = {}
        self.local = (self.scope_of(self.detection) if self.detection is not None
                      else self.module)
        self.region = self._region()

    # -- scopes ----------------------------------------------------------------------------
    def _detection_function(self) -> ast.AST | None:
        named = [fn for fn in self.defs if fn.name == DETECTION_FUNCTION]
        if named:
            return self.top.get(DETECTION_FUNCTION, named[0])
        holders = [fn for fn in self.defs if any(_calls(fn, "find_blobs"))]
        # the innermost def holding find_blobs (a walk lists a nested def after its parent)
        return holders[-1] if holders else None

    def owner_of(self, node: ast.AST) -> ast.AST | None:
        return self.owner.get(id(node))

    def scope_of(self, fn: ast.AST | None) -> _Scope:
        """The names `fn` sees (None: the module's)."""
        if fn is None:
            return self.module
        if id(fn) not in self.scopes:
            outer = self.owner_of(fn)
            env = self.scope_of(outer).env if outer is not None else self.module.env
            self.scopes[id(fn)] = _function_scope(fn, env)  # type: ignore[arg-type]
        return self.scopes[id(fn)]

    def callee(self, call: ast.Call) -> ast.AST | None:
        """The def a call by name runs: one nested in the caller's def, else a module one."""
        if not isinstance(call.func, ast.Name):
            return None
        fn = self.owner_of(call)
        while fn is not None:
            for n in _nodes(fn, into_defs=False):
                if isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef)) \
                        and n.name == call.func.id:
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
            for n in _nodes(todo.pop()):
                if isinstance(n, ast.Call):
                    fn = self.callee(n)
                    if fn is not None and all(fn is not r for r in region):
                        region.append(fn)
                        todo.append(fn)
        return region

    def region_nodes(self) -> Iterator[tuple[ast.AST, _Scope]]:
        """Every node of the detection code, with the scope its names resolve in."""
        seen: set[int] = set()
        for root in self.region:
            for n in _nodes(root):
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
        where = f"line {line}" + (f" ({note})" if note else "")
        self.found[key] = (value, where)

    def drop(self, name: str, line: int, reason: str, key: str | None = None) -> None:
        self.unresolved.append((name, line, reason))
        if key is not None:
            self.tried.add(key)

    def typed(self, key: str, name: str, value: Any, line: int) -> Any:
        """`value` as the key's type, or None (and an unresolved entry)."""
        if isinstance(value, Unknown):
            self.drop(name, value.line, value.reason, key)
            return None
        if key in _BOOL_KEYS:
            if isinstance(value, bool) or value in (0, 1):
                return bool(value)
            self.drop(name, line, f"{_show(value)} is not true or false", key)
            return None
        if key in _INT_KEYS:
            if isinstance(value, int) and not isinstance(value, bool):
                return value
            self.drop(name, line, f"{_show(value)} is not an integer", key)
            return None
        if _is_number(value):
            return float(value)
        self.drop(name, line, f"{_show(value)} is not a number", key)
        return None

    def value_at(self, key: str, name: str, node: ast.AST, scope: _Scope,
                 line: int) -> Any:
        return self.typed(key, name, _value_of(node, scope.env, line), line)


def _show(value: Any) -> str:
    return str(value) if isinstance(value, Symbol) else repr(value)


def _read_source(path_or_text: str | os.PathLike[str]) -> tuple[str, str]:
    """(source text, origin): a path (PathLike, or a str without a newline) or the text."""
    if isinstance(path_or_text, str) and "\n" in path_or_text:
        return path_or_text, "<string>"
    path = Path(path_or_text)
    try:
        raw = path.read_bytes()
    except FileNotFoundError:
        raise ScriptImportError(f"script {path} not found",
                                hint="pass the OpenMV script, e.g. detection.py") from None
    except OSError as exc:
        raise ScriptImportError(f"cannot read script {path}: {exc.strerror or exc}") from None
    try:
        return raw.decode("utf-8-sig"), str(path)
    except UnicodeDecodeError as exc:
        raise ScriptImportError(f"{path}: not a Python script (not UTF-8 text, byte "
                                f"{exc.start})") from None


def parse_script(source: str, origin: str = "<string>") -> ast.Module:
    """Parse `source` as Python; a ScriptImportError names the line of a syntax error."""
    try:
        return ast.parse(source, filename=origin)
    except SyntaxError as exc:
        where = f"{origin}:{exc.lineno}" if exc.lineno else origin
        raise ScriptImportError(f"{where}: not a Python script: {exc.msg}",
                                hint="import the OpenMV script itself (detection.py)") from None
    except ValueError as exc:  # e.g. NUL bytes
        raise ScriptImportError(f"{origin}: not a Python script: {exc}") from None


def import_script(path_or_text: str | os.PathLike[str], *,
                  name: str | None = None) -> ImportResult:
    """Read the seed's OpenMV script (``detection.py``) into a ``legacy = true`` profile.

    The script is parsed, never run. See the module docstring for what is read.

    Args:
        path_or_text: the script's path (a PathLike, or a str without a newline), or its
            text (a str holding a newline).
        name: the profile's name (default: the script file's stem, else ``imported``).

    Returns:
        The :class:`ImportResult`.

    Raises:
        ScriptImportError: the file cannot be read, is not Python (the message names the
            line of the syntax error), or holds no colour model (``GAUSSIAN_INFO``, or a
            mean and a precision) that can be read as literals.
        ProfileError: the values found do not form a valid profile together (e.g. a grid
            larger than the frame).
    """
    source, origin = _read_source(path_or_text)
    tree = parse_script(source, origin)
    reader = _Reader(tree, origin)
    colour = _colour(reader)
    values: dict[str, Any] = {}
    _constants(reader, values)
    _threshold(reader, values)
    _morphology(reader, values)
    _find_blobs(reader, values)
    _shape_limits(reader, values)
    _near_boost(reader, values)
    _lock_boost(reader, values)
    _confidence_quirk(reader)
    _camera(reader, values)
    _gains(reader)
    if name is None:
        name = Path(origin).stem if origin != "<string>" else "imported"
    profile = _build_profile(reader, name, colour, values)
    missing = [k for k in KEYS if k not in reader.found and k not in reader.tried]
    order = {k: i for i, k in enumerate(KEYS + GAIN_NAMES)}
    found = dict(sorted(reader.found.items(), key=lambda kv: order.get(kv[0], len(order))))
    return ImportResult(profile=profile, found=found, missing=missing,
                        unresolved=reader.unresolved, notes=reader.notes, script=origin)


# --------------------------------------------------------------------------- the parts

def _colour(reader: _Reader) -> profiles.Colour:
    hit = reader.lookup(GAUSSIAN_NAMES)
    if hit is not None:
        gname, value, line = hit
        if isinstance(value, Unknown):
            raise ScriptImportError(f"{reader.origin}:{value.line}: {gname} cannot be read "
                                    f"without running the script: {value.reason}",
                                    hint=f"write {gname} as a string literal")
        mean, precision = _parse_gaussian(value, gname, line, reader.origin)
        where_mean = where_p = line
    else:
        mhit, phit = reader.lookup(MEAN_NAMES), reader.lookup(PRECISION_NAMES)
        if mhit is None or phit is None:
            raise ScriptImportError(
                f"{reader.origin}: no colour model: the script defines no GAUSSIAN_INFO "
                f"(nor a MEAN and a PRECISION)",
                hint="is this the seed's detection.py? It holds GAUSSIAN_INFO = "
                     "\"[mu_a, mu_b] , [[p00, p01], [p10, p11]]\" in run_detection()")
        for (n, v, _line) in (mhit, phit):
            if isinstance(v, Unknown):
                raise ScriptImportError(f"{reader.origin}:{v.line}: {n} cannot be read "
                                        f"without running the script: {v.reason}")
        mean = _vector(mhit[1], mhit[0], mhit[2], reader.origin)
        precision = _matrix(phit[1], phit[0], phit[2], reader.origin)
        where_mean, where_p = mhit[2], phit[2]
    try:
        colour = profiles.Colour.from_precision(mean, precision)
    except ProfileError as exc:
        raise ScriptImportError(f"{reader.origin}:{where_p}: {exc.message}",
                                hint=exc.hint) from None
    reader.put("colour.mean", tuple(mean), where_mean)
    reader.put("colour.precision", tuple(tuple(r) for r in precision), where_p)
    return colour


def _split_top(text: str) -> list[str]:
    """`text` split at its top-level commas (outside brackets and quotes)."""
    parts, depth, start, quote = [], 0, 0, ""
    for i, ch in enumerate(text):
        if quote:
            if ch == quote:
                quote = ""
        elif ch in "'\"":
            quote = ch
        elif ch in "[(":
            depth += 1
        elif ch in "])":
            depth -= 1
        elif ch == "," and depth == 0:
            parts.append(text[start:i])
            start = i + 1
    parts.append(text[start:])
    return [p.strip() for p in parts if p.strip()]


def _parse_gaussian(value: Any, gname: str, line: int,
                    origin: str) -> tuple[list[float], list[list[float]]]:
    """The mean and precision of GAUSSIAN_INFO: the seed's string, or a (mean, P) pair."""
    if isinstance(value, str):
        parts = _split_top(value)
        if len(parts) != 2:
            raise ScriptImportError(f"{origin}:{line}: {gname} must be \"[mu_a, mu_b] , "
                                    f"[[p00, p01], [p10, p11]]\", got {value[:80]!r}")
        try:
            mean_v, p_v = (ast.literal_eval(p) for p in parts)
        except (ValueError, SyntaxError, TypeError, MemoryError, RecursionError):
            raise ScriptImportError(f"{origin}:{line}: {gname} does not hold two literal "
                                    f"lists: {value[:80]!r}") from None
    elif isinstance(value, (tuple, list)) and len(value) == 2:
        mean_v, p_v = value
    else:
        raise ScriptImportError(f"{origin}:{line}: {gname} must be a string "
                                f"\"[mu_a, mu_b] , [[p00, p01], [p10, p11]]\", got "
                                f"{_show(value)[:80]}")
    return _vector(mean_v, gname, line, origin), _matrix(p_v, gname, line, origin)


def _vector(value: Any, name: str, line: int, origin: str) -> list[float]:
    if (isinstance(value, (list, tuple)) and len(value) == 2
            and all(_is_number(v) for v in value)):
        return [float(v) for v in value]
    raise ScriptImportError(f"{origin}:{line}: {name}: the mean must be two numbers "
                            f"[mu_a, mu_b], got {_show(value)[:80]}")


def _matrix(value: Any, name: str, line: int, origin: str) -> list[list[float]]:
    if (isinstance(value, (list, tuple)) and len(value) == 2
            and all(isinstance(r, (list, tuple)) and len(r) == 2
                    and all(_is_number(v) for v in r) for r in value)):
        return [[float(v) for v in r] for r in value]
    raise ScriptImportError(f"{origin}:{line}: {name}: the precision must be a 2x2 matrix "
                            f"[[p00, p01], [p10, p11]], got {_show(value)[:80]}")


def _constants(reader: _Reader, values: dict[str, Any]) -> None:
    for key, names in NAMES.items():
        hit = reader.lookup(names)
        if hit is None:
            continue
        name, value, line = hit
        typed = reader.typed(key, name, value, line)
        if typed is not None:
            values[key] = typed
            reader.put(key, typed, line)


def threshold_factor_for(threshold: float, sensitivity: float) -> float | None:
    """The threshold_factor f with ``f * (1.0 / sensitivity) == threshold`` exactly (the
    legacy detector's T), the shortest decimal first; None if no float within 64 ulps of
    ``threshold * sensitivity`` gives it."""
    inv = 1.0 / sensitivity
    base = threshold * sensitivity
    for digits in range(1, 18):
        c = round(base, digits)
        if c > 0 and c * inv == threshold:
            return c
    if base * inv == threshold:
        return base
    up = down = base
    for _ in range(64):
        up, down = math.nextafter(up, math.inf), math.nextafter(down, 0.0)
        for c in (up, down):
            if c > 0 and c * inv == threshold:
                return c
    return None


_TF = "detector.threshold_factor"


def _threshold(reader: _Reader, values: dict[str, Any]) -> None:
    hit = reader.lookup(THRESHOLD_NAMES)
    if hit is None:
        return
    name, value, line = hit
    if isinstance(value, Unknown):
        reader.drop(name, value.line, value.reason, _TF)
        return
    if not _is_number(value) or not 0 < value < 1:
        reader.drop(name, line, f"{_show(value)} is not a confidence threshold in (0, 1)",
                    _TF)
        return
    sensitivity = values.get("detector.sensitivity", profiles.Detector().sensitivity)
    factor = threshold_factor_for(float(value), sensitivity)
    if factor is None:
        reader.drop(name, line, f"no threshold_factor gives {value!r} exactly with "
                                f"sensitivity {sensitivity!r}", _TF)
        return
    values["detector.threshold_factor"] = factor
    given = ("" if "detector.sensitivity" in values else " (the default)")
    reader.put("detector.threshold_factor", factor, line,
               f"{name} {value!r} x SENSITIVITY {sensitivity!r}{given}")


def _single(reader: _Reader, key: str, label: str,
            hits: list[tuple[Any, int]]) -> tuple[Any, int] | None:
    """The one value of several sightings (value, line); unresolved when they differ."""
    hits = [h for h in hits if h[0] is not None]
    if not hits:
        return None
    if any(h[0] != hits[0][0] for h in hits):
        reader.drop(label, hits[0][1], "different values at lines " + ", ".join(
            f"{h[1]} ({_show(h[0])})" for h in hits), key)
        return None
    return hits[0]


def _morphology(reader: _Reader, values: dict[str, Any]) -> None:
    for op in ("close", "open"):
        key = f"detector.{op}"
        hits = []
        for node, scope in reader.region_nodes():
            if not (isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute)
                    and node.func.attr == op):
                continue
            args = node.args or [k.value for k in node.keywords if k.arg == "size"]
            if len(args) != 1:
                continue  # e.g. a file's close()
            hits.append((reader.value_at(key, f"{op}()", args[0], scope, node.lineno),
                         node.lineno))
        hit = _single(reader, key, f"{op}()", hits)
        if hit is not None:
            values[key] = hit[0]
            reader.put(key, hit[0], hit[1])
    for node, _scope in reader.region_nodes():
        if (isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute)
                and node.func.attr in ("erode", "dilate")):
            reader.notes.append(f"line {node.lineno}: {node.func.attr}() is not modelled by "
                                f"the profile (only close() and open())")


def _find_blobs(reader: _Reader, values: dict[str, Any]) -> None:
    calls = [(n, s) for n, s in reader.region_nodes()
             if isinstance(n, ast.Call) and isinstance(n.func, ast.Attribute)
             and n.func.attr == "find_blobs"]
    if not calls:
        return
    for kw, default in FIND_BLOBS_DEFAULTS.items():
        key = f"detector.{kw}"
        hits = []
        for node, scope in calls:
            given = [k.value for k in node.keywords if k.arg == kw]
            if given:
                hits.append((reader.value_at(key, f"find_blobs({kw}=)", given[0], scope,
                                             node.lineno), node.lineno, ""))
            else:
                hits.append((default, node.lineno, "OpenMV's default: not given"))
        hit = _single(reader, key, f"find_blobs({kw}=)", [(h[0], h[1]) for h in hits])
        if hit is not None:
            values[key] = hit[0]
            note = next(h[2] for h in hits if h[1] == hit[1])
            reader.put(key, hit[0], hit[1], note)
    for node, scope in calls:
        extra = [k.arg for k in node.keywords if k.arg not in FIND_BLOBS_DEFAULTS]
        if extra:
            reader.notes.append(f"line {node.lineno}: find_blobs({', '.join(map(str, extra))}"
                                f"=...) is not modelled by the profile")
        if node.args:
            try:
                thresholds = const_eval(node.args[0], scope.env)
            except NotLiteral:
                continue
            if not _binary_equivalent(thresholds):
                reader.notes.append(f"line {node.lineno}: find_blobs thresholds "
                                    f"{_show(thresholds)} differ from the detector's "
                                    f"[(127, 255)] on the 0/255 mask")


def _binary_equivalent(thresholds: Any) -> bool:
    """True when `thresholds` selects exactly the 255 pixels of a 0/255 mask."""
    try:
        ranges = [(min(t[0], t[1]), max(t[0], t[1])) for t in thresholds]
    except (TypeError, IndexError, ValueError):
        return False
    return (any(lo <= 255 <= hi for lo, hi in ranges)
            and not any(lo <= 0 <= hi for lo, hi in ranges))


_QUANTITIES = {"solidity": "solidity", "elongation": "elongation"}


def _quantity(node: ast.AST, aliases: dict[str, str]) -> str | None:
    """What a comparison operand measures: aspect (w / h), solidity, elongation, or
    ``inverse-aspect`` (h / w)."""
    def is_side(n: ast.AST, side: str) -> bool:
        if isinstance(n, ast.Call) and isinstance(n.func, ast.Attribute) and not n.args:
            return n.func.attr == side
        return isinstance(n, ast.Name) and n.id == side

    if isinstance(node, ast.Name) and node.id in aliases:
        return aliases[node.id]
    if isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute) and not node.args:
        return _QUANTITIES.get(node.func.attr)
    if isinstance(node, ast.BinOp) and isinstance(node.op, ast.Div):
        if is_side(node.left, "w") and is_side(node.right, "h"):
            return "aspect"
        if is_side(node.left, "h") and is_side(node.right, "w"):
            return "inverse-aspect"
    return None


#: quantity -> (profile key of its lower bound, of its upper bound); None: not in a profile.
_BOUNDS = {"aspect": ("detector.aspect_min", "detector.aspect_max"),
           "solidity": ("detector.solidity_min", None),
           "elongation": (None, "detector.elongation_max")}


def _shape_limits(reader: _Reader, values: dict[str, Any]) -> None:
    nodes = list(reader.region_nodes())
    aliases: dict[str, str] = {}
    for node, _scope in nodes:
        if isinstance(node, ast.Assign) and len(node.targets) == 1 \
                and isinstance(node.targets[0], ast.Name):
            kind = _quantity(node.value, {})
            if kind is not None:
                aliases[node.targets[0].id] = kind
    polarity: dict[int, bool] = {}   # id(Compare) -> False when it rejects (if ...: continue)

    def mark(test: ast.AST, accept: bool) -> None:
        if isinstance(test, ast.BoolOp):
            for v in test.values:
                mark(v, accept)
        elif isinstance(test, ast.UnaryOp) and isinstance(test.op, ast.Not):
            mark(test.operand, not accept)
        elif isinstance(test, ast.Compare):
            polarity[id(test)] = accept

    for node, _scope in nodes:
        if isinstance(node, ast.If):
            rejects = bool(node.body) and isinstance(node.body[0], ast.Continue)
            mark(node.test, not rejects)
    hits: dict[str, list[tuple[Any, int]]] = {}
    for node, scope in nodes:
        if not isinstance(node, ast.Compare):
            continue
        accept = polarity.get(id(node), True)
        operands = [node.left] + list(node.comparators)
        for i, op in enumerate(node.ops):
            a, b = operands[i], operands[i + 1]
            qa, qb = _quantity(a, aliases), _quantity(b, aliases)
            if (qa is None) == (qb is None):
                continue
            kind, other = (qa, b) if qa is not None else (qb, a)
            if not isinstance(op, (ast.Lt, ast.LtE, ast.Gt, ast.GtE)):
                continue
            # normalise to "quantity OP value"
            upper = isinstance(op, (ast.Lt, ast.LtE)) == (qa is not None)
            strict = isinstance(op, (ast.Lt, ast.Gt))
            if not accept:   # "if q > v: continue" keeps q <= v
                upper, strict = not upper, not strict
            label = f"{kind} {'<' if upper else '>'}{'' if strict else '='} {_text(other)}"
            if kind == "inverse-aspect":
                reader.drop(label, node.lineno, "h / w limits are not the profile's w / h "
                                                "aspect limits exactly")
                reader.tried.update(_BOUNDS["aspect"])
                continue
            key = _BOUNDS[kind][1 if upper else 0]
            if key is None:
                reader.notes.append(f"line {node.lineno}: a {'maximum' if upper else 'minimum'}"
                                    f" {kind} ({label}) is not modelled by the profile")
                continue
            value = reader.value_at(key, label, other, scope, node.lineno)
            if strict and value is not None:
                reader.notes.append(f"line {node.lineno}: {label} is strict; the profile "
                                    f"keeps {kind} {'<=' if upper else '>='} {value!r}")
            hits.setdefault(key, []).append((value, node.lineno))
    for key, seen in hits.items():
        hit = _single(reader, key, key.split(".")[1], seen)
        if hit is not None:
            values[key] = hit[0]
            reader.put(key, hit[0], hit[1])


def _score_multiplier(stmt: ast.stmt) -> ast.AST | None:
    """k of ``score *= k`` or ``score = score * k`` (a name holding "score")."""
    if isinstance(stmt, ast.AugAssign) and isinstance(stmt.op, ast.Mult) \
            and isinstance(stmt.target, ast.Name) and "score" in stmt.target.id.lower():
        return stmt.value
    if isinstance(stmt, ast.Assign) and len(stmt.targets) == 1 \
            and isinstance(stmt.targets[0], ast.Name) and "score" in stmt.targets[0].id.lower() \
            and isinstance(stmt.value, ast.BinOp) and isinstance(stmt.value.op, ast.Mult):
        target = stmt.targets[0].id
        left, right = stmt.value.left, stmt.value.right
        if isinstance(left, ast.Name) and left.id == target:
            return right
        if isinstance(right, ast.Name) and right.id == target:
            return left
    return None


def _near_boost(reader: _Reader, values: dict[str, Any]) -> None:
    radii: list[tuple[Any, int]] = []
    boosts: list[tuple[Any, int]] = []
    for node, scope in reader.region_nodes():
        if not (isinstance(node, ast.If) and isinstance(node.test, ast.Compare)
                and len(node.test.ops) == 1
                and isinstance(node.test.ops[0], (ast.Lt, ast.LtE))):
            continue
        mults = [(m, s.lineno) for s in node.body if (m := _score_multiplier(s)) is not None]
        if not mults:
            continue
        radii.append((reader.value_at("detector.near_radius", "near radius",
                                      node.test.comparators[0], scope, node.lineno),
                      node.lineno))
        if isinstance(node.test.ops[0], ast.LtE):
            reader.notes.append(f"line {node.lineno}: {_text(node.test)} includes the radius; "
                                f"the detector boosts only closer than it (<)")
        boosts.append((reader.value_at("detector.near_boost", "near boost", mults[0][0],
                                       scope, mults[0][1]), mults[0][1]))
    for key, label, seen in (("detector.near_radius", "near radius", radii),
                             ("detector.near_boost", "near boost", boosts)):
        hit = _single(reader, key, label, seen)
        if hit is not None:
            values[key] = hit[0]
            reader.put(key, hit[0], hit[1])


def _min_add(node: ast.AST) -> tuple[ast.AST, ast.AST] | None:
    """(the grid cell, the added term) of ``min(cell + term, 1.0)``."""
    if (isinstance(node, ast.Call) and isinstance(node.func, ast.Name)
            and node.func.id == "min" and len(node.args) == 2 and not node.keywords
            and isinstance(node.args[0], ast.BinOp) and isinstance(node.args[0].op, ast.Add)
            and isinstance(node.args[1], ast.Constant) and node.args[1].value == 1.0):
        return node.args[0].left, node.args[0].right
    return None


def _lock_boost(reader: _Reader, values: dict[str, Any]) -> None:
    for node, scope in reader.region_nodes():
        if not (isinstance(node, ast.Assign) and len(node.targets) == 1
                and isinstance(node.targets[0], ast.Subscript)):
            continue
        parts = _min_add(node.value)
        if parts is None or not isinstance(parts[0], ast.Subscript):
            continue
        try:
            added = const_eval(parts[1], scope.env)
        except NotLiteral:
            continue  # the confidence update (min(c + conf, 1.0)), not the boost
        if _is_number(added) and added >= 1.0:
            values["detector.lock_boost"] = True
            reader.put("detector.lock_boost", True, node.lineno)
        else:
            reader.drop("lock boost", node.lineno,
                        f"adds {_show(added)}; the profile's boost sets full confidence (1.0)",
                        "detector.lock_boost")
        return


def _confidence_quirk(reader: _Reader) -> None:
    """The seed adds a cell's confidence twice (a duplicated line); legacy = true does too."""
    for node, _scope in reader.region_nodes():
        for body in (getattr(node, "body", None), getattr(node, "orelse", None)):
            if not isinstance(body, list):
                continue
            adds = [s for s in body if isinstance(s, ast.Assign) and len(s.targets) == 1
                    and (parts := _min_add(s.value)) is not None
                    and isinstance(parts[1], ast.Name)]
            if len(adds) == 1:
                reader.notes.append(
                    f"line {adds[0].lineno}: the cell confidence is added once; the seed adds "
                    f"it twice and legacy = true reproduces that, so balloon eval will not "
                    f"equal this script (use a profile with legacy = false to fix it)")
            elif len(adds) > 2:
                reader.notes.append(f"line {adds[0].lineno}: the cell confidence is added "
                                    f"{len(adds)} times; legacy = true adds it twice")


def _call_arg(call: ast.Call, index: int, keyword: str | None) -> ast.AST | None:
    for kw in call.keywords:
        if keyword is not None and kw.arg == keyword:
            return kw.value
    return call.args[index] if len(call.args) > index else None


def _argument_values(reader: _Reader, node: ast.AST, fn: ast.AST | None,
                     depth: int = 0) -> list[tuple[Any, int]]:
    """The values an argument expression takes: through a parameter of the enclosing
    function, the arguments of every call of it (or the parameter's default)."""
    scope = reader.scope_of(fn)
    if (isinstance(node, ast.Name) and isinstance(fn, (ast.FunctionDef, ast.AsyncFunctionDef))
            and depth < 4):
        params = fn.args.posonlyargs + fn.args.args
        names = [a.arg for a in params]
        if node.id in names and not _rebound(scope, node.id):
            index = names.index(node.id)
            defaults = fn.args.defaults
            default = (defaults[index - (len(params) - len(defaults))]
                       if index >= len(params) - len(defaults) else None)
            # a default is evaluated where the def is, an argument where the call is
            home = reader.scope_of(reader.owner_of(fn))
            fallback = ([] if default is None else
                        [(_value_of(default, home.env, fn.lineno), fn.lineno)])
            out: list[tuple[Any, int]] = []
            for call in _nodes(reader.tree):
                if isinstance(call, ast.Call) and reader.callee(call) is fn:
                    arg = _call_arg(call, index, node.id)
                    if arg is not None:
                        out += _argument_values(reader, arg, reader.owner_of(call), depth + 1)
                    else:
                        out += fallback
            if out or fallback:
                return out or fallback
    return [(_value_of(node, scope.env, getattr(node, "lineno", 0)),
             getattr(node, "lineno", 0))]


def _rebound(scope: _Scope, name: str) -> bool:
    return len(scope.bindings.get(name, ())) > 1


def _camera(reader: _Reader, values: dict[str, Any]) -> None:
    sizes: list[tuple[Any, int]] = []
    fov: list[tuple[Any, int]] = []
    for node in _nodes(reader.tree):
        if not (isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute)):
            continue
        attr = node.func.attr
        if attr in ("set_framesize", "framesize") and len(node.args) == 1:
            for value, _line in _argument_values(reader, node.args[0], reader.owner_of(node)):
                sizes.append((value, node.lineno))
        elif attr == "ioctl" and len(node.args) >= 2 and isinstance(node.args[0], ast.Attribute) \
                and node.args[0].attr == "IOCTL_SET_FOV_WIDE":
            for value, _line in _argument_values(reader, node.args[1], reader.owner_of(node)):
                fov.append((value, node.lineno))
    checked: list[tuple[Any, int]] = []
    for value, line in sizes:
        if isinstance(value, Unknown):
            reader.drop("set_framesize()", line, value.reason, "camera.framesize")
        elif isinstance(value, Symbol) and value.attr in profiles.FRAMESIZES:
            checked.append((value.attr, line))
        else:
            reader.drop("set_framesize()", line,
                        f"{_show(value)}: a profile's frame size is one of "
                        f"{', '.join(profiles.FRAMESIZES)}", "camera.framesize")
    hit = _single(reader, "camera.framesize", "set_framesize()", checked)
    if hit is not None:
        values["camera.framesize"] = hit[0]
        reader.put("camera.framesize", hit[0], hit[1])
    typed = [(reader.typed("camera.fov_wide", "IOCTL_SET_FOV_WIDE", v, line), line)
             for v, line in fov]
    hit = _single(reader, "camera.fov_wide", "IOCTL_SET_FOV_WIDE", typed)
    if hit is not None:
        values["camera.fov_wide"] = hit[0]
        reader.put("camera.fov_wide", hit[0], hit[1])


def template_gains() -> tuple[int, int, int] | None:
    """The R/G/B gains main.py's template writes to 0xAD/0xAE/0xAF (None if not found)."""
    from balloon_cli.resources import templates_dir

    try:
        text = (templates_dir() / "main.py.j2").read_text(encoding="utf-8")
    except OSError:
        return None
    out = []
    for gname in GAIN_NAMES:
        m = re.search(rf"^{gname}\s*=\s*(\d+)\s*$", text, re.MULTILINE)
        if m is None:
            return None
        out.append(int(m.group(1)))
    return (out[0], out[1], out[2])


def _gains(reader: _Reader) -> None:
    seen: dict[str, Any] = {}
    for gname in GAIN_NAMES:
        hit = reader.lookup((gname,))
        if hit is None:
            continue
        _n, value, line = hit
        if isinstance(value, Unknown):
            reader.drop(gname, value.line, value.reason)
            continue
        if not _is_number(value):
            reader.drop(gname, line, f"{_show(value)} is not a number")
            continue
        reader.put(gname, value, line)
        seen[gname] = value
        reader.drop(gname, line,
                    "not importable: a white-balance gain for 0xAD/0xAE/0xAF; [camera.gains] "
                    "holds the 12 locked sensor registers that balloon gains reads")
    if not seen:
        return
    template = template_gains() or SEED_GAINS
    script = tuple(seen.get(g, t) for g, t in zip(GAIN_NAMES, template))
    if script != template:
        reader.notes.append(
            "the script's R/G/B gains " + "/".join(map(_show, script)) + " differ from the "
            + "/".join(map(str, template)) + " that main.py writes to 0xAD/0xAE/0xAF: the "
            "camera's colours differ, so balloon flash's main.py will not see what this "
            "script sees (refit the colour, or edit the gains in the script you run)")


_PARTNERS = {
    "detector.threshold_factor": ("detector.sensitivity",),
    "detector.sensitivity": ("detector.threshold_factor",),
    "detector.aspect_min": ("detector.aspect_max",),
    "detector.aspect_max": ("detector.aspect_min",),
}


def _build_profile(reader: _Reader, name: str, colour: profiles.Colour,
                   values: dict[str, Any]) -> profiles.Profile:
    base = profiles.Profile.new(name, legacy=True)
    sections: dict[str, Any] = {"camera": base.camera, "detector": base.detector,
                                "tracker": base.tracker}
    for key in [k for k in values]:
        section, attr = key.split(".")
        # each value is checked with those it is validated against (threshold / sensitivity,
        # aspect_min <= aspect_max); one that fails keeps the default
        fields = {p.split(".")[1]: values[p] for p in _PARTNERS.get(key, ()) if p in values}
        fields[attr] = values[key]
        try:
            dataclasses.replace(sections[section], **fields)
        except ProfileError as exc:
            _value, where = reader.found.pop(key)
            line = int(where.split()[1])
            reader.drop(key, line, exc.message, key)
            del values[key]
    for section in sections:
        fields = {k.split(".")[1]: v for k, v in values.items() if k.startswith(section + ".")}
        try:
            sections[section] = dataclasses.replace(sections[section], **fields)
        except ProfileError as exc:
            raise ProfileError(f"{reader.origin}: the script's [{section}] values do not form "
                               f"a valid profile: {exc.message}") from None
    try:
        profile = dataclasses.replace(base, **sections)
    except ProfileError as exc:
        raise ProfileError(f"{reader.origin}: the script's values do not form a valid "
                           f"profile: {exc.message}") from None
    return profile.with_colour(colour)
