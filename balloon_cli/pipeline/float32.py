"""The portable decisions in single precision, as the Nicla's MicroPython computes them.

The camera's MicroPython is built with single-precision floats: every float literal of
``main.py`` is read as a float32 and every float operation rounds to float32 (the Cortex-M7
FPU rounds each +, -, *, /, sqrt correctly), while ``balloon eval`` and the emulator compute
in float64. :class:`F32` is a number that rounds to float32 after every operation; the
portable modules, loaded afresh from their ``.py`` files with ``math.sqrt`` rounding too
(:func:`float32_modules`), then decide as the camera does. Ints stay ints, as on the camera
(the cell means, blob boxes and centroids).

Measured (README, "float32"): over the 92 real frames and 600 synthetic ones, the chosen
blob and the lock state never differ from float64; one reported position differs in its
second decimal. ``balloon eval --float32`` runs this path (pure Python, several times slower).
"""

from __future__ import annotations

import importlib.util
import math
import operator
import sys
import types
from pathlib import Path
from typing import Any

import numpy as np

_PORTABLE = Path(__file__).resolve().parent / "portable"
_MODULES = ("confidence", "kalman", "blobs", "frame")


def to_f32(x: float) -> float:
    """The float32 nearest to `x` (ties to even), as a Python float."""
    return float(np.float32(x))


class F32:
    """A float that rounds to float32 after every operation (and on construction).

    Mixed with an int or a float, the other operand is taken as float32 first, as
    MicroPython's single-precision build converts it. ``float(x)`` gives the value.
    """

    __slots__ = ("v",)

    def __init__(self, v: Any) -> None:
        self.v = to_f32(float(v.v if isinstance(v, F32) else v))

    def __float__(self) -> float:
        return self.v

    def __int__(self) -> int:
        return int(self.v)

    def __repr__(self) -> str:
        return repr(self.v)

    __str__ = __repr__

    def __format__(self, spec: str) -> str:
        return format(self.v, spec)

    def __hash__(self) -> int:
        return hash(self.v)

    def __bool__(self) -> bool:
        return self.v != 0.0

    def __neg__(self) -> F32:
        return F32(-self.v)

    def __pos__(self) -> F32:
        return self

    def __abs__(self) -> F32:
        return F32(abs(self.v))


def _other(o: Any) -> float:
    return o.v if isinstance(o, F32) else to_f32(float(o))


def _arith(fn: Any) -> tuple[Any, Any]:
    def op(self: F32, o: Any) -> F32:
        return F32(fn(self.v, _other(o)))

    def rop(self: F32, o: Any) -> F32:
        return F32(fn(_other(o), self.v))
    return op, rop


def _compare(fn: Any) -> Any:
    return lambda self, o: fn(self.v, o.v if isinstance(o, F32) else o)


for _name, _fn in (("add", operator.add), ("sub", operator.sub), ("mul", operator.mul),
                   ("truediv", operator.truediv), ("pow", operator.pow)):
    _op, _rop = _arith(_fn)
    setattr(F32, f"__{_name}__", _op)
    setattr(F32, f"__r{_name}__", _rop)
for _name in ("lt", "le", "gt", "ge", "eq", "ne"):
    setattr(F32, f"__{_name}__", _compare(getattr(operator, _name)))


def to_float32(value: Any) -> Any:
    """`value` with every float (in lists, tuples and dict values) made an :class:`F32`;
    bools and ints stay as they are."""
    if isinstance(value, float):
        return F32(value)
    if isinstance(value, list):
        return [to_float32(v) for v in value]
    if isinstance(value, tuple):
        return tuple(to_float32(v) for v in value)
    if isinstance(value, dict):
        return {k: to_float32(v) for k, v in value.items()}
    return value


def to_float64(value: Any) -> Any:
    """The inverse for results: F32 -> float (None and ints as they are)."""
    return value.v if isinstance(value, F32) else value


def _math32() -> types.SimpleNamespace:
    names = {k: getattr(math, k) for k in dir(math) if not k.startswith("_")}
    names["sqrt"] = lambda x: F32(math.sqrt(float(x)))   # sqrt of a float32, correctly rounded
    return types.SimpleNamespace(**names)


_CACHE: types.SimpleNamespace | None = None


def float32_modules() -> types.SimpleNamespace:
    """``.confidence``, ``.kalman``, ``.blobs``, ``.frame``: private copies of the portable
    ``.py`` modules whose ``math`` rounds to float32 (the real modules are untouched), and
    ``.compiled = False``. Loaded once."""
    global _CACHE
    if _CACHE is not None:
        return _CACHE
    package = "balloon_cli.pipeline._float32_portable"
    pkg = types.ModuleType(package)
    pkg.__path__ = []  # a package, so that `from .kalman import ...` resolves inside it
    sys.modules[package] = pkg
    mods = {}
    for name in _MODULES:
        spec = importlib.util.spec_from_file_location(f"{package}.{name}", _PORTABLE / f"{name}.py")
        assert spec is not None and spec.loader is not None
        mod = importlib.util.module_from_spec(spec)
        sys.modules[spec.name] = mod
        spec.loader.exec_module(mod)
        mod.math = _math32()  # type: ignore[attr-defined]
        mods[name] = mod
    _CACHE = types.SimpleNamespace(**mods, compiled=False)
    return _CACHE


__all__ = ["F32", "float32_modules", "to_f32", "to_float32", "to_float64"]
