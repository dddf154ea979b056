"""``img.get_statistics()`` on RGB565, bit-exact with the firmware's float32 arithmetic.

The firmware builds one histogram per channel (L: 101 bins from 0, A and B: 256
bins from -128), turns each count into a float32 probability
``count * (1.0f / N)`` and accumulates ``avg += value * bin`` with a fused
multiply-add from the lowest bin up; ``mean = floor(avg)``. That equals the
floor of the exact mean except, sometimes, when the exact mean is (close to) an
integer.

:func:`grid_means` and :func:`grid_channel_means`: exact integer sums per cell, and
the float32 emulation only for cells whose exact mean is close enough to an integer
that the float32 error could change the floor (for N < 508 pixels: only exact-integer
means). :func:`ab_grid_means_bgr` / :func:`ab_grid_means_rgb565` are the detector's
fused per-frame path (frame -> A/B means of every cell, no L, A, B image).
"""

from __future__ import annotations

import math
from array import array
from dataclasses import dataclass
from functools import lru_cache
from typing import Sequence

import cv2
import numpy as np
from numpy.typing import NDArray

from ._f32 import f32, fma_f32, fma_f32_scalar
from .lab import check_board, lab_table

__all__ = ["Statistics", "ab_grid_means_bgr", "ab_grid_means_rgb565", "grid_means", "grid_channel_means", "statistics"]

_F32 = np.float32
# (channel index, number of bins, value of bin 0)
_CHANNELS: tuple[tuple[int, int, int], ...] = ((0, 101, 0), (1, 256, -128), (2, 256, -128))
# Below this pixel count the float64 sum v*p + acc is exact (all terms are multiples
# of 2**-(ceil(log2 N) + 24) below 2**9), so float64 then float32 is a true fma.
_PLAIN_FMA_MAX_N = 1 << 20
_U = 2.0**-24
# Channel values are within +-128, so every partial sum of the firmware's loop is within
# 128 * (1 + 3u). Each fused multiply-add rounds once (relative error <= u) and each
# probability count * float32(1/N) carries <= 2u: |float32 mean - exact mean| <=
# u * 128 * (nonzero_bins + 2) * (1 + 2**-10), with nonzero_bins <= min(N, 256). floor()
# can only differ from floor(exact) when the exact mean is within that of an integer.
_MAX_ABS_VALUE = 128


def _risky_distance(n: int) -> float:
    """Cells of N pixels whose channel sum is within this of a multiple of N need the emulation."""
    return _U * _MAX_ABS_VALUE * (min(n, 256) + 2) * (1 + 2.0**-10) * n


# Largest N for which _risky_distance(N) < 1, i.e. only exact-integer means are risky.
_RISKY_ONLY_EXACT_N = max(n for n in range(1, 4096) if _risky_distance(n) < 1)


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


def clip_roi(shape: tuple[int, ...], roi: Sequence[int] | None) -> tuple[int, int, int, int]:
    """``roi`` (x, y, w, h; None = the whole image) clipped to an image of `shape`, as the
    firmware clips it; ValueError when nothing of it is inside."""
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
    x, y, w, h = clip_roi(lab.shape, roi)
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


def _emulated_means_fast(blocks: NDArray[np.integer], first: int, nb: int) -> NDArray[np.int64]:
    """:func:`_emulated_means`, with uniform blocks in closed form and few others one by one."""
    k, n = blocks.shape
    out = np.empty(k, dtype=np.int64)
    if k == 0:
        return out
    lo = blocks.min(axis=1).astype(np.int64)
    uniform = lo == blocks.max(axis=1)
    if uniform.any():
        # One non-empty bin holding all N pixels: avg = fl(v * fl(N * fl(1/N))).
        p = float((_F32(n) * (_F32(1.0) / _F32(n))).astype(_F32))
        v = np.clip(lo[uniform], first, first + nb - 1).astype(np.float64)
        out[uniform] = np.floor((v * p).astype(_F32)).astype(np.int64)
    rest = np.flatnonzero(~uniform)
    if rest.size > 8:
        out[rest] = _emulated_means(blocks[rest].astype(np.int64), first, nb)
    else:
        inv = _F32(1.0) / _F32(n)
        plain = n <= _PLAIN_FMA_MAX_N
        for j in rest.tolist():
            counts = np.bincount(np.clip(blocks[j].astype(np.int64) - first, 0, nb - 1), minlength=nb)
            nz = np.flatnonzero(counts)
            bins = (counts[nz].astype(_F32) * inv).astype(_F32).tolist()
            a = 0.0
            for v, bi in zip((nz + first).tolist(), bins):
                a = f32(v * bi + a) if plain else fma_f32_scalar(float(v), bi, a)
            out[j] = math.floor(a)
    return out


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
    risky = (rem == 0) | (dist <= _risky_distance(n))
    out = q.astype(np.int64)
    if risky.any():
        rr, cc = np.nonzero(risky)
        crop = plane[: rows * ch, : cols * cw].reshape(rows, ch, cols, cw)
        blocks = crop.transpose(0, 2, 1, 3)[rr, cc].reshape(len(rr), n)
        out[rr, cc] = _emulated_means_fast(blocks, first, nb)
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
    if crop.dtype in (np.int8, np.uint8):
        # Byte planes: column sums per cell row in uint16/uint32, then per-cell sums.
        u = crop.view(np.uint8)
        if crop.dtype == np.int8:
            u = u ^ np.uint8(0x80)  # offset binary, value + 128
        dt = np.uint16 if ch <= 257 else np.uint32
        rowsum = u.reshape(rows, ch, cols * cw).sum(axis=1, dtype=dt)
        sums = np.add.reduceat(rowsum, np.arange(0, cols * cw, cw), axis=1, dtype=np.int64)
        if crop.dtype == np.int8:
            sums -= 128 * ch * cw
    else:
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


