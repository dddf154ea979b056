"""Frozen copy of the original (pre-optimisation) find_blobs, proven on the golden vectors.

Used only by the tests as an independent reference for the fast implementation
(the flood-fill span order is replayed literally here).

Original module docstring:

Host algorithm: ``cv2.connectedComponentsWithStats(connectivity=4)`` gives the
pixel sets (the firmware's scan-line flood fill finds the same 4-connected
components); the seed grid (``x_stride``/``y_stride`` checkerboard) decides
which components are found and their order (raster order of the first seed).
Integer moments, perimeter and boxes come from horizontal runs, vectorised.
Only the 20 "corner" extreme points depend on the flood fill's span order
(ties are averaged with an integer running mean), so the span order is
replayed per kept blob on the run graph. All float fields are float32 computed
as the Cortex-M7 does (with fused multiply-adds where GCC contracts them).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import cv2
import numpy as np
from numpy.typing import NDArray

from balloon_cli.imlib._f32 import f32, fma_f32, fma_f32_scalar

__all__ = ["Blob", "find_blobs"]

_N_CORNERS = 20  # FIND_BLOBS_CORNERS_RESOLUTION
_PI = f32(3.14159265)
_PI_2 = f32(1.57079632)
_PI_4 = f32(0.78539816)
_TWO_PI = f32(2 * _PI)


def _table_value(v: float) -> float:
    """A sin/cos table entry: printed with 6 decimals (``%f``), parsed as float32."""
    return f32(float("%f" % v))


# cos_table/sin_table entries at 0, 18, ..., 342 degrees (cos(270) prints as -0.000000).
_COS = tuple(_table_value(math.cos(math.radians(18 * i))) for i in range(_N_CORNERS))
_SIN = tuple(_table_value(math.sin(math.radians(18 * i))) for i in range(_N_CORNERS))


@dataclass(frozen=True)
class Blob:
    """One ``find_blobs`` result with every v4.x ``blob`` method's value.

    Float fields hold float32 values (as Python floats). ``corners`` are the 20
    internal extreme points (``blob.corners()`` returns entries 0, 5, 10, 15).
    """

    x: int
    y: int
    w: int
    h: int
    pixels: int
    cx: int
    cy: int
    cxf: float
    cyf: float
    rotation: float
    roundness: float
    elongation: float
    density: float
    compactness: float
    solidity: float
    perimeter: int
    code: int
    count: int
    area: int
    corners: tuple[tuple[int, int], ...]
    min_corners: tuple[tuple[int, int], ...]

    def rect(self) -> tuple[int, int, int, int]:
        """Bounding box (x, y, w, h)."""
        return (self.x, self.y, self.w, self.h)


# --------------------------------------------------------------------------- float32 maths


def _mul(a: float, b: float) -> float:
    return f32(a * b)


def _add(a: float, b: float) -> float:
    return f32(a + b)


def _div(a: float, b: float) -> float:
    return f32(a / b)


def _fma(a: float, b: float, c: float) -> float:
    return fma_f32_scalar(a, b, c)


def _fast_atanf(xx: float) -> float:
    """The firmware's ``fast_atanf`` (Cephes-style polynomial), float32 with contraction."""
    x = -xx if xx < 0.0 else xx
    if x > f32(2.414213562373095):
        y = _PI_2
        x = -_div(1.0, x)
    elif x > f32(0.4142135623730950):
        y = _PI_4
        x = _div(_add(x, -1.0), _add(x, 1.0))
    else:
        y = 0.0
    z = _mul(x, x)
    t = _fma(f32(8.05374449538e-2), z, -f32(1.38776856032e-1))
    t = _fma(t, z, f32(1.99777106478e-1))
    t = _fma(t, z, -f32(3.33329491539e-1))
    t = _mul(t, z)
    y = _add(y, _fma(t, x, x))
    return -y if xx < 0.0 else y


def _fast_atan2f(y: float, x: float) -> float:
    """The firmware's ``fast_atan2f`` (result in [0, 2*pi) for y < 0, x > 0)."""
    if x > 0 and y >= 0:
        return _fast_atanf(_div(y, x))
    if x < 0 and y >= 0:
        return _add(_PI, -_fast_atanf(_div(-y, x)))
    if x < 0 and y < 0:
        return _add(_PI, _fast_atanf(_div(y, x)))
    if x > 0 and y < 0:
        return _add(_TWO_PI, -_fast_atanf(_div(-y, x)))
    return 0.0 if y == 0 else (_PI if y > 0 else -_PI)


