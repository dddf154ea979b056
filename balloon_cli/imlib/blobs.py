"""``img.find_blobs()`` on a GRAYSCALE mask, bit-exact with OpenMV 4.x firmware.

Host algorithm (all results identical to a literal replay of the firmware's flood fill):

* Components: one labelled ``cv2.floodFill`` (4-connectivity) per found component,
  started from the component's first seed (``x_stride``/``y_stride`` checkerboard) in
  raster order, which is also the firmware's blob order; the fill gives the pixel
  count and bounding box. More than 255 components fall back to
  ``cv2.connectedComponentsWithStats``.
* Horizontal runs of the whole mask (one ``findNonZero``), grouped per kept blob;
  integer moments and the perimeter are vectorised over all runs of all blobs.
* Only the 20 "corner" extreme points and the perimeter depend on the fill's span
  order (tied extreme points are averaged with an integer running mean; a span is
  re-scanned after each child found below). With one run per row (the usual case
  after close/open) that order is known in closed form: the seed row, the rows above
  it upwards, then the rows below it downwards. Otherwise it is the depth-first
  pre-order of the run graph (``scipy.sparse.csgraph.depth_first_order``).
* The min-area rectangle is evaluated for all blobs at once; the float32 fused
  multiply-adds are exact (80-bit long double when available, else TwoSum).

All float fields are float32 computed as the Cortex-M7 does (with fused
multiply-adds where GCC contracts them). ``find_blobs`` is a pure function; the
module memoises only constant tables and per-edge angles.

When the compiled kernel ``balloon_cli._native.blobs_native`` is built (and current),
``find_blobs`` runs it instead: the same flood fill replayed pixel by pixel in C with
the same float32 operations (``fmaf`` where this module fuses), giving identical
``Blob`` lists (``tests/imlib/test_blobs_native.py``). ``_find_blobs_py`` is this
module's own implementation, used otherwise (and with ``BALLOON_NATIVE=0``).
"""

from __future__ import annotations

import math
import operator
from dataclasses import dataclass, replace
from functools import lru_cache
from typing import Collection, Sequence

import cv2
import numpy as np
from numpy.typing import NDArray

from balloon_cli._native import native as _native

from ._f32 import f32, fma_f32, fma_f32_scalar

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
    return _point_rotate_cs(x, y, _cosf(r), _sinf(r), cx, cy)


def _point_rotate_cs(x: int, y: int, c: float, s: float, cx: int, cy: int) -> tuple[int, int]:
    """:func:`_point_rotate` with ``cosf(r)``, ``sinf(r)`` given."""
    x -= cx
    y -= cy
    nx = _add(_fma(float(x), c, -_mul(float(y), s)), float(cx))
    ny = _add(_fma(float(x), s, _mul(float(y), c)), float(cy))
    return int(nx), int(ny)


# x87 80-bit long double (64-bit significand): an integer offset (|v| < 2**12) times a
# float32 cos/sin, minus a float32, is exact there, so one rounding to float32 is a
# correctly rounded fused multiply-add. This needs |cos|, |sin| to be 0 or >= 2**-26:
# for edges with |dx|, |dy| < 2**11, fast_atan2f returns 0, +-pi (float32, sin ~ 8.7e-8)
# or angles >= atan(1/2047) away from every multiple of pi/2 (tested in test_fast_paths).
_LD_EXACT = np.finfo(np.longdouble).nmant >= 63