@lru_cache(maxsize=None)
def _ab_table(board: str) -> NDArray[np.uint16]:
    """A + 128 and B + 128 of every RGB565 value, packed so that a uint16 gather viewed as
    uint8 pairs gives (A + 128, B + 128) in memory order (any byte order). Read-only."""
    lab = lab_table(board)
    pairs = (lab[:, 1:3].view(np.uint8) ^ np.uint8(0x80)).copy()  # int8 -> offset binary
    table = pairs.view(np.uint16).reshape(65536)
    table.setflags(write=False)
    return table


def _ab_sums(ab: NDArray[np.uint8], rows: int, cols: int, ch: int, cw: int) -> NDArray[np.int64]:
    """Per-cell sums of an (rows*ch, cols*cw, 2) uint8 image: (rows, cols, 2) int64."""
    dt = np.uint16 if ch <= 257 else np.uint32
    rowsum = ab.reshape(rows, ch, cols * cw * 2).sum(axis=1, dtype=dt).reshape(rows, cols * cw, 2)
    return np.add.reduceat(rowsum, np.arange(0, cols * cw, cw), axis=1, dtype=np.int64)


def histogram_mean(counts: NDArray[np.int64], first: int, n: int) -> int:
    """The firmware's float32 mean of one histogram (fused multiply-add from the lowest bin).

    Args:
        counts: pixels per bin; bin i holds the value ``i + first``.
        first: the value of bin 0 (-128 for A and B, 0 for L).
        n: the pixel count (the sum of `counts`).
    """
    nz = np.flatnonzero(counts)
    cnts = counts[nz].tolist()
    values = (nz + first).tolist()
    inv = float(_F32(1.0) / _F32(n))
    if n > _PLAIN_FMA_MAX_N:
        bins = (counts[nz].astype(_F32) * _F32(inv)).astype(_F32).tolist()
        a = 0.0
        for v, bi in zip(values, bins):
            a = fma_f32_scalar(float(v), bi, a)
        return math.floor(a)
    # Storing a double in a C float rounds it once (to nearest even): count * inv is exact
    # in float64 (< 2**24 times a float32), and so is v * bin + a for N <= 2**20.
    acc = array("f", [0.0, 0.0])
    for v, c in zip(values, cnts):
        acc[1] = c * inv
        acc[0] = v * acc[1] + acc[0]
    return math.floor(acc[0])


def _ab_means(ab: NDArray[np.uint8], rows: int, cols: int, ch: int, cw: int) -> NDArray[np.int64]:
    """Firmware A/B means from the (cropped) offset-binary A/B image."""
    n = ch * cw

    def mean(r: int, c: int, k: int) -> int:
        block = ab[r * ch : (r + 1) * ch, c * cw : (c + 1) * cw, k]
        # byte value = bin index (A/B + 128)
        return histogram_mean(np.bincount(block.reshape(-1), minlength=256), -128, n)

    def many(rr: NDArray[np.int64], cc: NDArray[np.int64], kk: NDArray[np.int64]) -> NDArray[np.int64]:
        blocks = ab.reshape(rows, ch, cols, cw, 2)[rr, :, cc, :, kk].reshape(rr.size, n).astype(np.int64) - 128
        return _emulated_means_fast(blocks, -128, 256)

    return _ab_means_from_sums(_ab_sums(ab, rows, cols, ch, cw), n, mean, many)


