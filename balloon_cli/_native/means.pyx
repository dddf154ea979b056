# cython: boundscheck=False, wraparound=False, cdivision=True, initializedcheck=False
"""The firmware's A and B cell means, compiled: per-cell sums in one pass, the float32
histogram mean of a block, and :class:`ChangedCells` for streams.

The compiled twins of the gather-and-sum and of the "risky cell" rule in
:mod:`balloon_cli.imlib.stats`, with no intermediate image. ``table[p]`` packs
(A + 128, B + 128) of RGB565 value ``p`` as two bytes in memory order (``stats._ab_table``).
"""

import numpy as np

from libc.math cimport floorf, fmaf
from libc.stdint cimport int8_t, int64_t, uint8_t, uint16_t
from libc.string cimport memcmp, memcpy, memset


def ab_sums_565(const uint16_t[:, ::1] frame, const uint16_t[::1] table,
                int rows, int cols, int ch, int cw):
    """(rows, cols, 2) int64 sums of (A + 128, B + 128) over each ch x cw cell."""
    out = np.zeros((rows, cols, 2), dtype=np.int64)
    if rows * ch == 0 or cols * cw == 0:
        return out
    cdef int64_t[:, :, ::1] o = out
    cdef const uint8_t* t = <const uint8_t*> &table[0]
    cdef const uint8_t* p0 = <const uint8_t*> &frame[0, 0]
    cdef Py_ssize_t r, c, stride = frame.strides[0]
    with nogil:
        for r in range(rows):
            for c in range(cols):
                _cell_sums_565(p0 + r * ch * stride + c * cw * 2, stride, ch, cw, t,
                               &o[r, c, 0], &o[r, c, 1])
    return out


cdef int _hist_mean(const int64_t* counts, int first, int n) noexcept nogil:
    # The firmware's float32 histogram mean: bin = count * (1/N) in float32, then
    # avg = fma(value, bin, avg) from the lowest bin up; floor. (As stats.histogram_mean.)
    cdef float inv = 1.0 / <float> n
    cdef float a = 0.0
    cdef float b
    cdef int i
    for i in range(256):
        if counts[i]:
            b = <float> counts[i] * inv
            a = fmaf(<float> (i + first), b, a)
    return <int> floorf(a)


cdef int _block_mean(const uint8_t* p0, Py_ssize_t stride, Py_ssize_t h, Py_ssize_t w,
                     Py_ssize_t bpp, const uint8_t* t, int k) noexcept nogil:
    """The firmware's float32 mean of A (k = 0) or B (k = 1) over an h x w block of BGR
    (bpp 3) or RGB565 (bpp 2) pixels starting at p0."""
    cdef int64_t counts[256]
    cdef Py_ssize_t y, x
    cdef const uint8_t* px
    memset(counts, 0, sizeof(counts))
    for y in range(h):
        px = p0 + y * stride
        for x in range(w):
            counts[t[2 * _pixel565(px, bpp) + k]] += 1
            px += bpp
    return _hist_mean(counts, -128, <int> (h * w))


def ab_block_mean_565(const uint16_t[:, ::1] frame, const uint16_t[::1] table,
                      int y0, int x0, int h, int w, int k):
    """The firmware's float32 mean of A (k = 0) or B (k = 1) over one block."""
    cdef const uint8_t* p0 = <const uint8_t*> &frame[y0, x0]
    cdef Py_ssize_t stride = frame.strides[0]
    cdef int m
    with nogil:
        m = _block_mean(p0, stride, h, w, 2, <const uint8_t*> &table[0], k)
    return m


cdef inline int64_t _floor_div(int64_t v, int64_t n) noexcept nogil:
    cdef int64_t q = v // n  # C truncates: fix negatives by hand
    if q * n > v:
        q -= 1
    return q


cdef inline uint16_t _spread(int v, int first, int nbits) noexcept nogil:
    """Bit i of `v` at bit first + 3 i of the Morton code (g6's last bit lands on 15)."""
    cdef uint16_t out = 0
    cdef int i
    for i in range(nbits):
        if v & (1 << i):
            out |= <uint16_t> (1 << (first + 3 * i if first + 3 * i < 16 else 15))
    return out


# Each 8-bit channel's share of the bit-interleaved (Morton) code of (r5, g6, b5), and
# id(table) -> (table, the table reordered by that code); the table is kept so the id
# stays its own. Similar colours then share cache lines, so the per-pixel lookups of a
# cell mostly hit the L1 cache (exact: only the order changes).
cdef uint16_t MB[256]
cdef uint16_t MG[256]
cdef uint16_t MR[256]
cdef int _v
for _v in range(256):
    MB[_v] = _spread(_v >> 3, 0, 5)
    MG[_v] = _spread(_v >> 2, 1, 6)
    MR[_v] = _spread(_v >> 3, 2, 5)
