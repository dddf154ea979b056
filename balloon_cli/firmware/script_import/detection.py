"""The detector's and tracker's values in the script: its constants, and the arguments and
comparisons of its detection code."""

from __future__ import annotations

import ast
import math
from typing import Any

from balloon_cli import profile as profiles
from balloon_cli.firmware.script_import.consteval import (
    NotLiteral,
    Unknown,
    const_eval,
    is_number,
    show,
    source_text,
)
from balloon_cli.firmware.script_import.reader import Reader, is_method_call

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
#: OpenMV's ``find_blobs`` defaults, which a call without the keyword uses.
FIND_BLOBS_DEFAULTS = {"pixels_threshold": 10, "area_threshold": 10, "merge": False,
                       "margin": 0}
#: quantity -> (profile key of its lower bound, of its upper bound); None: not in a profile.
_BOUNDS = {"aspect": ("detector.aspect_min", "detector.aspect_max"),
           "solidity": ("detector.solidity_min", None),
           "elongation": (None, "detector.elongation_max")}


def read_detection(reader: Reader) -> None:
    """Read every detector and tracker value of the script into `reader`."""
    _constants(reader)
    _threshold(reader)
    _morphology(reader)
    _find_blobs(reader)
    _shape_limits(reader)
    _near_boost(reader)
    _lock_boost(reader)
    _confidence_quirk(reader)


def _constants(reader: Reader) -> None:
    for key, names in NAMES.items():
        hit = reader.lookup(names)
        if hit is None:
            continue
        name, value, line = hit
        typed = reader.typed(key, name, value, line)
        if typed is not None:
            reader.set(key, typed, line)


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


def _threshold(reader: Reader) -> None:
    key = "detector.threshold_factor"
    hit = reader.lookup(THRESHOLD_NAMES)
    if hit is None:
        return
    name, value, line = hit
    if isinstance(value, Unknown):
        reader.drop(name, value.line, value.reason, key)
        return
    if not is_number(value) or not 0 < value < 1:
        reader.drop(name, line, f"{show(value)} is not a confidence threshold in (0, 1)", key)
        return
    sensitivity = reader.values.get("detector.sensitivity", profiles.Detector().sensitivity)
    factor = threshold_factor_for(float(value), sensitivity)
    if factor is None:
        reader.drop(name, line, f"no threshold_factor gives {value!r} exactly with "
                                f"sensitivity {sensitivity!r}", key)
        return
    given = "" if "detector.sensitivity" in reader.values else " (the default)"
    reader.set(key, factor, line, f"{name} {value!r} x SENSITIVITY {sensitivity!r}{given}")


def _morphology(reader: Reader) -> None:
    for op in ("close", "open"):
        key = f"detector.{op}"
        hits = []
        for node, scope in reader.region_nodes():
            if not is_method_call(node, op):
                continue
            args = node.args or [k.value for k in node.keywords if k.arg == "size"]
            if len(args) != 1:
                continue  # e.g. a file's close()
            hits.append((reader.value_at(key, f"{op}()", args[0], scope, node.lineno),
                         node.lineno))
        reader.settle(key, f"{op}()", hits)
    for node, _scope in reader.region_nodes():
        if is_method_call(node, "erode", "dilate"):
            reader.notes.append(f"line {node.lineno}: {node.func.attr}() is not modelled by "
                                f"the profile (only close() and open())")


def _find_blobs(reader: Reader) -> None:
    calls = [(n, s) for n, s in reader.region_nodes() if is_method_call(n, "find_blobs")]
    for kw, default in FIND_BLOBS_DEFAULTS.items():
        key, label = f"detector.{kw}", f"find_blobs({kw}=)"
        hits, notes = [], {}
        for node, scope in calls:
            given = [k.value for k in node.keywords if k.arg == kw]
            if given:
                hits.append((reader.value_at(key, label, given[0], scope, node.lineno),
                             node.lineno))
            else:
                hits.append((default, node.lineno))
            notes.setdefault(node.lineno, "" if given else "OpenMV's default: not given")
        reader.settle(key, label, hits, notes)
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
                                    f"{show(thresholds)} differ from the detector's "
                                    f"[(127, 255)] on the 0/255 mask")