def _ab_means_from_sums(sums128: NDArray[np.int64], n: int, mean, many=None) -> NDArray[np.int64]:
    """Firmware A/B means from per-cell sums of (A + 128, B + 128) over `n` pixels.

    floor(exact mean) where that provably equals the firmware's float32 answer; for the
    other ("risky") cells the float32 histogram mean ``mean(r, c, k)`` of channel k, or
    for more than 16 of them (when given) ``many(rr, cc, kk)``.
    """
    sums = sums128 - 128 * n
    q = sums // n
    rem = sums - q * n
    if n > _RISKY_ONLY_EXACT_N:
        risky = (rem == 0) | (np.minimum(rem, n - rem) <= _risky_distance(n))
    else:
        risky = rem == 0  # _risky_distance(n) < 1
    if not risky.any():
        return q
    rr, cc, kk = np.nonzero(risky)
    if rr.size <= 16 or many is None:
        for r, c, k in zip(rr.tolist(), cc.tolist(), kk.tolist()):
            q[r, c, k] = mean(r, c, k)
        return q
    q[rr, cc, kk] = many(rr, cc, kk)
    return q


def _native_means(frame: NDArray, table: NDArray[np.uint16], rows: int, cols: int, ch: int, cw: int,
                  native: bool = True):
    """The compiled per-cell sums and block means (balloon_cli._native.means), or None
    without the kernel (or with ``native=False``). A BGR frame is packed to RGB565 by
    OpenCV first."""
    from balloon_cli._native import native as compiled

    mod = compiled("means") if native else None
    if mod is None:
        return None
    if frame.ndim == 3:
        frame = cv2.cvtColor(frame, cv2.COLOR_BGR2BGR565).view(np.uint16).reshape(frame.shape[:2])
    # The kernels take C-contiguous frames ([:, ::1] memoryviews index by shape).
    f = np.ascontiguousarray(frame, dtype=np.uint16)
    sums = mod.ab_sums_565(f, table, rows, cols, ch, cw)
    return _ab_means_from_sums(sums, ch * cw, lambda r, c, k: mod.ab_block_mean_565(
        f, table, r * ch, c * cw, ch, cw, k))


def changed_cells_means(rows: int, cols: int, ch: int, cw: int, board: str = "nicla", *,
                        native: bool = True):
    """A compiled per-stream means function that recomputes only changed cells
    (``balloon_cli._native.means.ChangedCells``: call it with successive frames of one
    stream, in one thread), or None without the compiled kernel (or with ``native=False``).
    It returns nested (a, b) tuples equal to :func:`ab_grid_means_lists` of each frame."""
    from balloon_cli._native import native as compiled

    mod = compiled("means") if native else None
    if mod is None:
        return None
    n = ch * cw
    return mod.ChangedCells(_ab_table(check_board(board)), rows, cols, ch, cw,
                            n <= _RISKY_ONLY_EXACT_N, _risky_distance(n))


def ab_grid_means_lists(frame: NDArray, rows: int, cols: int, board: str = "nicla", *,
                        native: bool = True) -> list[list[list[int]]]:
    """:func:`ab_grid_means_bgr` (3-D frames) or :func:`ab_grid_means_rgb565` (2-D) as
    ``rows`` lists of ``cols`` [a, b] lists of ints, the form the portable decisions read
    (built directly by the compiled kernel when it is there and ``native`` allows it)."""
    f = np.asarray(frame)
    if (f.ndim == 2 and f.dtype == np.uint16) or (f.ndim == 3 and f.shape[2] == 3 and f.dtype == np.uint8):
        ch, cw = _cell_geometry(f.shape[0], f.shape[1], rows, cols)
        fresh = changed_cells_means(rows, cols, ch, cw, board, native=native)  # computes every cell
        if fresh is not None:
            return fresh.update(f).tolist()
    means = ab_grid_means_bgr(f, rows, cols, board, native=native) if f.ndim == 3 else \
        ab_grid_means_rgb565(f, rows, cols, board, native=native)
    return means.tolist()