_MORTON = {}


cdef object _morton_table(object owner, const uint8_t* t):
    """The table at `t` (owned by `owner`) in Morton order, built once per table."""
    cached = _MORTON.get(id(owner))
    if cached is None or cached[0] is not owner:
        out = np.empty(65536, dtype=np.uint16)
        _reorder(t, out)
        cached = (owner, out)
        if len(_MORTON) >= 4:  # a few boards' tables at most; others are rebuilt
            _MORTON.clear()
        _MORTON[id(owner)] = cached
    return cached[1]


cdef void _reorder(const uint8_t* t, uint16_t[::1] out) noexcept:
    cdef int p
    for p in range(65536):  # p = b5 | g6 << 5 | r5 << 11, as _pixel565
        out[MB[(p & 31) << 3] | MG[((p >> 5) & 63) << 2] | MR[(p >> 11) << 3]] = \
            t[2 * p] | (t[2 * p + 1] << 8)


cdef class ChangedCells:
    """Cell means of a stream of frames, recomputing only the cells whose pixels changed.

    Exact: a cell whose pixels are byte-identical to the previous frame's has the same
    means, and every other cell is computed afresh (floor(sum / N) unless the sum is a
    multiple of N, or, when not `only_exact`, within `risky` of one: then the float32
    histogram mean; the rule of ``stats._ab_means_from_sums``), so results never
    depend on the history. A fresh instance computes every cell. It pays when
    the camera is still (a static background decodes to identical bytes); on a
    fully changing scene it costs one comparison pass more. One instance per thread.

    Args:
        table: the packed A/B table; rows, cols, ch, cw: grid; only_exact, risky: the
            risky-cell rule.
    """

    cdef object table_obj
    cdef const uint8_t* t
    cdef object tm_obj      # the table in Morton order (shared: _MORTON), behind tm
    cdef const uint16_t* tm
    cdef int rows, cols, ch, cw
    cdef bint only_exact
    cdef double risky
    cdef object prev        # the previous frame's pixels (a private copy), or None
    cdef object means       # the previous result, (rows, cols, 2) int32 array
    cdef TupleGrid grid     # ... and as nested tuples
    cdef public long long computed, reused

    def __init__(self, const uint16_t[::1] table, int rows, int cols, int ch, int cw,
                 bint only_exact, double risky):
        # The caller's array (stats._ab_table is cached per board): it keeps the buffer
        # behind self.t alive and identifies the table in _MORTON.
        self.table_obj = table.base
        self.t = <const uint8_t*> &table[0]
        if table.shape[0] != 65536:
            raise ValueError("expected the 65,536-entry A/B table")
        # One reordered copy per table (eval builds a ChangedCells per run).
        self.tm_obj = _morton_table(self.table_obj, self.t)
        cdef const uint16_t[::1] tmv = self.tm_obj
        self.tm = &tmv[0]
        self.rows, self.cols, self.ch, self.cw = rows, cols, ch, cw
        self.only_exact, self.risky = only_exact, risky
        self.prev = None
        self.means = np.zeros((rows, cols, 2), dtype=np.int32)
        self.grid = TupleGrid(rows, cols)
        self.computed = 0
        self.reused = 0

    def __call__(self, frame):
        """The means of `frame` as a tuple of ``rows`` tuples of ``cols`` (a, b) tuples
        of integer-valued floats (:meth:`update`, then :class:`TupleGrid`)."""
        return self.grid(self.update(frame))

    def update(self, frame):
        """The means of `frame` ((H, W, 3) uint8 BGR or (H, W) uint16 RGB565, rows
        contiguous) as this instance's (rows, cols, 2) int32 array, overwritten by the
        next call."""
        cdef int rows = self.rows, cols = self.cols, ch = self.ch, cw = self.cw
        cdef Py_ssize_t bpp = 3 if frame.ndim == 3 else 2
        if frame.ndim == 3 and (frame.dtype != np.uint8 or frame.shape[2] != 3):
            raise ValueError("expected (H, W, 3) uint8 BGR")
        if frame.ndim == 2 and frame.dtype != np.uint16:
            raise ValueError("expected (H, W) uint16 RGB565")
        if frame.shape[0] < rows * ch or frame.shape[1] < cols * cw:
            raise ValueError("the grid does not fit the frame")
        # Rows are read through a pointer and the real row stride: a crop of a C-order
        # frame is used in place (its rows' pixels are contiguous); anything else is copied.
        cdef const uint8_t[:, :, ::1] whole
        cdef const uint8_t[:, :] cur2
        cdef const uint8_t* cur0
        cdef Py_ssize_t cstride
        if bpp == 3 and frame.flags.c_contiguous:  # a decoded frame: no crop object
            whole = frame
            cur0 = &whole[0, 0, 0]
            cstride = whole.strides[0]
        else:
            crop = frame[: rows * ch, : cols * cw]
            if crop.strides[crop.ndim - 1] != crop.itemsize or (bpp == 3 and crop.strides[1] != 3):
                crop = np.ascontiguousarray(crop)
            cur2 = crop.view(np.uint8).reshape(rows * ch, cols * cw * bpp)
            cur0 = &cur2[0, 0]
            cstride = cur2.strides[0]
        fresh = self.prev is None or self.prev.shape[0] != rows * ch or \
            self.prev.shape[1] != cols * cw * bpp
        if fresh:
            self.prev = np.empty((rows * ch, cols * cw * bpp), dtype=np.uint8)
        cdef uint8_t[:, ::1] prev = self.prev
        cdef int[:, :, ::1] m = self.means
        cdef Py_ssize_t r, c, y, seg = cw * bpp
        cdef int64_t sa, sb, n = <int64_t> ch * cw, v, q, rem, near
        cdef bint same, is_fresh = fresh
        cdef int k
        cdef long long computed = 0
        cdef Py_ssize_t width = cols * seg
        cdef bint row_same
        # Without the GIL: eval's decoding thread and the consumer run meanwhile.
        with nogil:
            for r in range(rows):
                # Whole rows first: on a still background most are byte-identical.
                row_same = not is_fresh
                if row_same:
                    for y in range(r * ch, (r + 1) * ch):
                        if memcmp(cur0 + y * cstride, &prev[y, 0], width) != 0:
                            row_same = False
                            break
                if row_same:
                    continue
                for c in range(cols):
                    same = not is_fresh
                    if same:
                        for y in range(r * ch, (r + 1) * ch):
                            if memcmp(cur0 + y * cstride + c * seg, &prev[y, c * seg], seg) != 0:
                                same = False
                                break
                    if same:
                        continue
                    computed += 1
                    for y in range(r * ch, (r + 1) * ch):
                        memcpy(&prev[y, c * seg], cur0 + y * cstride + c * seg, seg)
                    if bpp == 3:
                        _cell_sums_bgr(cur0 + r * ch * cstride + c * seg, cstride, ch, cw,
                                       self.tm, MB, MG, MR, &sa, &sb)
                    else:
                        _cell_sums_565(cur0 + r * ch * cstride + c * seg, cstride, ch, cw, self.t, &sa, &sb)
                    for k in range(2):
                        v = (sa if k == 0 else sb) - 128 * n
                        q = _floor_div(v, n)
                        rem = v - q * n
                        near = rem if rem < n - rem else n - rem
                        if rem == 0 or (not self.only_exact and near <= self.risky):
                            m[r, c, k] = _block_mean(cur0 + r * ch * cstride + c * seg, cstride,
                                                     ch, cw, bpp, self.t, k)
                        else:
                            m[r, c, k] = <int> q
        self.computed += computed
        self.reused += rows * cols - computed
        return self.means


