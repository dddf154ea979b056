"""RGB565 to L*a*b* exactly as the OpenMV firmware computes it.

Two board variants are supported:

* ``"nicla"`` (default): the Nicla Vision build, which does not enable
  ``IMLIB_ENABLE_LAB_LUT``. Every pixel goes through float32 arithmetic: an
  8-bit gamma table printed with 6 decimals, the sRGB/D65 matrix, a bit-hack
  cube root without Newton step, ``floor`` and saturation.
* ``"lut"``: the OpenMV Cam boards' precomputed table (rounded 5/6 to 8-bit
  expansion, float64 textbook LAB, ``round()``, then the two entries that differ
  only in the blue LSB averaged and truncated toward zero; indexed by ``pixel >> 1``).

Both tables are computed (never loaded) once and cached.
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "BOARDS",
    "bgr888_to_rgb565",
    "lab_table",
    "rgb565_to_lab",
    "rgb888_to_rgb565",
]

BOARDS: tuple[str, ...] = ("nicla", "lut")

_F32 = np.float32


def check_board(board: str) -> str:
    """`board` if it names a LAB variant (:data:`BOARDS`), else ValueError naming them."""
    if board not in BOARDS:
        raise ValueError(f"unknown board {board!r}; valid choices: {', '.join(repr(b) for b in BOARDS)}")
    return board


def rgb888_to_rgb565(frame_rgb: NDArray[np.uint8]) -> NDArray[np.uint16]:
    """Pack an RGB888 frame into RGB565 by truncation, like the camera sensor.

    Args:
        frame_rgb: (H, W, 3) uint8 array in R, G, B channel order.

    Returns:
        (H, W) uint16 array, ``r5 << 11 | g6 << 5 | b5``.
    """
    arr = np.asarray(frame_rgb)
    if arr.ndim != 3 or arr.shape[-1] != 3:
        raise ValueError(f"expected an (H, W, 3) RGB frame, got shape {arr.shape}")
    a = arr.astype(np.uint16, copy=False)
    return ((a[..., 0] >> 3) << 11) | ((a[..., 1] >> 2) << 5) | (a[..., 2] >> 3)


def bgr888_to_rgb565(frame_bgr: NDArray[np.uint8]) -> NDArray[np.uint16]:
    """Pack an OpenCV BGR888 frame into RGB565 by truncation.

    Args:
        frame_bgr: (H, W, 3) uint8 array in B, G, R channel order (OpenCV's).

    Returns:
        (H, W) uint16 RGB565 array.
    """
    arr = np.asarray(frame_bgr)
    if arr.ndim != 3 or arr.shape[-1] != 3:
        raise ValueError(f"expected an (H, W, 3) BGR frame, got shape {arr.shape}")
    return rgb888_to_rgb565(arr[..., ::-1])


def _srgb_lin100(c: float) -> float:
    """100 * sRGB inverse gamma of ``c`` in [0, 1], in float64 (as the table generator)."""
    return 100 * ((c / 12.92) if (c <= 0.04045) else math.pow((c + 0.055) / 1.055, 2.4))


def _fast_cbrtf(t: NDArray[np.float32]) -> NDArray[np.float32]:
    """The firmware's bit-hack cube root (no Newton step) on positive float32 values."""
    i = t.astype(_F32).view(np.uint32)
    i = i // 4 + i // 16
    i = i + i // 16
    i = i + i // 256
    i = (i + np.uint32(0x2A511CD0)).astype(np.uint32)
    return i.view(_F32)


def _build_nicla() -> NDArray[np.int8]:
    """Float32 path of ``imlib_rgb565_to_l/a/b`` for all 65,536 pixel values."""
    # Gamma table as printed by the generator with "%9.6f", then parsed as float32.
    xyz = np.array([_F32(float("%9.6f" % _srgb_lin100(i / 255.0))) for i in range(256)], dtype=_F32)
    p = np.arange(65536, dtype=np.uint32)
    r5 = (p >> 11) & 31
    g6 = (p >> 5) & 63
    b5 = p & 31
    r = xyz[(r5 << 3) | (r5 >> 2)]
    g = xyz[(g6 << 2) | (g6 >> 4)]
    b = xyz[(b5 << 3) | (b5 >> 2)]

    def row(c0: float, c1: float, c2: float, white: float) -> NDArray[np.float32]:
        # Unfused float32 (the README states that fusing gives the same table).
        s = (r * _F32(c0) + g * _F32(c1)).astype(_F32) + (b * _F32(c2)).astype(_F32)
        inv = _F32(1.0 / float(_F32(white)))
        return (s.astype(_F32) * inv).astype(_F32)

    def f(t: NDArray[np.float32]) -> NDArray[np.float32]:
        lin = (t * _F32(7.787037)).astype(_F32) + _F32(0.137931)
        cbrt = _fast_cbrtf(np.maximum(t, _F32(0.0)))
        return np.where(t > _F32(0.008856), cbrt, lin.astype(_F32)).astype(_F32)

    fx = f(row(0.4124, 0.3576, 0.1805, 95.047))
    fy = f(row(0.2126, 0.7152, 0.0722, 100.0))
    fz = f(row(0.0193, 0.1192, 0.9505, 108.883))
    L = np.floor((_F32(116) * fy).astype(_F32)).astype(np.int32) - 16
    A = np.floor((_F32(500) * (fx - fy).astype(_F32)).astype(_F32)).astype(np.int32)
    B = np.floor((_F32(200) * (fy - fz).astype(_F32)).astype(_F32)).astype(np.int32)
    out = np.empty((65536, 3), dtype=np.int8)
    out[:, 0] = np.clip(L, 0, 100)
    out[:, 1] = np.clip(A, -128, 127)
    out[:, 2] = np.clip(B, -128, 127)
    return out


def _build_lut() -> NDArray[np.int8]:
    """OpenMV-Cam ``lab_table``: float64 textbook LAB, rounded, LSB-pair averaged."""
    p = np.arange(65536, dtype=np.int64)
    # Rounded expansion, floor-divided as the generator does: (v*255 + half) // max.
    r8 = np.floor((((p >> 11) & 31) * 255 + 15.5) / 31)
    g8 = np.floor((((p >> 5) & 63) * 255 + 31.5) / 63)
    b8 = np.floor(((p & 31) * 255 + 15.5) / 31)
    lin = np.array([_srgb_lin100(i / 255.0) for i in range(256)], dtype=np.float64)
    r = lin[r8.astype(np.int64)]
    g = lin[g8.astype(np.int64)]
    b = lin[b8.astype(np.int64)]
    x = (r * 0.4124) + (g * 0.3576) + (b * 0.1805)
    y = (r * 0.2126) + (g * 0.7152) + (b * 0.0722)
    z = (r * 0.0193) + (g * 0.1192) + (b * 0.9505)
    third = 1 / 3.0

    def f(t: NDArray[np.float64]) -> NDArray[np.float64]:
        return np.where(t > 0.008856, np.power(np.maximum(t, 0.0), third), (7.787037 * t) + 0.137931)

    fx, fy, fz = f(x / 95.047), f(y / 100.000), f(z / 108.883)
    scaled = np.stack([116 * fy, 500 * (fx - fy), 200 * (fy - fz)], axis=1)
    # numpy's pow may differ from libm's by an ulp; redo the few values that sit
    # right at a rounding boundary with Python's own math.pow, as the generator did.
    near = np.abs(scaled - np.floor(scaled) - 0.5) < 1e-9
    for idx in np.flatnonzero(near.any(axis=1)):
        fxs = [
            (math.pow(t, third) if t > 0.008856 else (7.787037 * t) + 0.137931)
            for t in (x[idx] / 95.047, y[idx] / 100.000, z[idx] / 108.883)
        ]
        scaled[idx] = (116 * fxs[1], 500 * (fxs[0] - fxs[1]), 200 * (fxs[1] - fxs[2]))
    rounded = np.rint(scaled)  # Python 3 round(): half to even
    rounded[:, 0] -= 16
    pair = (rounded[0::2] + rounded[1::2]) / 2.0
    averaged = np.trunc(pair).astype(np.int64)  # "%d" % float truncates toward zero
    return np.clip(np.repeat(averaged, 2, axis=0), -128, 127).astype(np.int8)


@lru_cache(maxsize=None)
def _cached_table(board: str) -> NDArray[np.int8]:
    table = _build_nicla() if board == "nicla" else _build_lut()
    table.setflags(write=False)
    return table


def lab_table(board: str = "nicla") -> NDArray[np.int8]:
    """The (L, A, B) of every RGB565 value on the given board, built once and cached.

    Args:
        board: ``"nicla"`` (float path, default) or ``"lut"`` (OpenMV Cam table).

    Returns:
        Read-only (65536, 3) int8 array; row ``p`` is (L, A, B) of pixel value ``p``.

    Raises:
        ValueError: if ``board`` is not one of :data:`BOARDS`.
    """
    return _cached_table(check_board(board))


@lru_cache(maxsize=None)
def l_table(board: str = "nicla") -> NDArray[np.int8]:
    """The L column of :func:`lab_table`, contiguous (65536,) int8: one gather per pixel
    when only L is wanted (the highlight stage's ``l_max()``)."""
    table = np.ascontiguousarray(lab_table(board)[:, 0])
    table.setflags(write=False)
    return table


def rgb565_to_lab(frame_rgb565: NDArray[np.uint16], board: str = "nicla") -> NDArray[np.int8]:
    """Convert an RGB565 frame to the board's L, A, B values.

    Args:
        frame_rgb565: uint16 array of packed RGB565 values (any shape, typically (H, W)).
        board: ``"nicla"`` (default) or ``"lut"``.

    Returns:
        int8 array of shape ``frame_rgb565.shape + (3,)`` with L, A, B in the last axis.

    Raises:
        ValueError: if ``board`` is unknown.
    """
    table = lab_table(board)
    return table[np.asarray(frame_rgb565, dtype=np.uint16)]