def ab_grid_means_rgb565(frame_rgb565: NDArray[np.uint16], rows: int, cols: int, board: str = "nicla", *,
                         native: bool = True) -> NDArray[np.int64]:
    """Firmware ``get_statistics`` A and B means of every grid cell of an RGB565 frame.

    Equal to ``grid_means(rgb565_to_lab(frame_rgb565, board), rows, cols)[..., 1:]``
    without building the L, A, B image: one gather from a cached 65,536-entry table
    of packed A/B, integer per-cell sums, and the float32 emulation only for the cells
    where it can differ from the floor of the exact mean. Only the top-left
    ``rows * (H // rows)`` x ``cols * (W // cols)`` pixels are read.

    Args:
        frame_rgb565: (H, W) uint16 RGB565 frame.
        rows, cols: grid size; cell (r, c) covers ``[r*ch, (r+1)*ch) x [c*cw, (c+1)*cw)``
            with ``ch = H // rows`` and ``cw = W // cols``.
        board: ``"nicla"`` (default) or ``"lut"``.

    Returns:
        (rows, cols, 2) int64 array of (A mean, B mean).

    Raises:
        ValueError: for an unknown board, a bad shape or a grid that does not fit.
    """
    table = _ab_table(check_board(board))
    f = np.asarray(frame_rgb565)
    if f.ndim != 2:
        raise ValueError(f"expected an (H, W) RGB565 frame, got shape {f.shape}")
    ch, cw = _cell_geometry(f.shape[0], f.shape[1], rows, cols)
    fast = _native_means(f, table, rows, cols, ch, cw, native)
    if fast is not None:
        return fast
    crop = f[: rows * ch, : cols * cw]
    if crop.dtype != np.uint16:
        crop = crop.astype(np.uint16)
    ab = np.take(table, crop).view(np.uint8).reshape(rows * ch, cols * cw, 2)
    return _ab_means(ab, rows, cols, ch, cw)


def ab_cell_means_rgb565(block_rgb565: NDArray[np.uint16], board: str = "nicla") -> tuple[int, int]:
    """Firmware ``get_statistics`` A and B means of one RGB565 ROI block.

    Equal to ``ab_grid_means_rgb565(block_rgb565, 1, 1)[0, 0]`` with less overhead, for
    scripts that read a few cells (the sampler's 3 x 3 block) rather than a whole grid.

    Args:
        block_rgb565: (h, w) uint16 pixels of the ROI (already clipped to the image).
        board: ``"nicla"`` (default) or ``"lut"``.

    Returns:
        (A mean, B mean) as ints.
    """
    table = _ab_table(check_board(board))
    pairs = np.take(table, np.asarray(block_rgb565, dtype=np.uint16)).view(np.uint8).reshape(-1, 2)
    n = pairs.shape[0]
    if n == 0:
        raise ValueError("empty ROI")
    means = []
    for k, total in enumerate(pairs.sum(axis=0, dtype=np.int64).tolist()):
        q, rem = divmod(total - 128 * n, n)
        if rem == 0 or (n > _RISKY_ONLY_EXACT_N and min(rem, n - rem) <= _risky_distance(n)):
            q = histogram_mean(np.bincount(pairs[:, k], minlength=256), -128, n)
        means.append(int(q))
    return means[0], means[1]


def ab_grid_means_bgr(frame_bgr: NDArray[np.uint8], rows: int, cols: int, board: str = "nicla", *,
                      native: bool = True) -> NDArray[np.int64]:
    """:func:`ab_grid_means_rgb565` of an OpenCV BGR888 frame truncated to RGB565.

    Equal to ``grid_means(rgb565_to_lab(bgr888_to_rgb565(frame_bgr), board), rows, cols)[..., 1:]``.
    The truncation is OpenCV's ``COLOR_BGR2BGR565`` (``b >> 3 | (g >> 2) << 5 | (r >> 3) << 11``,
    the same bits as :func:`balloon_cli.imlib.bgr888_to_rgb565`).

    Args:
        frame_bgr: (H, W, 3) uint8 frame in B, G, R order.
        rows, cols, board: see :func:`ab_grid_means_rgb565`.

    Returns:
        (rows, cols, 2) int64 array of (A mean, B mean).
    """
    table = _ab_table(check_board(board))
    f = np.asarray(frame_bgr)
    if f.ndim != 3 or f.shape[2] != 3 or f.dtype != np.uint8:
        raise ValueError(f"expected an (H, W, 3) uint8 BGR frame, got {f.dtype} {f.shape}")
    ch, cw = _cell_geometry(f.shape[0], f.shape[1], rows, cols)
    fast = _native_means(f, table, rows, cols, ch, cw, native)
    if fast is not None:
        return fast
    packed = cv2.cvtColor(f[: rows * ch, : cols * cw], cv2.COLOR_BGR2BGR565)
    idx = packed.view(np.uint16).reshape(rows * ch, cols * cw)
    ab = np.take(table, idx).view(np.uint8).reshape(rows * ch, cols * cw, 2)
    return _ab_means(ab, rows, cols, ch, cw)