cdef class TupleGrid:
    """Successive (rows, cols, 2) int mean arrays as nested (a, b) tuples, the form the
    portable decisions read, with a and b as floats: the decisions only ever compute
    ``a - mean`` with a float mean, so an integer-valued float gives the same result
    while the compiled decisions read it without converting an int each time (the
    confidence grid update gets about 2.5x faster: README, Speed).

    Immutable, so that a cell whose values did not change keeps the previous result's
    tuple, and a row with no change its row tuple: a still background costs no new
    Python objects. Results never depend on the history (only which objects are shared).
    """

    cdef int rows, cols
    cdef object last        # int32 copy of the previous array
    cdef list cells         # rows lists of (a, b) tuples
    cdef list row_tuples    # one tuple per row, or None before the first call

    def __init__(self, int rows, int cols):
        self.rows, self.cols = rows, cols
        self.last = np.zeros((rows, cols, 2), dtype=np.int32)
        self.cells = [[None] * cols for _ in range(rows)]
        self.row_tuples = [None] * rows

    def __call__(self, const int[:, :, ::1] m):
        if m.shape[0] != self.rows or m.shape[1] != self.cols or m.shape[2] != 2:
            raise ValueError(f"expected a ({self.rows}, {self.cols}, 2) array")
        cdef int[:, :, ::1] last = self.last
        cdef Py_ssize_t r, c
        cdef bint dirty
        cdef list cells
        for r in range(self.rows):
            cells = self.cells[r]
            dirty = self.row_tuples[r] is None
            for c in range(self.cols):
                if cells[c] is None or last[r, c, 0] != m[r, c, 0] \
                        or last[r, c, 1] != m[r, c, 1]:
                    cells[c] = (<double> m[r, c, 0], <double> m[r, c, 1])
                    last[r, c, 0] = m[r, c, 0]
                    last[r, c, 1] = m[r, c, 1]
                    dirty = True
            if dirty:
                self.row_tuples[r] = tuple(cells)
        return tuple(self.row_tuples)