def _rotate_many(px: NDArray[np.float64], py: NDArray[np.float64], c: NDArray[np.float64], s: NDArray[np.float64],
                 cx: NDArray[np.float64], cy: NDArray[np.float64], small: bool = False
                 ) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Vectorised :func:`_point_rotate` (px, py already relative to the centre).

    ``small=True`` promises integer |px|, |py| < 2**12 (enables the long double path).
    """
    ys = (py * s).astype(np.float32)
    yc = (py * c).astype(np.float32)
    if small and _LD_EXACT:
        pl = px.astype(np.longdouble)
        fx = (pl * c - ys).astype(np.float32)
        fy = (pl * s + yc).astype(np.float32)
    else:
        fx = fma_f32(px, c, -ys.astype(np.float64))
        fy = fma_f32(px, s, yc.astype(np.float64))
    nx = (fx.astype(np.float64) + cx).astype(np.float32)
    ny = (fy.astype(np.float64) + cy).astype(np.float32)
    return np.trunc(nx).astype(np.int64), np.trunc(ny).astype(np.int64)


@lru_cache(maxsize=1 << 16)
def _edge_rotation(dy: int, dx: int) -> tuple[float, float, float, float, float]:
    """-fast_atan2f of an edge and the cosf/sinf of that angle and of its negation (memoised)."""
    r = -_fast_atan2f(float(dy), float(dx))
    return r, _cosf(r), _sinf(r), _cosf(-r), _sinf(-r)


@lru_cache(maxsize=1 << 16)
def _edge_rotation_cols(dy: int, dx: int) -> tuple[float, float, float, float, float, float]:
    """(c, s, -c, c', s', -c') of :func:`_edge_rotation` (c' and s' of the negated angle)."""
    _, c, s, cb, sb = _edge_rotation(dy, dx)
    return c, s, -c, cb, sb, -cb


_NEXT_IDX = (np.arange(_N_CORNERS)[:, None] + np.arange(1, _N_CORNERS)[None, :]) % _N_CORNERS  # (i + j + 1) % n


def _min_area_rectangle(corners: Sequence[tuple[int, int]]) -> tuple[tuple[int, int], ...]:
    """``point_min_area_rectangle`` over the 20 corners (the 20 x 19 rotations vectorised)."""
    n = len(corners)
    pts = np.asarray(corners, dtype=np.int64)
    if n == _N_CORNERS:
        idx = _NEXT_IDX
    else:
        idx = (np.arange(n)[:, None] + np.arange(1, n)[None, :]) % n
    rot = [_edge_rotation(b[1] - a[1], b[0] - a[0]) for a, b in zip(corners, corners[1:] + corners[:1])]
    cs = np.array([(e[1], e[2]) for e in rot], dtype=np.float64)
    c = cs[:, 0:1]
    s = cs[:, 1:2]
    centre = pts[:, None, :]
    rel = (pts[idx] - centre).astype(np.float64)
    rx, ry = _rotate_many(rel[..., 0], rel[..., 1], c, s, centre[..., 0].astype(np.float64), centre[..., 1].astype(np.float64))
    minx = np.minimum(rx.min(axis=1), pts[:, 0])
    maxx = np.maximum(rx.max(axis=1), pts[:, 0])
    miny = np.minimum(ry.min(axis=1), pts[:, 1])
    maxy = np.maximum(ry.max(axis=1), pts[:, 1])
    area = (maxx - minx + 1) * (maxy - miny + 1)
    i = int(np.argmin(area))  # first minimum, as the strict "<" in the C loop
    x0, x1, y0, y1 = int(minx[i]), int(maxx[i]), int(miny[i]), int(maxy[i])
    cx, cy = corners[i]
    cb, sb = rot[i][3], rot[i][4]
    return tuple(_point_rotate_cs(bx, by, cb, sb, cx, cy) for bx, by in ((x0, y0), (x1, y0), (x1, y1), (x0, y1)))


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


_COS_A = np.array(_COS, dtype=np.float64)[:, None]
_SIN_A = np.array(_SIN, dtype=np.float64)[:, None]
# Which span coordinate each angle's extreme point uses: 0 = left end, 1 = integer mid, 2 = right end.
_SEL = np.array([0 if c > 0 else (1 if c == 0 else 2) for c in _COS], dtype=np.intp)
# Flood fills with distinct labels in one uint8 mask: at most 255 components, then connectedComponents.
_MAX_FLOOD_LABELS = 255
# Optional computation groups of _measure_all and the Blob fields that need each one.
_ALL_GROUPS = frozenset({"perimeter", "corners", "rotation", "roundness"})
_GROUP_FIELDS = {
    "perimeter": ("perimeter", "compactness"),
    "corners": ("corners", "min_corners", "solidity"),
    "rotation": ("rotation",),
    "roundness": ("roundness", "elongation"),
}


@lru_cache(maxsize=64)
def _init_corners(x_max: int, y_max: int) -> tuple[tuple[tuple[int, int], ...], tuple[float, ...]]:
    """The firmware's initial corner of each angle (``IM_CLAMP(max * sign(t), 0, max)``) and its z."""
    pts = tuple((x_max if not c < 0 else 0, y_max if not s < 0 else 0) for c, s in zip(_COS, _SIN))
    return pts, tuple(_corner_z(px, py, i) for i, (px, py) in enumerate(pts))


@lru_cache(maxsize=16)
def _seed_pattern(h: int, w: int, x_stride: int, y_stride: int) -> NDArray[np.uint8]:
    """255 at the seed pixels of the scan: rows ``0, y_stride, ...``; x = (y % x_stride) + k * x_stride."""
    seed = np.zeros((h, w), dtype=np.uint8)
    for y in range(0, h, y_stride):
        seed[y, (y % x_stride) :: x_stride] = 255
    seed.setflags(write=False)
    return seed


def _member_mask(g: NDArray[np.uint8], lo: int, hi: int, invert: bool) -> NDArray[np.uint8]:
    """uint8 mask, 255 where ``lo <= g <= hi`` (xor ``invert``), else 0."""
    if 0 <= lo <= 255 and 0 <= hi <= 255:
        m = cv2.inRange(g, lo, hi)
    else:
        m = (((g >= lo) & (g <= hi)).view(np.uint8) * np.uint8(255)).astype(np.uint8)
    return cv2.bitwise_not(m) if invert else m


def _flood_components(member: NDArray[np.uint8], pts: NDArray[np.intc]):
    """Components in firmware order via one labelled ``cv2.floodFill`` per found component.

    A component is found from its first seed in raster order; the next component's
    first seed is the next seed that no earlier fill reached.

    Returns:
        (label image (H, W) uint8, list of (label, seed_x, seed_y, pixels, x, y, w, h)),
        or None if there are more components than labels.
    """
    h, w = member.shape
    fill = np.zeros((h + 2, w + 2), dtype=np.uint8)
    flat = fill.reshape(-1)
    fidx = (pts[:, 1] + 1) * (w + 2) + pts[:, 0] + 1
    k = pts.shape[0]
    comps = []
    i = 0
    label = 0
    while True:
        label += 1
        if label > _MAX_FLOOD_LABELS:
            return None
        sx, sy = int(pts[i, 0]), int(pts[i, 1])
        area, _, _, rect = cv2.floodFill(member, fill, (sx, sy), 0, 0, 0, 4 | cv2.FLOODFILL_MASK_ONLY | (label << 8))
        comps.append((label, sx, sy, int(area), int(rect[0]), int(rect[1]), int(rect[2]), int(rect[3])))
        # Next seed (raster order) that no fill reached: look a little ahead, then at the rest.
        nxt = -1
        for lo, hi in ((i + 1, i + 33), (i + 33, k)):
            if lo >= k:
                break
            free = np.flatnonzero(flat[fidx[lo:hi]] == 0)
            if free.size:
                nxt = lo + int(free[0])
                break
        if nxt < 0:
            return fill[1:-1, 1:-1], comps
        i = nxt


def _cc_components(member: NDArray[np.uint8], pts: NDArray[np.intc]):
    """Same as :func:`_flood_components` with ``cv2.connectedComponentsWithStats`` (any count)."""
    _, labels, stats, _ = cv2.connectedComponentsWithStats(member, connectivity=4, ltype=cv2.CV_32S)
    w = member.shape[1]
    seed_flat = pts[:, 1].astype(np.int64) * w + pts[:, 0]
    seed_lab = labels.reshape(-1)[seed_flat]
    uniq, first = np.unique(seed_lab, return_index=True)
    order = np.argsort(first, kind="stable")
    comps = []
    for lab_id, fi in zip(uniq[order].tolist(), first[order].tolist()):
        st = stats[lab_id]
        comps.append((lab_id, int(pts[fi, 0]), int(pts[fi, 1]), int(st[cv2.CC_STAT_AREA]), int(st[cv2.CC_STAT_LEFT]),
                      int(st[cv2.CC_STAT_TOP]), int(st[cv2.CC_STAT_WIDTH]), int(st[cv2.CC_STAT_HEIGHT])))
    return labels, comps


def _span_order(ry: NDArray[np.int64], rl: NDArray[np.int64], rr: NDArray[np.int64], w: int, start: int
                ) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """DFS pre-order and parents of the firmware's scan-line flood fill on one component's runs.

    A span's children are the unvisited overlapping runs of the row above (in x
    order), then of the row below, depth first. Runs are in raster order, so
    "above in x order, then below in x order" is ascending run index, and
    ``scipy.sparse.csgraph.depth_first_order`` (a true recursive-order DFS that
    scans neighbours in stored order) gives exactly that pre-order.

    Returns:
        (run indices in fill order, parent run of every run; the start's is negative).
    """
    n = ry.shape[0]
    key_l = ry * (w + 1) + rl
    key_r = ry * (w + 1) + rr
    a0 = np.searchsorted(key_r, (ry - 1) * (w + 1) + rl, "left")
    a1 = np.searchsorted(key_l, (ry - 1) * (w + 1) + rr, "right")
    b0 = np.searchsorted(key_r, (ry + 1) * (w + 1) + rl, "left")
    b1 = np.searchsorted(key_l, (ry + 1) * (w + 1) + rr, "right")
    na = a1 - a0
    deg = na + (b1 - b0)
    indptr = np.zeros(n + 1, dtype=np.int64)
    np.cumsum(deg, out=indptr[1:])
    total = int(indptr[-1])
    # Neighbour t of run j: a0[j] + t for t < na[j], then b0[j] + (t - na[j]).
    owner = np.repeat(np.arange(n), deg)
    t = np.arange(total) - indptr[owner]
    indices = np.where(t < na[owner], a0[owner] + t, b0[owner] + (t - na[owner]))
    # scipy.sparse costs ~200 ms to import, and only this pure path (no compiled kernel)
    # needs it: imported here, not with the module.
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import depth_first_order

    graph = csr_matrix((np.ones(total, dtype=np.float64), indices.astype(np.int32), indptr.astype(np.int32)), shape=(n, n))
    order, pred = depth_first_order(graph, start, directed=True, return_predecessors=True)
    return order.astype(np.int64), pred.astype(np.int64)


@lru_cache(maxsize=16)
def _ys_table(h: int) -> NDArray[np.float64]:
    """float32(y * sin_table[i]) for every row y < h: (20, h), as float64."""
    return (np.arange(h, dtype=np.float64)[None, :] * _SIN_A).astype(np.float32).astype(np.float64)


def _corner_sets(rl, rr, ry, rb, s1, width, rank, starts, nk: int, img_w: int, img_h: int,
                 counts_l: list[int] | None = None, single_seed: list[tuple[int, int, int] | None] | None = None
                 ) -> list[list[tuple[int, int]]]:
    """The 20 extreme points of every blob: the minimum of x*cos + y*sin (float32, as the
    firmware) over the spans' chosen ends; ties are averaged in fill order (``rank``).

    ``single_seed[b]`` = (first run, top row, seed row) for a blob with one run per row
    (its ties at 0 and 180 degrees are then resolved from lists), else None.
    """
    nruns = ry.shape[0]
    ends = np.empty((3, nruns), dtype=np.int64)
    ends[0] = rl
    np.floor_divide(s1, width, out=ends[1])
    ends[2] = rr
    xs = ends[_SEL]
    z = (xs * _COS_A + _ys_table(img_h)[:, ry]).astype(np.float32)
    zmin = np.minimum.reduceat(z, starts, axis=1)
    ties = z == (zmin[:, rb] if nk > 1 else zmin)
    nties = np.add.reduceat(ties.view(np.uint8), starts, axis=1, dtype=np.int64)
    last = np.maximum.reduceat(np.where(ties, np.arange(nruns), -1), starts, axis=1)
    one_x = xs.reshape(-1)[last + (np.arange(_N_CORNERS) * nruns)[:, None]].tolist()
    one_y = ry[last].tolist()
    zmin_l, nties_l = zmin.tolist(), nties.tolist()
    init, z0 = _init_corners(img_w - 1, img_h - 1)

    corner_sets: list[list[tuple[int, int]]] = [[] for _ in range(nk)]
    multi: list[tuple[int, int]] = []  # (angle, blob) whose ties must be replayed in fill order
    for i in range(_N_CORNERS):
        zr, nr, oxr, oyr, zi0 = zmin_l[i], nties_l[i], one_x[i], one_y[i], z0[i]
        for b in range(nk):
            zi = zr[b]
            if zi0 < zi:
                corner_sets[b].append(init[i])
            elif zi0 > zi and nr[b] == 1:
                corner_sets[b].append((oxr[b], oyr[b]))
            else:
                corner_sets[b].append(None)  # type: ignore[arg-type]
                multi.append((i, b))
    if not multi:
        return corner_sets
    rl_l, rr_l = (rl.tolist(), rr.tolist()) if single_seed is not None else ([], [])
    # Ties to replay: (angle, blob) -> the tied ends in fill order.
    groups: dict[tuple[int, int], tuple[list[int], list[int]]] = {}
    generic = []
    for i, b in multi:
        seeds = single_seed[b] if single_seed is not None else None
        if seeds is not None and i in (0, 10):
            # One run per row, angle 0 / 180: z is exactly l / -r, the fill order is the
            # seed row, the rows above it upwards, then the rows below it downwards.
            st, y0, s_row = seeds
            ends_l = (rl_l if i == 0 else rr_l)[st : st + counts_l[b]]
            m = round(zmin_l[i][b]) if i == 0 else -round(zmin_l[i][b])
            rows = [j for j, v in enumerate(ends_l) if v == m]
            k = s_row - y0
            order = [j for j in reversed(rows) if j <= k] + [j for j in rows if j > k]
            groups[(i, b)] = ([m] * len(order), [y0 + j for j in order])
        else:
            generic.append((i, b))
    if generic:
        mask = np.zeros((_N_CORNERS, nk), dtype=bool)
        for i, b in generic:
            mask[i, b] = True
        ai, ri = np.nonzero(ties & mask[:, rb])
        o = np.lexsort((rank[ri], rb[ri], ai))
        ai, ri = ai[o], ri[o]
        tx_all = xs[ai, ri].tolist()
        ty_all = ry[ri].tolist()
        grp = (ai * nk + rb[ri]).tolist()
        pos = 0
        total = len(grp)
        for i, b in generic:  # same (angle, blob) order as the lexsort
            key = i * nk + b
            end = pos
            while end < total and grp[end] == key:
                end += 1
            groups[(i, b)] = (tx_all[pos:end], ty_all[pos:end])
            pos = end
    for (i, b), (txs, tys) in groups.items():
        if z0[i] == zmin_l[i][b]:
            px, py = init[i]
            k = 0
        else:
            px, py = txs[0], tys[0]
            k = 1
        n = 1
        for tx, ty in zip(txs[k:], tys[k:]):
            n += 1
            if tx != px:
                px += (tx - px) // n
            if ty != py:
                py += (ty - py) // n
        corner_sets[b][i] = (px, py)
    return corner_sets


def _row_integral(member: NDArray[np.uint8]) -> NDArray[np.int32]:
    """``cv2.integral`` (H + 1, W + 1) of a 0/255 mask (values are 255 x counts)."""
    return cv2.integral(member, sdepth=cv2.CV_32S)


def _members(integ: NDArray[np.int32], yy: NDArray[np.int64], a: NDArray[np.int64], b1: NDArray[np.int64]
             ) -> NDArray[np.int64]:
    """Member pixels in row yy, columns a .. b1 - 1, from :func:`_row_integral`."""
    y1 = yy + 1
    return (integ[y1, b1].astype(np.int64) - integ[yy, b1] - integ[y1, a] + integ[yy, a]) // 255


def _measure_all(member: NDArray[np.uint8], labels: NDArray[np.integer], n_labels: int,
                 kept: list[tuple[int, int, int, int, int, int, int, int]], need: frozenset[str] = frozenset()
                 ) -> list[_Raw]:
    """Every pre-merge field of the kept components, vectorised over all their runs.

    ``need`` holds the optional groups to compute (all of them by default):
    ``"perimeter"``, ``"corners"``, ``"rotation"``, ``"roundness"``.
    """
    need = need or _ALL_GROUPS
    want_perimeter = "perimeter" in need
    want_corners = "corners" in need
    img_h, img_w = member.shape
    nk = len(kept)
    karr = np.array(kept, dtype=np.int64)
    kl, ky, kh = karr[:, 0], karr[:, 5], karr[:, 7]

    # Horizontal runs of the whole mask (raster order), restricted to kept components.
    pad = cv2.copyMakeBorder(member, 0, 0, 1, 1, cv2.BORDER_CONSTANT, value=0)
    trans = cv2.findNonZero(cv2.bitwise_xor(pad[:, 1:], pad[:, :-1])).reshape(-1, 2).astype(np.int64)
    ry = trans[0::2, 1]
    rl = trans[0::2, 0]
    rr = trans[1::2, 0] - 1
    bmap = np.full(n_labels, -1, dtype=np.int64)
    bmap[kl] = np.arange(nk)
    rb = bmap[labels[ry, rl]]
    if nk > 1 or int(rb.min()) < 0:
        sel = np.flatnonzero(rb >= 0)
        sel = sel[np.argsort(rb[sel], kind="stable")]  # grouped by blob, raster order inside
        ry, rl, rr, rb = ry[sel], rl[sel], rr[sel], rb[sel]
    nruns = ry.shape[0]
    counts_l = np.bincount(rb, minlength=nk).tolist()
    starts_l = [0] * nk
    for b in range(1, nk):
        starts_l[b] = starts_l[b - 1] + counts_l[b - 1]
    starts = np.array(starts_l, dtype=np.intp)
    width = rr - rl + 1

    # Span (flood-fill) order. One run per row: the fill climbs from the seed row to
    # the top, then descends, so each run below the seed row has one child below.
    s_row = karr[:, 2][rb]
    if want_corners:
        rank = np.where(ry <= s_row, s_row - ry, ry - ky[rb])
    if want_perimeter:
        nb = ((ry >= s_row) & (ry < (ky + kh - 1)[rb])).astype(np.int64)
        top_left = rl.copy()
    for b in range(nk):
        st, cnt = starts_l[b], counts_l[b]
        _, sx, sy, _, _, y0, _, h = kept[b]
        if cnt == h or not (want_corners or want_perimeter):
            if want_perimeter and cnt == h and sy > y0:
                j = st + sy - y0
                top_left[j] = max(int(rl[j - 1]), int(rl[j])) + 1
            continue
        seg = slice(st, st + cnt)
        sry, srl, srr = ry[seg], rl[seg], rr[seg]
        start = int(np.searchsorted(sry * (img_w + 1) + srl, sy * (img_w + 1) + sx, "right") - 1)
        order, pred = _span_order(sry, srl, srr, img_w, start)
        if want_corners:
            rk = np.empty(cnt, dtype=np.int64)
            rk[order] = np.arange(order.shape[0])
            rank[seg] = rk
        if want_perimeter:
            child = order[1:]
            parent = pred[child]
            down = sry[child] == sry[parent] + 1
            last_above = np.full(cnt, -1, dtype=np.int64)
            np.maximum.at(last_above, parent[~down], srl[child[~down]])
            nb[seg] = np.bincount(parent[down], minlength=cnt)
            top_left[seg] = np.where(last_above >= 0, np.maximum(last_above, srl) + 1, srl)

    # Per-run sums, reduced per blob in one call: perimeter, x, y, xx, xy, yy.
    terms = np.empty((6, nruns), dtype=np.int64)
    s1 = terms[1]
    np.multiply(rl + rr, width, out=s1)
    s1 //= 2
    np.multiply(ry, width, out=terms[2])
    np.subtract(rr * (rr + 1) * (2 * rr + 1), rl * (rl - 1) * (2 * rl - 1), out=terms[3])
    terms[3] //= 6
    np.multiply(ry, s1, out=terms[4])
    np.multiply(ry, terms[2], out=terms[5])
    if want_perimeter:
        # +2 per span, non-member pixels above (again for every child found below, from
        # top_left) and below, excluding the span ends; the width on the top / bottom row.
        # Member pixels next to a span belong to its blob; with one run per row they are
        # the overlap with the previous / next run of the blob.
        lo = rl + 1
        hi = rr - 1
        cnt_in = np.maximum(rr - lo, 0)
        ov_up = np.zeros(nruns, dtype=np.int64)
        ov_dn = np.zeros(nruns, dtype=np.int64)
        if nruns > 1:
            ov = np.maximum(np.minimum(hi[1:], rr[:-1]) - np.maximum(lo[1:], rl[:-1]) + 1, 0)
            ov_up[1:] = ov
            ov_dn[:-1] = np.maximum(np.minimum(hi[:-1], rr[1:]) - np.maximum(lo[:-1], rl[1:]) + 1, 0)
            ov_up[starts] = 0
            ov_dn[starts[1:] - 1] = 0
            ov_dn[-1] = 0
        nm_above = cnt_in - ov_up
        nm_below = cnt_in - ov_dn
        nm_again = nm_above.copy()
        integ = None
        for b in range(nk):
            st, cnt = starts_l[b], counts_l[b]
            _, _, sy, _, _, y0, _, h = kept[b]
            if cnt == h:
                if sy > y0:  # the seed span re-scans the row above from top_left
                    j = st + sy - y0
                    lo2, h2 = int(top_left[j]), int(hi[j])
                    c2 = h2 - lo2 + 1
                    ov2 = max(min(h2, int(rr[j - 1])) - max(lo2, int(rl[j - 1])) + 1, 0)
                    nm_again[j] = c2 - ov2 if c2 > 0 else 0
                continue
            # Several runs per row: count member pixels from an integral image.
            seg = slice(st, st + cnt)
            if integ is None:
                integ = _row_integral(member)
            pos = cnt_in[seg] > 0
            sry, slo, srr = ry[seg], lo[seg], rr[seg]
            nm_above[seg] = cnt_in[seg] - np.where(pos, _members(integ, np.maximum(sry - 1, 0), slo, srr), 0)
            nm_below[seg] = cnt_in[seg] - np.where(pos, _members(integ, np.minimum(sry + 1, img_h - 1), slo, srr), 0)
            stl = top_left[seg]
            late = np.flatnonzero(stl > slo)
            again = nm_above[seg].copy()
            if late.size:
                lo2 = stl[late]
                c2 = srr[late] - lo2
                again[late] = np.where(c2 > 0, c2 - _members(integ, np.maximum(sry[late] - 1, 0), lo2, srr[late]), 0)
            nm_again[seg] = again
        top = nm_above + nb * nm_again
        bottom = nm_below
        if int(ry.min()) == 0 or int(ry.max()) == img_h - 1:
            top = np.where(ry == 0, (1 + nb) * width, top)
            bottom = np.where(ry == img_h - 1, width, bottom)
        np.add(top, bottom, out=terms[0])
        terms[0] += 2
    else:
        terms[0] = 0
    seg_sums = np.add.reduceat(terms, starts, axis=1).T.tolist()

    corner_sets: list[list[tuple[int, int]] | None] = [None] * nk
    if want_corners:
        single_seed = [(starts_l[b], kept[b][5], kept[b][2]) if counts_l[b] == kept[b][7] else None for b in range(nk)]
        corner_sets = _corner_sets(rl, rr, ry, rb, s1, width, rank, starts, nk, img_w, img_h, counts_l, single_seed)

    out: list[_Raw] = []
    for b in range(nk):
        perimeter, cxs, cys, sxx, sxy, syy = seg_sums[b]
        _, _, _, n, x0, y0, bw, bh = kept[b]
        fn = f32(float(n))
        b_mx = _div(f32(float(cxs)), fn)
        b_my = _div(f32(float(cys)), fn)
        mx, my = round(b_mx), round(b_my)
        sa = _wrap32(sxx - 2 * mx * cxs + n * mx * mx)
        sb = _wrap32(sxy - (mx * cys + my * cxs) + n * mx * my)
        sc = _wrap32(syy - 2 * my * cys + n * my * my)
        if "rotation" in need:
            rotation = _div(_fast_atan2f(f32(2.0 * sb), f32(float(sa - sc))), 2.0) if sa != sc else 0.0
        else:
            rotation = 0.0
        roundness = _calc_roundness(f32(float(sa)), f32(float(sb)), f32(float(sc))) if "roundness" in need else 0.0
        out.append(_Raw(
            x=x0, y=y0, w=bw, h=bh, pixels=n, perimeter=perimeter, code=1, count=1, corners=corner_sets[b],
            cxf=b_mx, cyf=b_my, rotation=rotation, roundness=roundness,
            cx_acc=_mul(b_mx, fn), cy_acc=_mul(b_my, fn),
            rot_acc_x=_mul(_cosf(rotation), fn), rot_acc_y=_mul(_sinf(rotation), fn),
            round_acc=_mul(roundness, fn),
        ))
    return out


_BLOB_FIELDS = frozenset(Blob.__dataclass_fields__)


def _needed_groups(fields: Collection[str] | None) -> frozenset[str]:
    if fields is None:
        return _ALL_GROUPS
    if isinstance(fields, str):
        fields = (fields,)
    unknown = set(fields) - _BLOB_FIELDS
    if unknown:
        raise ValueError(f"unknown blob field(s) {sorted(unknown)}; valid: {sorted(_BLOB_FIELDS)}")
    return frozenset(g for g, names in _GROUP_FIELDS.items() if set(names) & set(fields))


def _checked(mask: NDArray[np.uint8], x_stride: int, y_stride: int,
             fields: Collection[str] | None) -> tuple[frozenset[str], NDArray[np.uint8]]:
    """The field groups asked for and the mask as an array, or ValueError."""
    need = _needed_groups(fields)
    g = np.asarray(mask)
    if g.ndim != 2 or g.dtype != np.uint8:
        raise ValueError(f"expected an (H, W) uint8 GRAYSCALE image, got {g.dtype} {g.shape}")
    if x_stride < 1 or y_stride < 1:
        raise ValueError("x_stride and y_stride must be >= 1")
    return need, g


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
    *,
    fields: Collection[str] | None = None,
    native: bool = True,
) -> list[Blob]:
    """``img.find_blobs([threshold], ...)`` on a GRAYSCALE image, ROI = whole image.

    A pure function of its arguments (the module only memoises constant tables and
    the per-edge angles of the min-area rectangle), so callers may cache results.

    Args:
        mask: (H, W) uint8 GRAYSCALE image (typically a 0/255 mask).
        pixels_threshold: keep components with at least this many pixels (before merging).
        area_threshold: keep components whose bounding box w*h is at least this (before merging).
        merge: merge blobs whose (margin-grown) bounding boxes strictly overlap.
        margin: grow the other box by this many pixels on each side for the overlap test.
        x_stride, y_stride: seed grid; row y seeds at x = (y % x_stride) + k * x_stride.
        threshold: inclusive (lo, hi) grayscale range of member pixels.
        invert: invert the threshold test.
        fields: optional names of the :class:`Blob` fields the caller reads. ``None``
            (default) computes every field exactly. Otherwise the costly groups nobody
            asked for are skipped and their fields hold placeholders: ``perimeter`` -1,
            ``compactness`` / ``rotation`` / ``roundness`` / ``elongation`` / ``solidity``
            NaN, ``corners`` / ``min_corners`` empty tuples. Requested fields (and all
            cheap ones: box, pixels, centroid, density, area, code, count) are exact.
            Groups: perimeter -> perimeter, compactness; corners -> corners,
            min_corners, solidity; rotation -> rotation; roundness -> roundness, elongation.
        native: use the compiled kernel when it is built (False: the pure Python twin;
            the results are the same).

    Returns:
        Blobs in the firmware's output order.

    Raises:
        ValueError: for a bad mask, stride or field name.
    """
    kernel = _native("blobs_native") if native else None
    if kernel is None:
        return _find_blobs_py(mask, pixels_threshold, area_threshold, merge, margin, x_stride, y_stride,
                              threshold, invert, fields=fields)
    need, g = _checked(mask, x_stride, y_stride, fields)
    if g.size == 0:
        return _find_blobs_py(mask, pixels_threshold, area_threshold, merge, margin, x_stride, y_stride,
                              threshold, invert, fields=fields)
    if not g.flags.c_contiguous:
        g = np.ascontiguousarray(g)
    # The kernel takes integers (and saturates huge ones, which gives the same results):
    # int() where _find_blobs_py uses int(), and for the two filters ("count >= t") the
    # smallest integer >= t.
    return kernel.find_blobs(
        g, at_least(pixels_threshold), at_least(area_threshold), bool(merge),
        margin if type(margin) is int else int(margin),
        x_stride if type(x_stride) is int else int(x_stride),
        y_stride if type(y_stride) is int else int(y_stride),
        int(threshold[0]), int(threshold[1]), bool(invert),
        _need_bits(kernel, need), Blob, plain_blob(kernel),
    )


