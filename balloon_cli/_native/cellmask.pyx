# cython: boundscheck=False, wraparound=False, cdivision=True, initializedcheck=False, nonecheck=False
"""The detector's mask, compiled: filled grid cells -> ``close(kc)`` then ``open(ko)``.

The twin of :func:`balloon_cli.pipeline.measure.build_mask` (cleared frame, filled cells
drawn at 255, ``binary([(127, 255)])`` (the identity on a 0/255 mask), ``close(kc)``,
``open(ko)``, threshold 0), equal to :mod:`balloon_cli.imlib.morph` on the whole frame
bit for bit (tests/pipeline/test_measure.py).

How, and why it is exact:

* The firmware's threshold-0 ``dilate(k)`` / ``erode(k)`` of a 0/255 mask is the max /
  min over the (2k+1)^2 window clamped at the image border. Clamping only repeats pixels
  that are in the image, so it is the max / min over the window *intersected* with the
  image: a product of a row interval and a column interval. Max and min over such a box
  are separable (columns, then rows), and ``min(S) = not max(not S)`` over the same box,
  so erode is a dilate of the complement. ``k <= 0`` is a no-op (a 1x1 window).
* The morphology runs on the filled cells' bounding box grown by ``2 * max(kc, ko) + 1``
  pixels and clipped to the frame (the crop; outside it the result is 0, as in
  ``build_mask``). Where the crop is clipped, its edge is the frame's, with the same
  clamping. Elsewhere a window cut by the crop's edge misses pixels only beyond it: the
  dilate of ``close`` never reaches them (it stays within kc of the cells, and the crop
  reaches >= kc + 1 further), so a max does not change; an erode (of ``close`` or
  ``open``) differs only if its centre is within k of the crop's edge, where the
  dilated mask (and so everything after it) is already 0 (it is > kc from the cells;
  ``close`` and ``open`` leave the cells' bounding box only towards the frame's border,
  where the crop is clipped). The test with a cut margin shows that the margin matters.
* Clipped box windows compose (see :func:`close_open`), so ``close(kc)`` then
  ``open(ko)`` is dilate(kc), erode(kc + ko), dilate(ko): three dilates.
* Pixels are bits: crop pixel (x, y) is bit ``x % 64`` of word ``x // 64`` of row y, so
  a column pass ORs whole rows word by word and a row pass ORs shifted copies of a row;
  bits beyond the crop's width stay 0, which is what a clipped max ignores. A dilate
  takes O(log k) such passes (half windows by doubling, see below): about
  (crop pixels / 64) * 4 * log2(k + 1) word operations.

Alongside the mask comes the window (x0, y0, x1, y1): the bounding box of its non-zero
pixels (empty, (0, 0, 0, 0), when there are none), for the scan window of
``blobs_native.find_blobs``.
"""

import numpy as np

from libc.stdint cimport int64_t, uint8_t, uint64_t
from libc.stdlib cimport calloc, free, malloc
from libc.string cimport memcpy

cdef extern from *:
    """
    #include <stdint.h>
    /* Index of the lowest / highest set bit of v != 0. */
    static inline int cm_low_bit(uint64_t v) {
    #if defined(__GNUC__) || defined(__clang__)
        return __builtin_ctzll(v);
    #else
        int i = 0; while (!((v >> i) & 1u)) i++; return i;
    #endif
    }
    static inline int cm_high_bit(uint64_t v) {
    #if defined(__GNUC__) || defined(__clang__)
        return 63 - __builtin_clzll(v);
    #else
        int i = 63; while (!((v >> i) & 1u)) i--; return i;
    #endif
    }
    """
    int cm_low_bit(uint64_t v) nogil
    int cm_high_bit(uint64_t v) nogil


cdef uint8_t BYTES[256][8]  # BYTES[b][j]: 255 if bit j of b is set, else 0 (8 mask pixels)
cdef int _b, _j
for _b in range(256):
    for _j in range(8):
        BYTES[_b][_j] = 255 if (_b >> _j) & 1 else 0

