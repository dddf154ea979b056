"""Exact float32 helpers (fused multiply-add, rounding modes) on numpy arrays."""

from __future__ import annotations

import math
import struct

import numpy as np
from numpy.typing import NDArray

__all__ = ["f32", "fma_f32", "fma_f32_scalar", "round_half_even"]

_PACK_F = struct.Struct("<f")
_PACK_D = struct.Struct("<d")
_PACK_Q = struct.Struct("<q")


def f32(x: float) -> float:
    """Round a Python float to the nearest float32 (ties to even).

    Args:
        x: a finite float within float32 range.

    Returns:
        The float32 value, as a Python float.
    """
    return _PACK_F.unpack(_PACK_F.pack(x))[0]


def fma_f32_scalar(a: float, b: float, c: float) -> float:
    """Scalar version of :func:`fma_f32` (float32 inputs as Python floats).

    Args:
        a, b, c: float32-representable floats.

    Returns:
        The correctly rounded float32 ``a*b + c`` as a Python float.
    """
    p = a * b
    s = p + c
    bp = s - c
    err = (p - bp) + (c - (s - bp))
    if err != 0 and not (_PACK_Q.unpack(_PACK_D.pack(s))[0] & 1):
        s = math.nextafter(s, math.inf if err > 0 else -math.inf)
    return f32(s)


def fma_f32(a: NDArray[np.float64], b: NDArray[np.float64], c: NDArray[np.float64]) -> NDArray[np.float64]:
    """Correctly rounded float32 ``fma(a, b, c)`` (one rounding, like ``vfma.f32``).

    The product of two float32 values is exact in float64. The float64 sum is
    computed with its exact error (TwoSum) and rounded *to odd*; rounding that
    to float32 then equals rounding the exact ``a*b + c`` (53 >= 24 + 2), so
    there is no double-rounding error.

    Args:
        a, b, c: float64 arrays (or scalars) holding float32-representable values.

    Returns:
        float64 array holding the float32 results.
    """
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    c = np.asarray(c, dtype=np.float64)
    p = a * b
    s = p + c
    bp = s - c
    err = (p - bp) + (c - (s - bp))
    even = (np.atleast_1d(s).view(np.int64) & 1) == 0
    fix = (np.atleast_1d(err) != 0) & even
    if fix.any():
        s = np.where(fix.reshape(np.shape(s)), np.nextafter(s, np.where(err > 0, np.inf, -np.inf)), s)
    return np.asarray(s, dtype=np.float64).astype(np.float32).astype(np.float64)


def round_half_even(x: NDArray[np.floating]) -> NDArray[np.int64]:
    """``fast_roundf`` (``vcvtr``, round half to even) to integers.

    Args:
        x: float array.

    Returns:
        int64 array.
    """
    return np.rint(np.asarray(x)).astype(np.int64)