def _cosf(r: float) -> float:
    return f32(math.cos(r))


def _sinf(r: float) -> float:
    return f32(math.sin(r))


def _calc_roundness(a: float, b: float, c: float) -> float:
    """``calc_roundness`` of blob.c on float32 second moments (uses b, not 2b)."""
    amc = _add(a, -c)
    div = f32(math.sqrt(_fma(b, b, _mul(amc, amc))))
    rsin = _div(b, div) if div else 0.0
    rcos = _div(amc, div) if div else 0.0
    add = _div(_add(a, c), 2.0)
    cos_mul = _div(amc, 2.0)
    sin_mul = _div(b, 2.0)
    # GCC shares cos*cos_mul between the four sums (not contracted) and fuses the sin term.
    cc = _mul(rcos, cos_mul)
    p = _add(add, cc)
    m = _add(add, -cc)
    r0 = _fma(rsin, sin_mul, p)
    r1 = _fma(-rsin, sin_mul, p)
    r2 = _fma(rsin, sin_mul, m)
    r3 = _fma(-rsin, sin_mul, m)
    rmax = max(r0, r1, r2, r3)
    rmin = min(r0, r1, r2, r3)
    return _div(rmin, rmax) if rmax else 0.0


def _corner_z(x: int, y: int, i: int) -> float:
    """``x * cos_table[18 i] + y * sin_table[18 i]`` in float32 (contracted)."""
    return _fma(float(x), _COS[i], _mul(float(y), _SIN[i]))


def _point_rotate(x: int, y: int, r: float, cx: int, cy: int) -> tuple[int, int]:
    """``point_rotate``: rotate about (cx, cy), truncate to int16 like the C conversion."""
    x -= cx
    y -= cy
    c, s = _cosf(r), _sinf(r)
    nx = _add(_fma(float(x), c, -_mul(float(y), s)), float(cx))
    ny = _add(_fma(float(x), s, _mul(float(y), c)), float(cy))
    return int(nx), int(ny)