cdef uint64_t ALL = ~(<uint64_t>0)


cdef struct Bits:
    uint64_t* a  # the crop: rows x nw words, pixel (x, y) = bit x % 64 of a[y * nw + x // 64]
    int rows
    int nw
    uint64_t last  # the valid bits of a row's last word (the others stay 0)


# A (2k+1) window is the half window [x - k, x] followed by the half window [x, x + k]:
# OR over b[x .. x+k] of b = OR over a[x-k .. x] is OR over a[x-k .. x+k], and with
# both clipped to the crop it is the clipped window (b at x .. min(x + k, end) reaches
# a up to the end). A half window of length k + 1 takes O(log k) doublings: with
# R_m(x) = OR a[x-m+1 .. x], R_2m(x) = R_m(x) | R_m(x - m), and a last step
# R_(k+1)(x) = R_p(x) | R_p(x - (k + 1 - p)) (the two overlap, which OR does not mind).
# Each step reads only the unmodified values it needs: in place, in the right order.


cdef int half_steps(int k, int* steps) noexcept nogil:
    """The shifts m of the doubling steps of a half window of length k + 1 (k >= 1)."""
    cdef int n = 0, length = 1
    while 2 * length <= k + 1:
        steps[n] = length
        n += 1
        length *= 2
    if length < k + 1:
        steps[n] = k + 1 - length
        n += 1
    return n


cdef void rows_up(Bits* b, int m) noexcept nogil:
    """a[y] |= a[y - m] for every row (rows before 0 are 0): highest row first."""
    cdef int y, i, nw = b.nw
    cdef uint64_t* a = b.a
    for y in range(b.rows - 1, m - 1, -1):
        for i in range(nw):
            a[y * nw + i] |= a[(y - m) * nw + i]


cdef void rows_down(Bits* b, int m) noexcept nogil:
    """a[y] |= a[y + m] for every row (rows past the last are 0): lowest row first."""
    cdef int y, i, nw = b.nw
    cdef uint64_t* a = b.a
    for y in range(b.rows - m):
        for i in range(nw):
            a[y * nw + i] |= a[(y + m) * nw + i]


cdef void row_up(uint64_t* row, int nw, int m) noexcept nogil:
    """pixel x |= pixel x - m along one row (0 before the first): highest word first."""
    cdef int i, q = m >> 6, r = m & 63
    cdef uint64_t v
    for i in range(nw - 1, q - 1, -1):
        v = row[i - q] << r
        if r != 0 and i - q - 1 >= 0:
            v |= row[i - q - 1] >> (64 - r)
        row[i] |= v


cdef void row_down(uint64_t* row, int nw, int m) noexcept nogil:
    """pixel x |= pixel x + m along one row (0 past the last): lowest word first."""
    cdef int i, q = m >> 6, r = m & 63
    cdef uint64_t v
    for i in range(nw - q):
        v = row[i + q] >> r
        if r != 0 and i + q + 1 < nw:
            v |= row[i + q + 1] << (64 - r)
        row[i] |= v


cdef void dilate(Bits* b, int k) noexcept nogil:
    """a = max of a over each pixel's (2k+1)^2 window clipped to the crop (k >= 1):
    the column half windows, then the row ones (each row in one go)."""
    cdef int steps[34]
    cdef int n = half_steps(k, steps), j, y
    cdef uint64_t v
    cdef uint64_t* row
    for j in range(n):
        rows_up(b, steps[j])
    for j in range(n):
        rows_down(b, steps[j])
    for y in range(b.rows):
        row = b.a + y * b.nw
        if b.nw == 1:  # the usual crop (<= 64 pixels wide): one word
            v = row[0]
            for j in range(n):
                if steps[j] < 64:
                    v |= v << steps[j]
            v &= b.last  # nothing beyond the crop's edge comes back in below
            for j in range(n):
                if steps[j] < 64:
                    v |= v >> steps[j]
            row[0] = v
        else:
            for j in range(n):
                row_up(row, b.nw, steps[j])
            row[b.nw - 1] &= b.last
            for j in range(n):
                row_down(row, b.nw, steps[j])