#: A filter bound that no pixel count or box area reaches.
_BIG = 2**62


def at_least(t: object) -> int:
    """The smallest integer n with ``n >= t``."""
    if type(t) is int:
        return t
    try:
        return operator.index(t)
    except TypeError:
        pass
    try:
        return math.ceil(t)
    except OverflowError:  # +-inf
        return _BIG if t > 0 else -_BIG
    except ValueError:  # NaN: no count is >= NaN
        return _BIG


@lru_cache(maxsize=None)
def _need_bits(kernel, need: frozenset[str]) -> int:
    """The kernel's ``NEED_*`` bits of the groups in ``need``."""
    bits = {"corners": kernel.NEED_CORNERS, "perimeter": kernel.NEED_PERIMETER,
            "rotation": kernel.NEED_ROTATION, "roundness": kernel.NEED_ROUNDNESS}
    return sum(bits[g] for g in need)


@lru_cache(maxsize=None)
def plain_blob(kernel) -> bool:
    """True if the kernel may build :class:`Blob` objects by filling their ``__dict__``
    (the same objects as ``Blob(...)``: no ``__post_init__``, no slots, the kernel's fields)."""
    return (tuple(Blob.__dataclass_fields__) == tuple(kernel.FIELDS) and not hasattr(Blob, "__post_init__")
            and "__slots__" not in Blob.__dict__ and type(Blob).__call__ is type.__call__)


