# cython: boundscheck=False, wraparound=False, cdivision=True, initializedcheck=False, nonecheck=False
"""OpenCV's ``cv2.resize(..., interpolation=cv2.INTER_AREA)`` shrink, compiled, bit for bit.

The twin of OpenCV's area shrink for a scale that is not a whole number (its
``resizeArea_<uchar, float>``; whole-number scales take another path and are left to
OpenCV): each output pixel is a weighted sum of the input pixels its cell covers, with
float32 weights from :func:`balloon_cli.pipeline.resize.area_table`.

The arithmetic is OpenCV's, operation by operation, in float32 (the build passes
``-ffp-contract=off``, so no fused multiply-add changes a rounding):

* a row pass: ``buf[d] = buf[d] + src[s] * alpha`` over the x entries of output pixel d
  in order, from 0;
* a column pass: ``sum[d] = sum[d] + beta * buf[d]`` over the y entries of one output
  row in order, from 0;
* the output byte: ``sum`` rounded half to even (OpenCV's ``cvRound``), clamped to 0..255.

What differs is the bookkeeping, which changes no value: a source row's ``buf`` depends
on that row alone, so it is computed once and kept while the next output row needs it
(OpenCV recomputes it); the three channels of a pixel, and four ``sum`` elements, go
through one SSE2 register (lane by lane the same float32 operations, in the same order;
a byte's conversion to float is exact wherever it happens);
and it all runs without the GIL. Without SSE2 the same loops run one element at a time.
Equal to ``cv2.resize`` on random and real frames at several scales
(tests/pipeline/test_resize.py).
"""

from libc.stdint cimport int32_t, uint8_t
from libc.stdlib cimport free, malloc

cdef extern from *:
    """
    #include <math.h>
    #include <stddef.h>
    #include <stdint.h>
    #include <string.h>
    #if defined(__SSE2__) || defined(_M_X64)
    #include <emmintrin.h>
    #define RS_SSE2 1
    #endif

    /* cvRound of a float, inline (lrintf is a call into libm under -fmath-errno). */
    static inline int rs_round(float v) {
    #ifdef RS_SSE2
        return _mm_cvtss_si32(_mm_set_ss(v));
    #else
        return (int) lrintf(v);
    #endif
    }

    /* The row pass of one source row of cn channels into buf (room for dw * cn + 1).
       With SSE2 and 3 channels: the row's bytes as floats first (into tmp, room for
       sw * 3 + 1), then per entry one 4-lane multiply-add of a pixel's 3 channels (lane 3
       reads the next pixel, or tmp's last element; what it sums lands in the next
       pixel's first element, rewritten by that pixel's store, or in buf's spare one). */
    static void rs_row(const uint8_t* src, ptrdiff_t sw, int cn, const int32_t* xo,
                       const int32_t* xs, const float* xa, ptrdiff_t dw, float* buf,
                       float* tmp) {
        ptrdiff_t d;
        int32_t k;
        int c;
    #ifdef RS_SSE2
        if (cn == 3) {
            const __m128i zero = _mm_setzero_si128();
            ptrdiff_t n = sw * 3, i = 0;
            for (; i + 16 <= n; i += 16) {
                __m128i b = _mm_loadu_si128((const __m128i*) (src + i));
                __m128i lo = _mm_unpacklo_epi8(b, zero), hi = _mm_unpackhi_epi8(b, zero);
                _mm_storeu_ps(tmp + i, _mm_cvtepi32_ps(_mm_unpacklo_epi16(lo, zero)));
                _mm_storeu_ps(tmp + i + 4, _mm_cvtepi32_ps(_mm_unpackhi_epi16(lo, zero)));
                _mm_storeu_ps(tmp + i + 8, _mm_cvtepi32_ps(_mm_unpacklo_epi16(hi, zero)));
                _mm_storeu_ps(tmp + i + 12, _mm_cvtepi32_ps(_mm_unpackhi_epi16(hi, zero)));
            }
            for (; i < n; i++)
                tmp[i] = (float) src[i];
            tmp[n] = 0.0f;
            for (d = 0; d < dw; d++) {
                __m128 acc = _mm_setzero_ps();
                for (k = xo[d]; k < xo[d + 1]; k++)
                    acc = _mm_add_ps(acc, _mm_mul_ps(_mm_loadu_ps(tmp + xs[k]),
                                                     _mm_set1_ps(xa[k])));
                _mm_storeu_ps(buf + 3 * d, acc);
            }
            return;
        }
    #endif
        for (d = 0; d < dw; d++) {
            for (c = 0; c < cn; c++) {
                float a = 0.0f;
                for (k = xo[d]; k < xo[d + 1]; k++)
                    a = a + (float) src[xs[k] + c] * xa[k];
                buf[d * cn + c] = a;
            }
        }
    }

    /* sums += beta * buf, element by element. */
    static void rs_accumulate(float* sums, const float* buf, float beta, ptrdiff_t n) {
        ptrdiff_t k = 0;
    #ifdef RS_SSE2
        const __m128 b = _mm_set1_ps(beta);
        for (; k + 4 <= n; k += 4)
            _mm_storeu_ps(sums + k, _mm_add_ps(_mm_loadu_ps(sums + k),
                                               _mm_mul_ps(b, _mm_loadu_ps(buf + k))));
    #endif
        for (; k < n; k++)
            sums[k] = sums[k] + beta * buf[k];
    }

    /* One output row: cvRound of each sum, saturated to 0..255; the sums back to 0. */
    static void rs_store(uint8_t* out, float* sums, ptrdiff_t n) {
        ptrdiff_t k = 0;
    #ifdef RS_SSE2
        for (; k + 8 <= n; k += 8) {
            __m128i lo = _mm_cvtps_epi32(_mm_loadu_ps(sums + k));
            __m128i hi = _mm_cvtps_epi32(_mm_loadu_ps(sums + k + 4));
            __m128i w = _mm_packs_epi32(lo, hi);
            _mm_storel_epi64((__m128i*) (out + k), _mm_packus_epi16(w, w));
        }
    #endif
        for (; k < n; k++) {
            int v = rs_round(sums[k]);
            out[k] = (uint8_t) (v < 0 ? 0 : (v > 255 ? 255 : v));
        }
        memset(sums, 0, (size_t) n * sizeof(float));
    }
    """
    void rs_row(const uint8_t* src, Py_ssize_t sw, int cn, const int32_t* xo,
                const int32_t* xs, const float* xa, Py_ssize_t dw, float* buf,
                float* tmp) noexcept nogil
    void rs_accumulate(float* sums, const float* buf, float beta, Py_ssize_t n) noexcept nogil
    void rs_store(uint8_t* out, float* sums, Py_ssize_t n) noexcept nogil