def _binary_equivalent(thresholds: Any) -> bool:
    """True when `thresholds` selects exactly the 255 pixels of a 0/255 mask."""
    try:
        ranges = [(min(t[0], t[1]), max(t[0], t[1])) for t in thresholds]
    except (TypeError, IndexError, ValueError):
        return False
    return (any(lo <= 255 <= hi for lo, hi in ranges)
            and not any(lo <= 0 <= hi for lo, hi in ranges))


def _quantity(node: ast.AST, aliases: dict[str, str]) -> str | None:
    """What a comparison operand measures: aspect (w / h), solidity, elongation, or
    ``inverse-aspect`` (h / w)."""
    def is_side(n: ast.AST, side: str) -> bool:
        return ((is_method_call(n, side) and not n.args)
                or (isinstance(n, ast.Name) and n.id == side))

    if isinstance(node, ast.Name) and node.id in aliases:
        return aliases[node.id]
    if is_method_call(node, "solidity", "elongation") and not node.args:
        return node.func.attr
    if isinstance(node, ast.BinOp) and isinstance(node.op, ast.Div):
        if is_side(node.left, "w") and is_side(node.right, "h"):
            return "aspect"
        if is_side(node.left, "h") and is_side(node.right, "w"):
            return "inverse-aspect"
    return None


def _polarity(nodes: list[tuple[ast.AST, Any]]) -> dict[int, bool]:
    """id(Compare) -> False for a comparison that rejects (``if ...: continue``)."""
    polarity: dict[int, bool] = {}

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
    return polarity


def _shape_limits(reader: Reader) -> None:
    nodes = list(reader.region_nodes())
    aliases: dict[str, str] = {}
    for node, _scope in nodes:
        if isinstance(node, ast.Assign) and len(node.targets) == 1 \
                and isinstance(node.targets[0], ast.Name):
            kind = _quantity(node.value, {})
            if kind is not None:
                aliases[node.targets[0].id] = kind
    polarity = _polarity(nodes)
    hits: dict[str, list[tuple[Any, int]]] = {}
    for node, scope in nodes:
        if not isinstance(node, ast.Compare):
            continue
        accept = polarity.get(id(node), True)
        operands = [node.left] + list(node.comparators)
        for i, op in enumerate(node.ops):
            a, b = operands[i], operands[i + 1]
            qa, qb = _quantity(a, aliases), _quantity(b, aliases)
            if (qa is None) == (qb is None) or not isinstance(op, (ast.Lt, ast.LtE,
                                                                   ast.Gt, ast.GtE)):
                continue
            kind, other = (qa, b) if qa is not None else (qb, a)
            # normalise to "quantity OP value"
            upper = isinstance(op, (ast.Lt, ast.LtE)) == (qa is not None)
            strict = isinstance(op, (ast.Lt, ast.Gt))
            if not accept:   # "if q > v: continue" keeps q <= v
                upper, strict = not upper, not strict
            label = f"{kind} {'<' if upper else '>'}{'' if strict else '='} {source_text(other)}"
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
        reader.settle(key, key.split(".")[1], seen)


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


def _near_boost(reader: Reader) -> None:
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
            reader.notes.append(f"line {node.lineno}: {source_text(node.test)} includes the "
                                f"radius; the detector boosts only closer than it (<)")
        boost, line = mults[0]
        boosts.append((reader.value_at("detector.near_boost", "near boost", boost, scope,
                                       line), line))
    reader.settle("detector.near_radius", "near radius", radii)
    reader.settle("detector.near_boost", "near boost", boosts)


def _min_add(node: ast.AST) -> tuple[ast.AST, ast.AST] | None:
    """(the grid cell, the added term) of ``min(cell + term, 1.0)``."""
    if (isinstance(node, ast.Call) and isinstance(node.func, ast.Name)
            and node.func.id == "min" and len(node.args) == 2 and not node.keywords
            and isinstance(node.args[0], ast.BinOp) and isinstance(node.args[0].op, ast.Add)
            and isinstance(node.args[1], ast.Constant) and node.args[1].value == 1.0):
        return node.args[0].left, node.args[0].right
    return None


def _lock_boost(reader: Reader) -> None:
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
        if is_number(added) and added >= 1.0:
            reader.set("detector.lock_boost", True, node.lineno)
        else:
            reader.drop("lock boost", node.lineno,
                        f"adds {show(added)}; the profile's boost sets full confidence (1.0)",
                        "detector.lock_boost")
        return


def _confidence_quirk(reader: Reader) -> None:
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