def _placeholder_changes(need: frozenset[str]) -> dict[str, object]:
    """The placeholder values of the fields of the groups outside ``need``."""
    nan = math.nan
    changes: dict[str, object] = {}
    if "corners" not in need:
        changes.update(corners=(), min_corners=(), solidity=nan)
    if "perimeter" not in need:
        changes.update(perimeter=-1, compactness=nan)
    if "rotation" not in need:
        changes.update(rotation=nan)
    if "roundness" not in need:
        changes.update(roundness=nan, elongation=nan)
    return changes


def _find_blobs_py(
    mask: NDArray[np.uint8],
    pixels_threshold: int = 10,
    area_threshold: int = 10,
    merge: bool = False,
    margin: int = 0,
    x_stride: int = 2,
    y_stride: int = 1,
    threshold: tuple[int, int] = (127, 255),
    invert: bool = False,
    *,
    fields: Collection[str] | None = None,
) -> list[Blob]:
    """The numpy/OpenCV implementation of :func:`find_blobs` (used without the compiled kernel)."""
    need, g = _checked(mask, x_stride, y_stride, fields)
    H, W = g.shape
    member = _member_mask(np.ascontiguousarray(g), int(threshold[0]), int(threshold[1]), bool(invert))
    if cv2.countNonZero(member) == 0:
        return []
    pts = cv2.findNonZero(cv2.bitwise_and(member, _seed_pattern(H, W, int(x_stride), int(y_stride))))
    if pts is None:
        return []
    pts = pts.reshape(-1, 2)
    found = _flood_components(member, pts)
    if found is None:
        found = _cc_components(member, pts)
        n_labels = int(found[0].max()) + 1
    else:
        n_labels = _MAX_FLOOD_LABELS + 1
    labels, comps = found
    kept = [c for c in comps if c[6] * c[7] >= area_threshold and c[3] >= pixels_threshold]
    if not kept:
        return []
    blobs = _measure_all(member, labels, n_labels, kept, need)
    if merge:
        blobs = _merge(blobs, int(margin))
    return _finish_all(blobs, need)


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
                    for i in range(_N_CORNERS if cur.corners is not None else 0):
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


