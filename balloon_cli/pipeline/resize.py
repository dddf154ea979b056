"""Shrinking a frame to the profile's resolution: ``cv2.resize(INTER_AREA)``, faster.

``balloon eval`` of a 320x240 recording with an HQVGA (240x160) profile resizes every
frame; OpenCV's area shrink for such a scale (not a whole number) was most of the
detector's own time (the README's speed section has the numbers). :func:`area_resize` gives the same bytes with the compiled
kernel (:mod:`balloon_cli._native.resize`, which follows OpenCV's float32 arithmetic
operation by operation) and falls back to OpenCV itself when that kernel is not built,
for whole-number scales (OpenCV's integer path) and for enlarging. Equality with OpenCV
is tested (tests/pipeline/test_resize.py); the emulated camera keeps calling OpenCV.
"""

from __future__ import annotations

import functools
import math
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from balloon_cli._native import native as _native


@functools.lru_cache(maxsize=16)
def area_table(src_size: int, dst_size: int) -> tuple[NDArray[np.int32], NDArray[np.int32],
                                                      NDArray[np.float32]]:
    """OpenCV's area-shrink weights along one axis (its ``computeResizeAreaTab``).

    Output pixel d covers input [d * scale, (d + 1) * scale), scale = src / dst (a
    double). Each input pixel it covers in part or whole gives one entry (d, s, weight):
    the covered length over the cell's length, rounded to float32. Parts under 1e-3
    are dropped, as OpenCV drops them.

    Returns:
        (output index, input index, weight) arrays, ordered by output index.
    """
    scale = src_size / dst_size
    out_i: list[int] = []
    in_i: list[int] = []
    weight: list[float] = []

    def add(d: int, s: int, w: float) -> None:
        out_i.append(d)
        in_i.append(s)
        weight.append(w)

    for d in range(dst_size):
        f1 = d * scale
        f2 = f1 + scale
        cell = min(scale, src_size - f1)
        s1, s2 = math.ceil(f1), math.floor(f2)
        s2 = min(s2, src_size - 1)
        s1 = min(s1, s2)
        if s1 - f1 > 1e-3:
            add(d, s1 - 1, (s1 - f1) / cell)
        for s in range(s1, s2):
            add(d, s, 1.0 / cell)
        if f2 - s2 > 1e-3:
            add(d, s2, min(min(f2 - s2, 1.0), cell) / cell)
    return (np.array(out_i, dtype=np.int32), np.array(in_i, dtype=np.int32),
            np.array(weight, dtype=np.float32))


def _kernel_applies(src_wh: tuple[int, int], dst_wh: tuple[int, int]) -> bool:
    """OpenCV's general area shrink runs: both axes shrink (or keep) and not both scales
    are whole numbers (those take OpenCV's integer averaging path)."""
    (sw, sh), (dw, dh) = src_wh, dst_wh
    if not (0 < dw <= sw and 0 < dh <= sh):
        return False
    return not (sw % dw == 0 and sh % dh == 0)


def area_resize(frame: NDArray[np.uint8], size_wh: tuple[int, int], *,
                native: bool = True) -> NDArray[np.uint8]:
    """``cv2.resize(frame, size_wh, interpolation=cv2.INTER_AREA)``, byte for byte.

    Args:
        frame: (H, W, C) or (H, W) uint8 image.
        size_wh: the output's (width, height).
        native: use the compiled kernel when it is built and applies (False: OpenCV).
    """
    kernel = _native("resize") if native else None
    arr = np.asarray(frame)
    h, w = arr.shape[:2]
    dw, dh = size_wh
    if kernel is None or arr.dtype != np.uint8 or arr.ndim not in (2, 3) \
            or not _kernel_applies((w, h), (dw, dh)):
        return cv2.resize(arr, (dw, dh), interpolation=cv2.INTER_AREA)
    src: Any = np.ascontiguousarray(arr if arr.ndim == 3 else arr[..., None])
    cn = src.shape[2]
    dst = np.empty((dh, dw, cn), dtype=np.uint8)
    kernel.area_shrink(src, dst, *_row_table(w, dw, cn), *area_table(h, dh))
    return dst if arr.ndim == 3 else dst[..., 0]


@functools.lru_cache(maxsize=16)
def _row_table(src_w: int, dst_w: int, cn: int) -> tuple[NDArray[np.int32], NDArray[np.int32],
                                                         NDArray[np.float32]]:
    """:func:`area_table` along x for the kernel: where each output pixel's entries
    start (and the end), their input elements in a row of `cn` channels, their weights."""
    d, s, weight = area_table(src_w, dst_w)
    starts = np.searchsorted(d, np.arange(dst_w + 1)).astype(np.int32)
    return starts, s * np.int32(cn), weight