def area_shrink(const uint8_t[:, :, ::1] src, uint8_t[:, :, ::1] dst,
                const int32_t[::1] xo, const int32_t[::1] xs, const float[::1] xa,
                const int32_t[::1] yd, const int32_t[::1] ys, const float[::1] ya):
    """Fill `dst` (dh, dw, cn) with the area shrink of `src` (h, w, cn).

    The tables are ``area_table``'s: along x, the entries of output pixel d are
    ``xo[d]`` to ``xo[d + 1] - 1``, with the input element of the row (input pixel times
    ``cn``) and the weight; along y, entries (output row, input row, weight), sorted by
    output row.
    """
    cdef int cn = <int> src.shape[2]
    cdef Py_ssize_t dw = dst.shape[1], width = dst.shape[1] * cn, ny = yd.shape[0]
    cdef Py_ssize_t sw = src.shape[1]
    cdef Py_ssize_t j, sy, prev_dy, slot
    cdef Py_ssize_t have[2]
    cdef float* sums
    cdef float* rows[2]
    cdef float* tmp
    if ny == 0 or width == 0:
        return
    if dst.shape[2] != cn or xo.shape[0] != dw + 1:
        raise ValueError("area_shrink: the channels or the x table do not match")
    # The loops below index without bounds checks: the tables must point inside the frames.
    for j in range(dw):
        if not 0 <= xo[j] <= xo[j + 1] <= xs.shape[0] or xo[dw] > xa.shape[0]:
            raise ValueError("area_shrink: the x table's offsets are out of order")
    for j in range(xs.shape[0]):
        if not 0 <= xs[j] <= (sw - 1) * cn:
            raise ValueError("area_shrink: an x table entry is outside the frame")
    if ys.shape[0] != ny or ya.shape[0] != ny:
        raise ValueError("area_shrink: the y table's columns differ in length")
    for j in range(ny):
        if not (0 <= ys[j] < src.shape[0] and 0 <= yd[j] < dst.shape[0]) or \
                (j and yd[j] < yd[j - 1]):
            raise ValueError("area_shrink: a y table entry is outside the frames or out of "
                             "order")
    sums = <float*> malloc((3 * width + 2 + sw * cn + 1) * sizeof(float))
    if sums == NULL:
        raise MemoryError()
    rows[0] = sums + width
    rows[1] = sums + 2 * width + 1
    tmp = sums + 3 * width + 2
    have[0] = -1
    have[1] = -1
    with nogil:
        prev_dy = yd[0]
        for j in range(width):
            sums[j] = 0.0
        for j in range(ny):
            sy = ys[j]
            # The row pass of source row sy, kept in one of two buffers (a source row
            # of a shrink serves at most two output rows, one after the other).
            if sy == have[0]:
                slot = 0
            elif sy == have[1]:
                slot = 1
            else:  # replace the older row (they come in ascending order)
                slot = 0 if have[0] < have[1] else 1
                rs_row(&src[sy, 0, 0], sw, cn, &xo[0], &xs[0], &xa[0], dw, rows[slot], tmp)
                have[slot] = sy
            if yd[j] != prev_dy:
                rs_store(&dst[prev_dy, 0, 0], sums, width)
                prev_dy = yd[j]
            rs_accumulate(sums, rows[slot], ya[j], width)
        rs_store(&dst[prev_dy, 0, 0], sums, width)
    free(sums)