def _rotate_trunc(px: NDArray[np.float64], py: NDArray[np.float64], cs: NDArray[np.float64], sc: NDArray[np.float64],
                  small: bool) -> NDArray[np.float32]:
    """Fused multiply-adds of :func:`_point_rotate` for both coordinates at once.

    Returns float32 ``[fma(px, c, -fl(py*s)), fma(px, s, fl(py*c))]`` stacked on a new
    first axis; ``cs`` = [c, s] and ``sc`` = [s, -c] broadcast against that axis.
    """
    g = (py[None] * sc).astype(np.float32)  # fl(py*s), fl(py*-c) = -fl(py*c)
    if small and _LD_EXACT:
        return (px[None].astype(np.longdouble) * cs - g).astype(np.float32)
    return fma_f32(px[None], cs, -g.astype(np.float64)).astype(np.float32)


def _min_area_rectangles(corner_sets: list[list[tuple[int, int]]]) -> list[tuple[tuple[int, int], ...]]:
    """:func:`_min_area_rectangle` of several blobs at once (identical results).

    For each edge i, every corner is rotated about corner i (itself included, which maps
    to itself), truncated, and boxed. Rounding to float32, adding the integer centre and
    truncating are all monotone, so the box extremes are taken on the fused-multiply-add
    results first and converted afterwards.
    """
    nk = len(corner_sets)
    flat: list[float] = []
    for cs in corner_sets:
        for (ax, ay), (bx, by) in zip(cs, cs[1:] + cs[:1]):
            flat.append(ax)
            flat.append(ay)
            flat.extend(_edge_rotation_cols(by - ay, bx - ax))
    arr = np.array(flat, dtype=np.float64).reshape(nk, _N_CORNERS, 8)  # x, y, c, s, -c, c', s', -c'
    cols = arr.transpose(2, 0, 1)[..., None]  # (8, K, 20, 1)
    x, y = arr[..., 0], arr[..., 1]
    # |coordinates| < 1024: edge components < 2**11 and every offset below < 2**12.
    small = float(np.abs(arr[..., :2]).max()) < 1024
    px = x[:, None, :] - x[:, :, None]  # (K, centre i, point j)
    py = y[:, None, :] - y[:, :, None]
    f = _rotate_trunc(px, py, cols[2:4], cols[3:5], small)  # (2, K, 20, 20)
    ext = np.concatenate([f.min(axis=3), f.max(axis=3)])  # minx, miny, maxx, maxy: (4, K, 20)
    ext = (ext.astype(np.float64) + np.concatenate([x[None], y[None], x[None], y[None]])).astype(np.float32)
    minx, miny, maxx, maxy = np.trunc(ext).astype(np.int64)
    area = (maxx - minx + 1) * (maxy - miny + 1)
    best = np.argmin(area, axis=1)  # first minimum, as the strict "<" in the C loop
    k = np.arange(nk)
    x0, x1, y0, y1 = minx[k, best], maxx[k, best], miny[k, best], maxy[k, best]
    cen = arr[k, best]  # (K, 8): the rotation centre and the angles of edge best
    cx, cy = cen[:, 0:1], cen[:, 1:2]
    bx = np.stack([x0, x1, x1, x0], axis=1) - cx
    by = np.stack([y0, y0, y1, y1], axis=1) - cy
    back = cen.T[:, :, None]  # (8, K, 1)
    f = _rotate_trunc(bx, by, back[5:7], back[6:8], small)
    nx = np.trunc((f[0].astype(np.float64) + cx).astype(np.float32)).astype(np.int64).tolist()
    ny = np.trunc((f[1].astype(np.float64) + cy).astype(np.float32)).astype(np.int64).tolist()
    return [tuple(zip(a, b)) for a, b in zip(nx, ny)]


