"""The script's colour model: ``GAUSSIAN_INFO`` (or a mean and a precision) as a Colour."""

from __future__ import annotations

import ast
from typing import Any

from balloon_cli import profile as profiles
from balloon_cli.errors import ProfileError
from balloon_cli.firmware.script_import.consteval import Unknown, is_number, show
from balloon_cli.firmware.script_import.reader import Reader
from balloon_cli.firmware.script_import.source import ScriptImportError

GAUSSIAN_NAMES = ("GAUSSIAN_INFO",)
MEAN_NAMES = ("GAUSSIAN_MEAN", "MEAN")
PRECISION_NAMES = ("GAUSSIAN_PRECISION", "PRECISION", "INV_COV")


def read_colour(reader: Reader) -> profiles.Colour:
    """The colour model the detection code sees (a ScriptImportError if there is none)."""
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
                                f"{show(value)[:80]}")
    return _vector(mean_v, gname, line, origin), _matrix(p_v, gname, line, origin)


def _pair(value: Any) -> bool:
    return isinstance(value, (list, tuple)) and len(value) == 2


def _vector(value: Any, name: str, line: int, origin: str) -> list[float]:
    if _pair(value) and all(is_number(v) for v in value):
        return [float(v) for v in value]
    raise ScriptImportError(f"{origin}:{line}: {name}: the mean must be two numbers "
                            f"[mu_a, mu_b], got {show(value)[:80]}")


def _matrix(value: Any, name: str, line: int, origin: str) -> list[list[float]]:
    if _pair(value) and all(_pair(r) and all(is_number(v) for v in r) for r in value):
        return [[float(v) for v in r] for r in value]
    raise ScriptImportError(f"{origin}:{line}: {name}: the precision must be a 2x2 matrix "
                            f"[[p00, p01], [p10, p11]], got {show(value)[:80]}")