cdef void complement(Bits* b) noexcept nogil:
    """a = not a (within the crop: the bits beyond its width stay 0)."""
    cdef int y, i
    for y in range(b.rows):
        for i in range(b.nw):
            b.a[y * b.nw + i] = ~b.a[y * b.nw + i]
        b.a[y * b.nw + b.nw - 1] &= b.last


cdef void close_open(Bits* b, int kc, int ko, int limit) noexcept nogil:
    """``close(kc)`` then ``open(ko)``: dilate(kc), erode(kc), erode(ko), dilate(ko).

    Erode is not (dilate (not a)) over the same windows. Clipped box windows compose:
    a point within a + b of p (both in the crop) is within a of some point of the crop
    that is within b of p (per coordinate, one between them), so dilate(a) of
    dilate(b) is dilate(a + b), and erode(kc) then erode(ko) is erode(kc + ko) (a
    radius of `limit`, the frame's larger side, or more covers the whole crop).
    """
    cdef int64_t ke = <int64_t>kc + ko
    if kc > 0:
        dilate(b, kc)
    if ke > 0:
        complement(b)
        dilate(b, <int>(ke if ke < limit else limit))
        complement(b)
    if ko > 0:
        dilate(b, ko)


cdef inline int64_t clip(int64_t v, int64_t lo, int64_t hi) noexcept nogil:
    return lo if v < lo else (hi if v > hi else v)