cdef inline void _cell_sums_bgr(const uint8_t* p0, Py_ssize_t stride, int ch, int cw,
                                const uint16_t* tm, const uint16_t* mb, const uint16_t* mg,
                                const uint16_t* mr, int64_t* sa, int64_t* sb) noexcept nogil:
    cdef int y, x
    cdef const uint8_t* px
    cdef uint16_t v
    cdef int64_t a = 0, b = 0
    for y in range(ch):
        px = p0 + y * stride
        for x in range(cw):
            v = tm[mb[px[0]] | mg[px[1]] | mr[px[2]]]
            a += v & 0xFF
            b += v >> 8
            px += 3
    sa[0] = a
    sb[0] = b


cdef inline void _cell_sums_565(const uint8_t* p0, Py_ssize_t stride, int ch, int cw,
                                const uint8_t* t, int64_t* sa, int64_t* sb) noexcept nogil:
    cdef int y, x
    cdef const uint16_t* px
    cdef const uint8_t* ab
    cdef int64_t a = 0, b = 0
    for y in range(ch):
        px = <const uint16_t*> (p0 + y * stride)
        for x in range(cw):
            ab = t + 2 * px[x]
            a += ab[0]
            b += ab[1]
    sa[0] = a
    sb[0] = b


cdef inline uint16_t _pixel565(const uint8_t* px, Py_ssize_t bpp) noexcept nogil:
    if bpp == 2:
        return (<const uint16_t*> px)[0]
    # OpenCV COLOR_BGR2BGR565 bits: b >> 3 | (g >> 2) << 5 | (r >> 3) << 11.
    return (px[0] >> 3) | ((px[1] >> 2) << 5) | ((px[2] >> 3) << 11)


cdef void _box_l_stats(const uint8_t* p0, Py_ssize_t stride, Py_ssize_t h, Py_ssize_t w,
                       Py_ssize_t bpp, const int8_t* l, int* l_max, int* l_mean) noexcept nogil:
    cdef int64_t counts[256]
    cdef Py_ssize_t y, x
    cdef const uint8_t* px
    cdef int best = 0, v
    memset(counts, 0, sizeof(counts))
    for y in range(h):
        px = p0 + y * stride
        for x in range(w):
            v = l[_pixel565(px, bpp)]  # 0..100
            counts[v] += 1
            if v > best:
                best = v
            px += bpp
    l_max[0] = best
    l_mean[0] = _hist_mean(counts, 0, <int> (h * w))


def box_l_stats(frame, int x, int y, int w, int h, const int8_t[::1] l_table):
    """(l_max, l_mean) of the pixels of box (x, y, w, h), as the firmware's
    ``get_statistics(roi=box)`` gives them: the largest L, and the float32 histogram mean
    (floored). The box lies inside `frame` and is not empty; `frame` is (H, W, 3) uint8
    BGR or (H, W) uint16 RGB565 whose pixels are packed along a row (rows may be apart: a
    view). `l_table` is the board's L of every RGB565 value (``imlib.lab.l_table``)."""
    cdef const uint8_t[:, :, :] bgr
    cdef const uint16_t[:, :] f565
    cdef const uint8_t* p0
    cdef Py_ssize_t stride, bpp
    cdef int m, mean
    if not (x >= 0 and y >= 0 and w > 0 and h > 0 and x + w <= frame.shape[1]
            and y + h <= frame.shape[0]):
        raise ValueError(f"box_l_stats: box {(x, y, w, h)} is empty or not inside the "
                         f"{frame.shape[1]}x{frame.shape[0]} frame")
    if frame.ndim == 3:
        bgr = frame
        if bgr.strides[1] != 3 or bgr.strides[2] != 1:
            raise ValueError("box_l_stats: the pixels of a row are not packed")
        p0, stride, bpp = &bgr[y, x, 0], bgr.strides[0], 3
    else:
        f565 = frame
        if f565.strides[1] != 2:
            raise ValueError("box_l_stats: the pixels of a row are not packed")
        p0, stride, bpp = <const uint8_t*> &f565[y, x], f565.strides[0], 2
    with nogil:
        _box_l_stats(p0, stride, h, w, bpp, &l_table[0], &m, &mean)
    return m, mean
