"""``img.get_statistics()`` on RGB565, bit-exact with the firmware's float32 arithmetic.

The firmware builds one histogram per channel (L: 101 bins from 0, A and B: 256
bins from -128), turns each count into a float32 probability
``count * (1.0f / N)`` and accumulates ``avg += value * bin`` with a fused
multiply-add from the lowest bin up; ``mean = floor(avg)``. That equals the
floor of the exact mean except, sometimes, when the exact mean is (close to) an
integer.

:func:`grid_means` is the fast path of the detector: exact integer sums per
cell, and the float32 emulation only for cells whose exact mean is close enough
to an integer that the float32 error could change the floor.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import cv2
import numpy as np
from numpy.typing import NDArray

from ._f32 import f32, fma_f32, fma_f32_scalar

__all__ = ["Statistics", "grid_means", "grid_channel_means", "statistics"]

_F32 = np.float32
# (channel index, number of bins, value of bin 0)
_CHANNELS: tuple[tuple[int, int, int], ...] = ((0, 101, 0), (1, 256, -128), (2, 256, -128))
# Below this pixel count the float64 sum v*p + acc is exact (all terms are multiples
# of 2**-(ceil(log2 N) + 24) below 2**9), so float64 then float32 is a true fma.
_PLAIN_FMA_MAX_N = 1 << 20
_U = 2.0**-24


@dataclass(frozen=True)
class Statistics:
    """The 24 fields of the firmware's ``statistics_t`` for one ROI (all ints)."""

    l_mean: int
    l_median: int
    l_mode: int
    l_stdev: int
    l_min: int
    l_max: int
    l_lq: int
    l_uq: int
    a_mean: int
    a_median: int
    a_mode: int
    a_stdev: int
    a_min: int
    a_max: int
    a_lq: int
    a_uq: int
    b_mean: int
    b_median: int
    b_mode: int
    b_stdev: int
    b_min: int
    b_max: int
    b_lq: int
    b_uq: int


def _clip_roi(shape: tuple[int, ...], roi: Sequence[int] | None) -> tuple[int, int, int, int]:
    h, w = int(shape[0]), int(shape[1])
    if roi is None:
        return 0, 0, w, h
    x, y, rw, rh = (int(v) for v in roi)
    x0, y0 = max(x, 0), max(y, 0)
    x1, y1 = min(x + rw, w), min(y + rh, h)
    if x1 <= x0 or y1 <= y0:
        raise ValueError(f"ROI {tuple(roi)} does not overlap the {w}x{h} image")
    return x0, y0, x1 - x0, y1 - y0


def _channel_stats(counts: NDArray[np.int64], first: int, n: int) -> tuple[int, ...]:
    """mean, median, mode, stdev, min, max, lq, uq of one histogram, as the firmware."""
    nb = counts.shape[0]
    values = np.arange(nb, dtype=np.float64) + first
    bins = (counts.astype(_F32) * (_F32(1.0) / _F32(n))).astype(_F32)
    nz = np.flatnonzero(counts)
    plain = n <= _PLAIN_FMA_MAX_N
    a = 0.0
    st = 0.0
    for i in nz.tolist():  # zero bins leave both accumulators unchanged
        v = float(i + first)
        bi = float(bins[i])
        a = f32(v * bi + a) if plain else fma_f32_scalar(v, bi, a)
        st = fma_f32_scalar(v * v, bi, st)
    var = fma_f32_scalar(-a, a, st)  # st - avg*avg, contracted to a fused multiply-subtract
    stdev = int(np.floor(np.sqrt(_F32(var)))) if var >= 0 else 0
    # Median and quartiles: first bin where cum < q <= cum + bin (float32 running sum).
    cum_after = np.cumsum(bins, dtype=_F32)
    cum_before = np.concatenate([np.zeros(1, dtype=_F32), cum_after[:-1]])
    plus = (cum_before + bins).astype(_F32)

    def quantile(q: float) -> int:
        hit = np.flatnonzero((cum_before < _F32(q)) & (_F32(q) <= plus))
        return int(first + hit[-1]) if hit.size else 0

    mode = int(first + int(np.argmax(bins))) if bins.max() > 0 else 0
    vmin = int(first + nz[0]) if nz.size else 0
    vmax = int(first + nz[-1]) if nz.size else 0
    return (int(np.floor(a)), quantile(0.5), mode, stdev, vmin, vmax, quantile(0.25), quantile(0.75))


def statistics(lab: NDArray[np.int8], roi: Sequence[int] | None = None) -> Statistics:
    """``get_statistics(roi=roi)`` of an image already converted to L, A, B.

    Args:
        lab: (H, W, 3) int8 array from :func:`balloon_cli.imlib.rgb565_to_lab`.
        roi: (x, y, w, h); clipped to the image. ``None`` means the whole image.

    Returns:
        A :class:`Statistics` with the 24 firmware fields.

    Raises:
        ValueError: if the ROI does not overlap the image.
    """
    lab = np.asarray(lab)
    x, y, w, h = _clip_roi(lab.shape, roi)
    block = lab[y : y + h, x : x + w].reshape(-1, 3).astype(np.int64)
    n = w * h
    fields: list[int] = []
    for ch, nb, first in _CHANNELS:
        counts = np.bincount(np.clip(block[:, ch] - first, 0, nb - 1), minlength=nb)
        fields.extend(_channel_stats(counts, first, n))
    return Statistics(*fields)