def cell_mask(object filled, int cell_w, int cell_h, int width, int height,
              int k_close, int k_open, object out=None, int grow=-1):
    """(mask, window): ``build_mask`` of `filled` and the box holding its non-zero pixels.

    Args:
        filled: (row, col) cells; cell (r, c) covers pixels x in [c * cell_w, (c+1) *
            cell_w), y in [r * cell_h, (r+1) * cell_h), clipped to the frame (as
            ``draw_rectangle(fill=True)``).
        cell_w, cell_h, width, height: the grid's cell size and the frame's size.
        k_close, k_open: ``close(k_close)`` then ``open(k_open)``; k <= 0 skips one.
        out: a (height, width) uint8 C-contiguous array to write into instead of a new
            zeroed one. Only the crop is written (all of it), so ``out`` holds the mask
            inside the returned window but keeps its old values beyond the crop: enough
            for ``blobs_native.find_blobs(out, ..., window=window)``, which reads nothing
            else, without clearing a whole frame every time.
        grow: the crop's margin; < 0 (the default) is ``2 * max(k_close, k_open) + 1``.
            Only the tests set it (to show that a smaller one is wrong).

    Returns:
        ((height, width) uint8 0/255 mask (or ``out``), (x0, y0, x1, y1)): every non-zero
        pixel of the mask has x0 <= x < x1 and y0 <= y < y1 (the tight box; (0, 0, 0, 0)
        when there is none).
    """
    cdef int64_t W = width if width > 0 else 0
    cdef int64_t H = height if height > 0 else 0
    cdef bint fresh = out is None  # a zeroed mask: only set pixels need writing
    mask = np.zeros((H, W), dtype=np.uint8) if fresh else out
    cdef uint8_t[:, ::1] m = mask
    if m.shape[0] != H or m.shape[1] != W:
        raise ValueError(f"out is {m.shape[0]}x{m.shape[1]} (rows x columns), expected {H}x{W}")
    cdef Py_ssize_t n = len(filled)
    if n == 0 or W == 0 or H == 0:
        return mask, (0, 0, 0, 0)
    # k <= 0 is a no-op; a window wider than the frame covers it whatever its size.
    cdef int kc = <int>clip(k_close, 0, max(W, H))
    cdef int ko = <int>clip(k_open, 0, max(W, H))
    cdef int64_t g = grow if grow >= 0 else 2 * (kc if kc > ko else ko) + 1
    cdef int64_t* rect = <int64_t*>malloc(4 * n * sizeof(int64_t))
    if rect == NULL:
        raise MemoryError()
    cdef Bits b
    b.a = NULL
    cdef Py_ssize_t nr = 0, j
    cdef int64_t r, c, bx0 = W, by0 = H, bx1 = 0, by1 = 0, x0, y0, x1, y1
    cdef int cols, y, i, lo, hi, i0, i1, x, byte
    cdef uint8_t* dst
    cdef int ymin = -1, ymax = -1, xmin = 0, xmax = 0
    cdef uint64_t v, m0, m1
    cdef uint64_t* row
    try:
        for cell in filled:
            r = cell[0]
            c = cell[1]
            y0 = clip(r * cell_h, 0, H)
            y1 = clip((r + 1) * cell_h, 0, H)
            x0 = clip(c * cell_w, 0, W)
            x1 = clip((c + 1) * cell_w, 0, W)
            if y0 >= y1 or x0 >= x1:
                continue
            rect[4 * nr] = x0
            rect[4 * nr + 1] = y0
            rect[4 * nr + 2] = x1
            rect[4 * nr + 3] = y1
            nr += 1
            bx0 = min(bx0, x0)
            by0 = min(by0, y0)
            bx1 = max(bx1, x1)
            by1 = max(by1, y1)
        if nr == 0:
            return mask, (0, 0, 0, 0)
        # The crop (frame coordinates x0 .. x1 - 1, y0 .. y1 - 1).
        x0 = clip(bx0 - g, 0, W)
        y0 = clip(by0 - g, 0, H)
        x1 = clip(bx1 + g, 0, W)
        y1 = clip(by1 + g, 0, H)
        cols = <int>(x1 - x0)
        b.rows = <int>(y1 - y0)
        b.nw = (cols + 63) >> 6
        b.last = ALL if cols % 64 == 0 else (((<uint64_t>1) << (cols % 64)) - 1)
        b.a = <uint64_t*>calloc(<size_t>b.rows * b.nw, sizeof(uint64_t))
        if b.a == NULL:
            raise MemoryError()
        with nogil:
            for j in range(nr):  # draw the cells: bits lo .. hi of rows rect[1] .. rect[3] - 1
                lo = <int>(rect[4 * j] - x0)
                hi = <int>(rect[4 * j + 2] - x0) - 1
                i0 = lo >> 6
                i1 = hi >> 6
                m0 = ALL << (lo & 63)
                m1 = ALL >> (63 - (hi & 63))
                for y in range(<int>(rect[4 * j + 1] - y0), <int>(rect[4 * j + 3] - y0)):
                    row = b.a + y * b.nw
                    if i0 == i1:
                        row[i0] |= m0 & m1
                    else:
                        row[i0] |= m0
                        for i in range(i0 + 1, i1):
                            row[i] = ALL
                        row[i1] |= m1
            close_open(&b, kc, ko, <int>max(W, H))
            for y in range(b.rows):  # write the crop's rows, 8 pixels at a time
                row = b.a + y * b.nw
                dst = &m[y0 + y, x0]
                for i in range(b.nw):
                    v = row[i]
                    if v != 0:
                        if ymin < 0:
                            ymin = y
                            xmin = 64 * i + cm_low_bit(v)
                            xmax = 64 * i + cm_high_bit(v)
                        else:
                            xmin = min(xmin, 64 * i + cm_low_bit(v))
                            xmax = max(xmax, 64 * i + cm_high_bit(v))
                        ymax = y
                    elif fresh:
                        continue  # these pixels are 0 already
                    for byte in range(8):
                        x = 64 * i + 8 * byte
                        if x + 8 <= cols:
                            memcpy(dst + x, BYTES[(v >> (8 * byte)) & 255], 8)
                        elif x < cols:
                            memcpy(dst + x, BYTES[(v >> (8 * byte)) & 255], cols - x)
    finally:
        free(rect)
        free(b.a)
    if ymin < 0:
        return mask, (0, 0, 0, 0)
    return mask, (x0 + xmin, y0 + ymin, x0 + xmax + 1, y0 + ymax + 1)
