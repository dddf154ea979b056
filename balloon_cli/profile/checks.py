"""The validation helpers every profile section shares: each failure is a ProfileError that
names the key, the bad value and what is allowed."""

from __future__ import annotations

import math
from typing import Any

from balloon_cli.errors import ProfileError

Matrix2 = tuple[tuple[float, float], tuple[float, float]]


def fail(key: str, value: Any, allowed: str) -> None:
    """Raise the ProfileError ``KEY = VALUE is invalid: ALLOWED``."""
    raise ProfileError(f"{key} = {value!r} is invalid: {allowed}")


def _range_text(lo: float | None, hi: float | None, lo_open: bool) -> str:
    if lo is not None and hi is not None:
        return f"in {'(' if lo_open else '['}{lo}, {hi}]"
    if lo is not None:
        return f"{'>' if lo_open else '>='} {lo}"
    return f"<= {hi}"


def check_number(key: str, value: Any, *, lo: float | None = None, hi: float | None = None,
                 lo_open: bool = False, integer: bool = False) -> None:
    """Validate a number against a range; name the key, the value and the allowed range."""
    kind = "an integer" if integer else "a number"
    ok_type = isinstance(value, int) if integer else isinstance(value, (int, float))
    if isinstance(value, bool) or not ok_type or not math.isfinite(value):
        fail(key, value, f"must be {kind}")
    below = lo is not None and (value < lo or (lo_open and value == lo))
    above = hi is not None and value > hi
    if below or above:
        fail(key, value, f"must be {kind} {_range_text(lo, hi, lo_open)}")


def check_bool(key: str, value: Any) -> None:
    """A TOML boolean (not 0/1)."""
    if not isinstance(value, bool):
        fail(key, value, "must be true or false")


def matrix2(key: str, value: Any) -> Matrix2:
    """A 2x2 matrix of finite floats, from nested sequences."""
    try:
        rows = tuple(tuple(float(x) for x in row) for row in value)
    except (TypeError, ValueError):
        rows = ()
    if len(rows) != 2 or any(len(r) != 2 for r in rows) or not all(
            math.isfinite(x) for r in rows for x in r):
        fail(key, value, "must be a 2x2 array of finite numbers, e.g. [[1.0, 0.0], [0.0, 1.0]]")
    return rows  # type: ignore[return-value]