def _emulated_means(blocks: NDArray[np.int64], first: int, nb: int) -> NDArray[np.int64]:
    """Exact firmware means of K pixel blocks of equal size N: (K, N) -> (K,)."""
    k, n = blocks.shape
    idx = np.clip(blocks - first, 0, nb - 1) + (np.arange(k)[:, None] * nb)
    counts = np.bincount(idx.ravel(), minlength=k * nb).reshape(k, nb)
    bins = (counts.astype(_F32) * (_F32(1.0) / _F32(n))).astype(np.float64)
    avg = np.zeros(k)
    plain = n <= _PLAIN_FMA_MAX_N
    for i in np.flatnonzero(counts.any(axis=0)):
        v = float(first + i)
        if plain:
            avg = (v * bins[:, i] + avg).astype(_F32).astype(np.float64)
        else:
            avg = fma_f32(v, bins[:, i], avg)
    return np.floor(avg).astype(np.int64)


def _cell_geometry(h: int, w: int, rows: int, cols: int) -> tuple[int, int]:
    if rows <= 0 or cols <= 0 or h // rows <= 0 or w // cols <= 0:
        raise ValueError(f"a {rows}x{cols} grid does not fit a {w}x{h} image")
    return h // rows, w // cols


def _finish_means(sums: NDArray[np.int64], plane: NDArray[np.integer], rows: int, cols: int, channel: int) -> NDArray[np.int64]:
    """floor(sum / N) where that is provably the firmware's answer, emulation elsewhere."""
    _, nb, first = _CHANNELS[channel]
    ch, cw = _cell_geometry(plane.shape[0], plane.shape[1], rows, cols)
    n = ch * cw
    q = sums // n
    rem = sums - q * n
    dist = np.minimum(rem, n - rem)
    # |float32 result - exact mean| <= u * (128 * nonzero_bins + 2 * 128): rounding of
    # each fused multiply-add (partial sums stay within +-128) plus the rounding of the
    # probabilities. Use twice that, with nonzero_bins <= min(N, 256).
    bound = 2.0 * _U * (128 * min(n, 256) + 300)
    risky = (rem == 0) | (dist <= bound * n)
    out = q.astype(np.int64)
    if risky.any():
        rr, cc = np.nonzero(risky)
        crop = plane[: rows * ch, : cols * cw].reshape(rows, ch, cols, cw)
        blocks = crop.transpose(0, 2, 1, 3)[rr, cc].reshape(len(rr), n)
        out[rr, cc] = _emulated_means(blocks.astype(np.int64), first, nb)
    return out


def grid_channel_means(plane: NDArray[np.integer], rows: int, cols: int, channel: int) -> NDArray[np.int64]:
    """Firmware ``get_statistics`` mean of one channel for every cell of a grid.

    Args:
        plane: (H, W) integer array of one channel (L, A or B values).
        rows, cols: grid size; cells are (W // cols) x (H // rows) pixels starting at
            (col * cell_w, row * cell_h).
        channel: 0 for L (bins from 0), 1 or 2 for A/B (bins from -128).

    Returns:
        (rows, cols) int64 array of means.
    """
    plane = np.asarray(plane)
    ch, cw = _cell_geometry(plane.shape[0], plane.shape[1], rows, cols)
    crop = plane[: rows * ch, : cols * cw]
    sums = crop.reshape(rows, ch, cols, cw).sum(axis=(1, 3), dtype=np.int64)
    return _finish_means(sums, plane, rows, cols, channel)


def grid_means(lab: NDArray[np.int8], rows: int, cols: int, channels: Sequence[int] = (0, 1, 2)) -> NDArray[np.int64]:
    """Firmware L, A, B means of every grid cell (the detector's hot path).

    Exact: every value equals ``statistics(lab, roi=cell)``'s mean. Cell sums come from
    one integral image; only cells whose exact mean is within the float32 error bound of
    an integer are re-done with the float32 histogram emulation.

    Args:
        lab: (H, W, 3) int8 L, A, B image.
        rows, cols: grid size; cell (r, c) is ``lab[r*ch:(r+1)*ch, c*cw:(c+1)*cw]`` with
            ``cw = W // cols`` and ``ch = H // rows``.
        channels: which channels to compute (0 = L, 1 = A, 2 = B); the others stay 0.

    Returns:
        (rows, cols, 3) int64 array of means.
    """
    lab = np.asarray(lab)
    if lab.ndim != 3 or lab.shape[2] != 3:
        raise ValueError(f"expected an (H, W, 3) L, A, B image, got shape {lab.shape}")
    h, w = lab.shape[:2]
    ch, cw = _cell_geometry(h, w, rows, cols)
    out = np.zeros((rows, cols, 3), dtype=np.int64)
    if lab.dtype == np.int8:
        # int8 -> uint8 with +128 (flip the sign bit), then one 3-channel integral image.
        integral = cv2.integral(np.ascontiguousarray(lab).view(np.uint8) ^ np.uint8(0x80))
        corners = integral[np.arange(rows + 1) * ch][:, np.arange(cols + 1) * cw].astype(np.int64)
        sums = corners[1:, 1:] - corners[:-1, 1:] - corners[1:, :-1] + corners[:-1, :-1] - 128 * ch * cw
    else:
        crop = lab[: rows * ch, : cols * cw].astype(np.int64)
        sums = crop.reshape(rows, ch, cols, cw, 3).sum(axis=(1, 3))
    for c in channels:
        out[..., c] = _finish_means(sums[..., c], lab[..., c], rows, cols, c)
    return out