def _finish_all(blobs: list[_Raw], need: frozenset[str] = _ALL_GROUPS) -> list[Blob]:
    """Apply the ``py_image.c`` method formulas to every blob (placeholders outside ``need``)."""
    if not blobs:
        return []
    if "corners" not in need:
        return [_finish(b, (), need) for b in blobs]
    rects = _min_area_rectangles([b.corners for b in blobs])
    return [_finish(b, mc, need) for b, mc in zip(blobs, rects)]


def _finish(b: _Raw, min_corners: tuple[tuple[int, int], ...] | None = None,
            need: frozenset[str] = _ALL_GROUPS) -> Blob:
    """Apply the ``py_image.c`` method formulas."""
    if need != _ALL_GROUPS:
        return _finish_partial(b, min_corners, need)
    area = b.w * b.h
    if min_corners is None:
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
        corners=tuple(b.corners) if b.corners is not None else (),
        min_corners=min_corners,
    )


def _finish_partial(b: _Raw, min_corners: tuple[tuple[int, int], ...] | None, need: frozenset[str]) -> Blob:
    """:func:`_finish` with placeholders for the groups outside ``need``."""
    have_corners = "corners" in need
    full = _finish(b, min_corners if have_corners else ((0, 0),) * 4)
    return replace(full, **_placeholder_changes(need))