def _rotate_many(px: NDArray[np.float64], py: NDArray[np.float64], c: NDArray[np.float64], s: NDArray[np.float64],
                 cx: NDArray[np.float64], cy: NDArray[np.float64]) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Vectorised :func:`_point_rotate` (px, py already relative to the centre)."""
    ys = (py * s).astype(np.float32).astype(np.float64)
    yc = (py * c).astype(np.float32).astype(np.float64)
    nx = (fma_f32(px, c, -ys) + cx).astype(np.float32)
    ny = (fma_f32(px, s, yc) + cy).astype(np.float32)
    return np.trunc(nx).astype(np.int64), np.trunc(ny).astype(np.int64)


def _min_area_rectangle(corners: Sequence[tuple[int, int]]) -> tuple[tuple[int, int], ...]:
    """``point_min_area_rectangle`` over the 20 corners (the 20 x 19 rotations vectorised)."""
    n = len(corners)
    pts = np.asarray(corners, dtype=np.int64)
    nxt = np.roll(pts, -1, axis=0)
    r = np.array([-_fast_atan2f(float(b[1] - a[1]), float(b[0] - a[0])) for a, b in zip(pts, nxt)])
    c = np.array([_cosf(v) for v in r])[:, None]
    s = np.array([_sinf(v) for v in r])[:, None]
    idx = (np.arange(n)[:, None] + np.arange(1, n)[None, :]) % n  # (i + j + 1) % n
    centre = pts[:, None, :]
    rel = (pts[idx] - centre).astype(np.float64)
    rx, ry = _rotate_many(rel[..., 0], rel[..., 1], c, s, centre[..., 0].astype(np.float64), centre[..., 1].astype(np.float64))
    minx = np.minimum(rx.min(axis=1), pts[:, 0])
    maxx = np.maximum(rx.max(axis=1), pts[:, 0])
    miny = np.minimum(ry.min(axis=1), pts[:, 1])
    maxy = np.maximum(ry.max(axis=1), pts[:, 1])
    area = (maxx - minx + 1) * (maxy - miny + 1)
    i = int(np.argmin(area))  # first minimum, as the strict "<" in the C loop
    box = ((minx[i], miny[i]), (maxx[i], miny[i]), (maxx[i], maxy[i]), (minx[i], maxy[i]))
    cx, cy = corners[i]
    return tuple(_point_rotate(int(bx), int(by), -float(r[i]), cx, cy) for bx, by in box)


def _solidity(pixels: int, min_corners: Sequence[tuple[int, int]]) -> float:
    (x0, y0), (x1, y1), (x2, y2), (x3, y3) = min_corners
    twice = (x0 * y1 + x1 * y2 + x2 * y3 + x3 * y0) - (y0 * x1 + y1 * x2 + y2 * x3 + y3 * x0)
    area = f32(twice / 2)
    if area == 0:
        return 0.0  # IM_DIV
    return min(_div(float(pixels), area), 1.0)


# --------------------------------------------------------------------------- blob assembly


@dataclass
class _Raw:
    """A blob while merging (mirrors ``find_blobs_list_lnk_data_t``)."""

    x: int
    y: int
    w: int
    h: int
    pixels: int
    perimeter: int
    code: int
    count: int
    corners: list[tuple[int, int]]
    cxf: float
    cyf: float
    rotation: float
    roundness: float
    cx_acc: float
    cy_acc: float
    rot_acc_x: float
    rot_acc_y: float
    round_acc: float


def _wrap32(v: int) -> int:
    return ((int(v) + 2**31) % 2**32) - 2**31


def _flood_fill(
    start: int,
    above: list[list[int]],
    below: list[list[int]],
    rl: list[int],
    rr: list[int],
    ry: list[int],
    visited: NDArray[np.bool_],
    nonmember: "_NonMember",
    height: int,
) -> tuple[list[int], int]:
    """Replay the firmware's scan-line flood fill on the run graph.

    Spans are created in pre-order (runs above, then below, each in x order). The
    perimeter follows the C loop exactly: every time a span is resumed after a child
    found *below*, its row above is re-scanned from ``top_left`` and its non-member
    pixels are counted again (and the span width again on the image's top row).

    Returns:
        (span order as run indices, perimeter).
    """
    order: list[int] = []
    perimeter = 0
    # frame: [run, next above candidate, next below candidate, top_left, n_below_children]
    visited[start] = True
    order.append(start)
    stack = [[start, 0, 0, rl[start], 0]]
    while stack:
        fr = stack[-1]
        j = fr[0]
        cand = above[j]
        pushed = False
        while fr[1] < len(cand):
            k = cand[fr[1]]
            fr[1] += 1
            if not visited[k]:
                fr[3] = max(rl[k], fr[3]) + 1  # scanning resumes right after the found pixel
                visited[k] = True
                order.append(k)
                stack.append([k, 0, 0, rl[k], 0])
                pushed = True
                break
        if pushed:
            continue
        cand = below[j]
        while fr[2] < len(cand):
            k = cand[fr[2]]
            fr[2] += 1
            if not visited[k]:
                fr[4] += 1
                visited[k] = True
                order.append(k)
                stack.append([k, 0, 0, rl[k], 0])
                pushed = True
                break
        if pushed:
            continue
        # Span finished: add its perimeter contributions.
        y, left, right = ry[j], rl[j], rr[j]
        width = right - left + 1
        nb = fr[4]
        perimeter += 2
        if y == 0:
            perimeter += (1 + nb) * width
        else:
            perimeter += nonmember(y - 1, left, right, left) + nb * nonmember(y - 1, left, right, fr[3] if fr[3] > left else left)
        perimeter += width if y == height - 1 else nonmember(y + 1, left, right, left)
        stack.pop()
    return order, perimeter


class _NonMember:
    """Count non-member pixels of a row in [start, right] excluding the span ends."""

    def __init__(self, member: NDArray[np.uint8]) -> None:
        h, w = member.shape
        self.prefix = np.zeros((h, w + 1), dtype=np.int64)
        np.cumsum(member, axis=1, out=self.prefix[:, 1:])
        self.rows = self.prefix.tolist()

    def __call__(self, y: int, left: int, right: int, start: int) -> int:
        lo = max(start, left + 1)
        hi = right - 1
        if hi < lo:
            return 0
        row = self.rows[y]
        return (hi - lo + 1) - (row[hi + 1] - row[lo])


def _corners(ls: NDArray[np.int64], rs: NDArray[np.int64], ys: NDArray[np.int64], x_max: int, y_max: int) -> list[tuple[int, int]]:
    """The 20 extreme points, spans given in flood-fill order (ties: integer running mean)."""
    cnt = rs - ls + 1
    avg = ((ls + rs) * cnt // 2) // cnt
    yf = ys.astype(np.float64)
    out: list[tuple[int, int]] = []
    for i in range(_N_CORNERS):
        c, s = _COS[i], _SIN[i]
        xs = ls if c > 0 else (avg if c == 0 else rs)
        ys_s = (yf * s).astype(np.float32).astype(np.float64)
        z = (xs.astype(np.float64) * c + ys_s).astype(np.float32)
        # IM_CLAMP(max * sign(t), 0, max): sign(0) is NaN, which clamps to max.
        init = (x_max if not c < 0 else 0, y_max if not s < 0 else 0)
        z0 = np.float32(_corner_z(init[0], init[1], i))
        zmin = min(z0, z.min())
        ties = np.flatnonzero(z == zmin)
        if z0 == zmin:
            px, py, n = init[0], init[1], 1
            seq = ties
        else:
            first = ties[0]
            px, py, n = int(xs[first]), int(ys[first]), 1
            seq = ties[1:]
        for t in seq.tolist():
            px = (int(xs[t]) + n * px) // (n + 1)
            py = (int(ys[t]) + n * py) // (n + 1)
            n += 1
        out.append((px, py))
    return out


def find_blobs(
    mask: NDArray[np.uint8],
    pixels_threshold: int = 10,
    area_threshold: int = 10,
    merge: bool = False,
    margin: int = 0,
    x_stride: int = 2,
    y_stride: int = 1,
    threshold: tuple[int, int] = (127, 255),
    invert: bool = False,
) -> list[Blob]:
    """``img.find_blobs([threshold], ...)`` on a GRAYSCALE image, ROI = whole image.

    Args:
        mask: (H, W) uint8 GRAYSCALE image (typically a 0/255 mask).
        pixels_threshold: keep components with at least this many pixels (before merging).
        area_threshold: keep components whose bounding box w*h is at least this (before merging).
        merge: merge blobs whose (margin-grown) bounding boxes strictly overlap.
        margin: grow the other box by this many pixels on each side for the overlap test.
        x_stride, y_stride: seed grid; row y seeds at x = (y % x_stride) + k * x_stride.
        threshold: inclusive (lo, hi) grayscale range of member pixels.
        invert: invert the threshold test.

    Returns:
        Blobs in the firmware's output order.
    """
    g = np.asarray(mask)
    if g.ndim != 2 or g.dtype != np.uint8:
        raise ValueError(f"expected an (H, W) uint8 GRAYSCALE image, got {g.dtype} {g.shape}")
    if x_stride < 1 or y_stride < 1:
        raise ValueError("x_stride and y_stride must be >= 1")
    H, W = g.shape
    lo, hi = int(threshold[0]), int(threshold[1])
    member = ((g >= lo) & (g <= hi)) ^ bool(invert)
    if not member.any():
        return []
    m8 = member.view(np.uint8)
    _, labels, stats, _ = cv2.connectedComponentsWithStats(m8, connectivity=4, ltype=cv2.CV_32S)

    # Seeds: which components are found, in raster order of their first seed.
    seed = np.zeros((H, W), dtype=bool)
    for y in range(0, H, y_stride):
        seed[y, (y % x_stride) :: x_stride] = True
    seed &= member
    seed_flat = np.flatnonzero(seed)
    if seed_flat.size == 0:
        return []
    seed_lab = labels.ravel()[seed_flat]
    uniq, first = np.unique(seed_lab, return_index=True)
    found = uniq[np.argsort(first)]
    first_seed = dict(zip(uniq.tolist(), seed_flat[first].tolist()))

    # Pre-merge filter on box area and pixel count.
    bw, bh, bp = stats[found, cv2.CC_STAT_WIDTH], stats[found, cv2.CC_STAT_HEIGHT], stats[found, cv2.CC_STAT_AREA]
    kept = found[(bw.astype(np.int64) * bh >= area_threshold) & (bp >= pixels_threshold)]
    if kept.size == 0:
        return []

    # Horizontal runs (raster order), their labels and per-run integer sums.
    padded = np.zeros((H, W + 2), dtype=np.int8)
    padded[:, 1:-1] = m8
    d = np.diff(padded, axis=1)
    ry, rl = np.nonzero(d == 1)
    _, re = np.nonzero(d == -1)
    rr = re - 1
    ry, rl, rr = ry.astype(np.int64), rl.astype(np.int64), rr.astype(np.int64)
    rlab = labels[ry, rl]
    cnt = rr - rl + 1
    s1 = (rl + rr) * cnt // 2
    s2 = (rr * (rr + 1) * (2 * rr + 1) - rl * (rl - 1) * (2 * rl - 1)) // 6

    nlab = stats.shape[0]

    def by_label(v: NDArray[np.int64]) -> NDArray[np.int64]:
        return np.bincount(rlab, weights=v.astype(np.float64), minlength=nlab).astype(np.int64)

    sum_x, sum_y = by_label(s1), by_label(ry * cnt)
    sum_xx, sum_xy, sum_yy = by_label(s2), by_label(ry * s1), by_label(ry * ry * cnt)

    # Run adjacency (overlapping runs in the rows above / below) for the span order.
    key_l = ry * (W + 1) + rl
    key_r = ry * (W + 1) + rr
    a0 = np.searchsorted(key_r, (ry - 1) * (W + 1) + rl, "left")
    a1 = np.searchsorted(key_l, (ry - 1) * (W + 1) + rr, "right")
    b0 = np.searchsorted(key_r, (ry + 1) * (W + 1) + rl, "left")
    b1 = np.searchsorted(key_l, (ry + 1) * (W + 1) + rr, "right")
    visited = np.zeros(ry.size, dtype=bool)
    nonmember = _NonMember(m8)
    rl_l, rr_l, ry_l = rl.tolist(), rr.tolist(), ry.tolist()
    above = [list(range(x0, x1)) for x0, x1 in zip(a0.tolist(), a1.tolist())]
    below = [list(range(x0, x1)) for x0, x1 in zip(b0.tolist(), b1.tolist())]

    blobs: list[_Raw] = []
    for lab_id in kept.tolist():
        sflat = first_seed[lab_id]
        sy, sx = divmod(sflat, W)
        start = int(np.searchsorted(key_l, sy * (W + 1) + sx, "right") - 1)
        order, perimeter = _flood_fill(start, above, below, rl_l, rr_l, ry_l, visited, nonmember, H)
        oi = np.asarray(order)
        corners = _corners(rl[oi], rr[oi], ry[oi], W - 1, H - 1)
        n = int(stats[lab_id, cv2.CC_STAT_AREA])
        cxs, cys = int(sum_x[lab_id]), int(sum_y[lab_id])
        b_mx = _div(f32(float(cxs)), f32(float(n)))
        b_my = _div(f32(float(cys)), f32(float(n)))
        mx, my = int(np.rint(b_mx)), int(np.rint(b_my))
        sa = _wrap32(int(sum_xx[lab_id]) - 2 * mx * cxs + n * mx * mx)
        sb = _wrap32(int(sum_xy[lab_id]) - (mx * cys + my * cxs) + n * mx * my)
        sc = _wrap32(int(sum_yy[lab_id]) - 2 * my * cys + n * my * my)
        rotation = _div(_fast_atan2f(f32(2.0 * sb), f32(float(sa - sc))), 2.0) if sa != sc else 0.0
        roundness = _calc_roundness(f32(float(sa)), f32(float(sb)), f32(float(sc)))
        fn = f32(float(n))
        blobs.append(
            _Raw(
                x=int(stats[lab_id, cv2.CC_STAT_LEFT]),
                y=int(stats[lab_id, cv2.CC_STAT_TOP]),
                w=int(stats[lab_id, cv2.CC_STAT_WIDTH]),
                h=int(stats[lab_id, cv2.CC_STAT_HEIGHT]),
                pixels=n,
                perimeter=perimeter,
                code=1,
                count=1,
                corners=corners,
                cxf=b_mx,
                cyf=b_my,
                rotation=rotation,
                roundness=roundness,
                cx_acc=_mul(b_mx, fn),
                cy_acc=_mul(b_my, fn),
                rot_acc_x=_mul(_cosf(rotation), fn),
                rot_acc_y=_mul(_sinf(rotation), fn),
                round_acc=_mul(roundness, fn),
            )
        )

    if merge:
        blobs = _merge(blobs, int(margin))
    return [_finish(b) for b in blobs]


def _overlap(a: _Raw, x: int, y: int, w: int, h: int) -> bool:
    return a.x < x + w and a.y < y + h and x < a.x + a.w and y < a.y + a.h


def _sat16(v: int) -> int:
    return max(-32768, min(32767, v))


def _usat15(v: int) -> int:
    return max(0, min(32767, v))


def _merge(blobs: list[_Raw], margin: int) -> list[_Raw]:
    """The firmware's merge passes (strict overlap with the other box grown by margin)."""
    out = blobs
    while True:
        merged_any = False
        result: list[_Raw] = []
        while out:
            cur = out.pop(0)
            rest: list[_Raw] = []
            for other in out:
                tx, ty = _sat16(other.x - margin), _sat16(other.y - margin)
                tw, th = _usat15(other.w + 2 * margin), _usat15(other.h + 2 * margin)
                if _overlap(cur, tx, ty, tw, th):
                    for i in range(_N_CORNERS):
                        z_dst = _corner_z(cur.corners[i][0], cur.corners[i][1], i)
                        # The firmware multiplies the source's y by cos_table too.
                        ox, oy = other.corners[i]
                        z_src = _fma(float(ox), _COS[i], _mul(float(oy), _COS[i]))
                        if z_src < z_dst:
                            cur.corners[i] = other.corners[i]
                    x0, y0 = min(cur.x, other.x), min(cur.y, other.y)
                    x1, y1 = max(cur.x + cur.w, other.x + other.w), max(cur.y + cur.h, other.y + other.h)
                    cur.x, cur.y, cur.w, cur.h = x0, y0, x1 - x0, y1 - y0
                    cur.pixels += other.pixels
                    cur.perimeter += other.perimeter
                    cur.code |= other.code
                    cur.count += other.count
                    cur.cx_acc = _add(cur.cx_acc, other.cx_acc)
                    cur.cy_acc = _add(cur.cy_acc, other.cy_acc)
                    cur.rot_acc_x = _add(cur.rot_acc_x, other.rot_acc_x)
                    cur.rot_acc_y = _add(cur.rot_acc_y, other.rot_acc_y)
                    cur.round_acc = _add(cur.round_acc, other.round_acc)
                    fn = f32(float(cur.pixels))
                    cur.cxf = _div(cur.cx_acc, fn)
                    cur.cyf = _div(cur.cy_acc, fn)
                    cur.rotation = _fast_atan2f(_div(cur.rot_acc_y, fn), _div(cur.rot_acc_x, fn))
                    cur.roundness = _div(cur.round_acc, fn)
                    merged_any = True
                else:
                    rest.append(other)
            out = rest
            result.append(cur)
        out = result
        if not merged_any:
            return out


def _finish(b: _Raw) -> Blob:
    """Apply the ``py_image.c`` method formulas."""
    area = b.w * b.h
    min_corners = _min_area_rectangle(b.corners)
    per = f32(float(b.perimeter))
    four_pi_n = _mul(_mul(4.0, _PI), f32(float(b.pixels)))
    compactness = _div(four_pi_n, _mul(per, per)) if b.perimeter else 0.0
    return Blob(
        x=b.x,
        y=b.y,
        w=b.w,
        h=b.h,
        pixels=b.pixels,
        cx=int(np.rint(b.cxf)),
        cy=int(np.rint(b.cyf)),
        cxf=b.cxf,
        cyf=b.cyf,
        rotation=b.rotation,
        roundness=b.roundness,
        elongation=_add(1.0, -b.roundness),
        density=_div(f32(float(b.pixels)), f32(float(area))) if area else 0.0,
        compactness=compactness,
        solidity=_solidity(b.pixels, min_corners),
        perimeter=b.perimeter,
        code=b.code,
        count=b.count,
        area=area,
        corners=tuple(b.corners),
        min_corners=min_corners,
    )
