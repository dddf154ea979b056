# cython: boundscheck=False, wraparound=False, cdivision=True, initializedcheck=False, nonecheck=False
"""Compiled twin of :func:`balloon_cli.imlib.blobs.find_blobs` (GRAYSCALE, whole-image ROI;
optionally reading only a window that holds every member pixel: ``find_blobs(window=)``).

Everything the pure implementation computes, in C, with the same float32 operations:

* the firmware's scan-line flood fill, literally: seeds on the ``x_stride``/``y_stride``
  grid in raster order, a span grows left/right over unvisited member pixels, then the
  row above is scanned from ``top_left`` and the row below from ``bot_left``; the first
  unvisited member pixel found pushes the span (with where to resume) and starts a new
  span there. A resumed span re-scans its row above from ``top_left``, so non-member
  pixels above (and the width on the image's top row) are counted again after every
  child found below: that is the firmware's perimeter;
* per span: pixel count, box, integer moments, perimeter, and the 20 corner extreme
  points (``fmaf(x, cos_table, float(y * sin_table))``, ties averaged with an integer
  running mean in span order, starting from the clamped initial corner);
* per blob: float32 centroid, second moments about the rounded centroid (wrapped to
  int32), ``fast_atan2f`` rotation, ``calc_roundness``, the merge passes, the minimum-area
  rectangle of the 20 corners and the ``py_image.c`` method formulas.

Every float operation is a C ``float`` operation (one rounding each; the build disables
contraction), with ``fmaf`` exactly where :mod:`balloon_cli.imlib.blobs` fuses (in the
flood's corner loop as an exact double multiply-add, see ``span_z``). ``cosf`` /
``sinf`` / ``sqrtf`` are, as there, the double functions of the float argument rounded
to float32. The pure module stays the reference; the parity tests compare field by field.
"""

import math

from libc.math cimport fmaf, nearbyint, sqrt
from libc.stdint cimport int32_t, int64_t, uint8_t, uint32_t, uint64_t
from libc.stdlib cimport free, malloc, realloc
from libc.string cimport memcpy, memset

cdef extern from *:
    """
    #include <math.h>
    #include <stdint.h>
    #include <string.h>
    #if defined(__SSE2__)
    #include <emmintrin.h>
    #endif

    /* Pixel states: 0 = not a member, 1 = member not filled yet, 2 = filled. */
    #define BN_ONES 0x0101010101010101ULL
    #if defined(__BYTE_ORDER__) && defined(__ORDER_LITTLE_ENDIAN__) && \
        __BYTE_ORDER__ == __ORDER_LITTLE_ENDIAN__ && (defined(__GNUC__) || defined(__clang__))
    #define BN_SWAR 1
    #else
    #define BN_SWAR 0
    #endif

    static inline uint64_t bn_load(const uint8_t *p) { uint64_t w; memcpy(&w, p, 8); return w; }

    /* cosf/sinf as blobs.py computes them: the double function of the float argument,
       rounded to float. Kept out of line so that the compiler cannot merge a cos and a
       sin of the same argument into one sincos call. */
    __attribute__((noinline)) static float bn_cosf(float r) { return (float)cos((double)r); }
    __attribute__((noinline)) static float bn_sinf(float r) { return (float)sin((double)r); }

    /* The first / last index of a byte 1 in s[0 .. w-1] (bytes 0 or 1; there is a 1). */
    static inline int bn_first1(const uint8_t *s, int w) {
        int x = 0;
    #if BN_SWAR
        for (; x + 8 <= w; x += 8) {
            uint64_t v = bn_load(s + x);
            if (v) return x + (__builtin_ctzll(v) >> 3);
        }
    #endif
        while (s[x] != 1) x++;
        return x;
    }

    static inline int bn_last1(const uint8_t *s, int w) {
        int x = w;  /* bytes before x remain */
    #if BN_SWAR
        for (; x >= 8; x -= 8) {
            uint64_t v = bn_load(s + x - 8);
            if (v) return x - 1 - (__builtin_clzll(v) >> 3);
        }
    #endif
        x--;
        while (s[x] != 1) x--;
        return x;
    }

    /* For an h x w block of the image (rows img_stride apart) and of the state buffer (rows
       st_stride apart): st = 1 if lo <= img <= hi (0 if invert), else 0 (1 if invert).
       first[y] / last[y]: the first / last column of block row y in state 1 (first > last if none). */
    static void bn_states(const uint8_t *img, size_t img_stride, uint8_t *st, size_t st_stride, int h, int w,
                          long long lo, long long hi, int invert, int *first, int *last) {
        uint8_t inv = invert ? 1 : 0;
        int x, y;
        if (lo < 0) lo = 0;
        if (hi > 255) hi = 255;
        if (lo > hi) {  /* nothing in range */
            for (y = 0; y < h; y++) {
                memset(st + (size_t)y * st_stride, inv, (size_t)w);
                first[y] = inv ? 0 : w;
                last[y] = inv ? w - 1 : -1;
            }
            return;
        }
        uint8_t l8 = (uint8_t)lo, span = (uint8_t)(hi - lo);
    #if defined(__SSE2__)
        __m128i vlo = _mm_set1_epi8((char)l8), vspan = _mm_set1_epi8((char)span);
        __m128i vone = _mm_set1_epi8(1), vinv = _mm_set1_epi8((char)inv);
    #endif
        for (y = 0; y < h; y++) {
            const uint8_t *src = img + (size_t)y * img_stride;
            uint8_t *dst = st + (size_t)y * st_stride;
            int any = 0;
            x = 0;
    #if defined(__SSE2__)
            __m128i acc = _mm_setzero_si128();
            for (; x + 16 <= w; x += 16) {
                __m128i v = _mm_loadu_si128((const __m128i *)(src + x));
                __m128i d = _mm_sub_epi8(v, vlo);
                __m128i m = _mm_cmpeq_epi8(_mm_min_epu8(d, vspan), d);  /* lo <= v <= hi */
                __m128i r = _mm_xor_si128(_mm_and_si128(m, vone), vinv);
                acc = _mm_or_si128(acc, r);
                _mm_storeu_si128((__m128i *)(dst + x), r);
            }
            any = _mm_movemask_epi8(_mm_cmpeq_epi8(acc, _mm_setzero_si128())) != 0xFFFF;
    #endif
            for (; x < w; x++) {
                uint8_t r = (uint8_t)(((uint8_t)(src[x] - l8) <= span) ^ inv);
                dst[x] = r;
                any |= r;
            }
            if (!any) { first[y] = w; last[y] = -1; continue; }
            first[y] = bn_first1(dst, w);
            last[y] = bn_last1(dst, w);
        }
    }

    /* The next seed x >= x (x, x + xs, ...) of row s (width w) in state 1, or -1. */
    static inline int bn_next_seed(const uint8_t *s, int x, int w, int xs) {
    #if BN_SWAR
        int step = ((8 + xs - 1) / xs) * xs;
        if (xs < 8) {
            while (x <= w - 8) {
                if (bn_load(s + x) & BN_ONES) break;  /* some unfilled member among x .. x+7 */
                x += step;
            }
        }
    #endif
        while (x < w) {
            if (s[x] == 1) return x;
            if (w - x <= xs) break;
            x += xs;
    #if BN_SWAR
            if (xs < 8) {
                while (x <= w - 8 && !(bn_load(s + x) & BN_ONES)) x += step;
            }
    #endif
        }
        return -1;
    }

    /* Largest r <= last with s[x+1 .. r] all unfilled members. */
    static inline int bn_right(const uint8_t *s, int x, int last) {
        int r = x;
    #if BN_SWAR
        while (r + 8 <= last) {
            uint64_t d = bn_load(s + r + 1) ^ BN_ONES;
            if (d) return r + (__builtin_ctzll(d) >> 3);
            r += 8;
        }
    #endif
        while (r < last && s[r + 1] == 1) r++;
        return r;
    }

    /* Smallest l >= 0 with s[l .. x-1] all unfilled members. */
    static inline int bn_left(const uint8_t *s, int x) {
        int l = x;
    #if BN_SWAR
        while (l >= 8) {
            uint64_t d = bn_load(s + l - 8) ^ BN_ONES;
            if (d) return l - (__builtin_clzll(d) >> 3);
            l -= 8;
        }
    #endif
        while (l > 0 && s[l - 1] == 1) l--;
        return l;
    }

    /* Scan s[from .. right] (from >= left) for the first unfilled member: its index, or -1.
       Adds to *perim the non-members met before it, except at left and right. */
    static inline int bn_scan(const uint8_t *s, int from, int left, int right, int64_t *perim) {
        int i = from;
        int64_t p = 0;
        if (i > right) return -1;
        if (i == left) {
            if (s[i] == 1) return i;
            i++;
        }
        while (i < right) {
    #if BN_SWAR
            if (i + 8 <= right) {
                uint64_t w8 = bn_load(s + i);
                if (!(w8 & BN_ONES)) {  /* bytes 0 or 2: count the zeros */
                    p += 8 - (int64_t)(((w8 >> 1) * BN_ONES) >> 56);
                    i += 8;
                    continue;
                }
            }
    #endif
            if (s[i] == 1) { *perim += p; return i; }
            if (s[i] == 0) p++;
            i++;
        }
        if (i == right && s[i] == 1) { *perim += p; return i; }
        *perim += p;
        return -1;
    }
    """
    void bn_states(const uint8_t* img, size_t img_stride, uint8_t* st, size_t st_stride, int h, int w,
                   long long lo, long long hi, int invert, int* first, int* last) nogil
    int bn_next_seed(const uint8_t* s, int x, int w, int xs) nogil
    int bn_right(const uint8_t* s, int x, int last) nogil
    int bn_left(const uint8_t* s, int x) nogil
    int bn_scan(const uint8_t* s, int start, int left, int right, int64_t* perim) nogil
    float bn_cosf(float r) nogil
    float bn_sinf(float r) nogil


cdef enum:
    NC = 20  # FIND_BLOBS_CORNERS_RESOLUTION

cdef float COS_T[NC]
cdef float SIN_T[NC]
cdef int SEL_T[NC]  # which span x each angle uses: 0 = left, 1 = integer mean, 2 = right


def _table_value(v):
    """A sin/cos table entry: printed with 6 decimals, parsed as float32 (on assignment)."""
    return float("%f" % v)


cdef int _i
for _i in range(NC):
    COS_T[_i] = _table_value(math.cos(math.radians(18 * _i)))
    SIN_T[_i] = _table_value(math.sin(math.radians(18 * _i)))
    SEL_T[_i] = 0 if COS_T[_i] > 0 else (1 if COS_T[_i] == 0 else 2)

cdef float F_PI = <float>3.14159265
cdef float F_PI_2 = <float>1.57079632
cdef float F_PI_4 = <float>0.78539816
cdef float F_TWO_PI = <float>2.0 * F_PI
cdef float F_ATAN_HI = <float>2.414213562373095
cdef float F_ATAN_LO = <float>0.4142135623730950
cdef float F_K0 = <float>8.05374449538e-2
cdef float F_K1 = <float>1.38776856032e-1
cdef float F_K2 = <float>1.99777106478e-1
cdef float F_K3 = <float>3.33329491539e-1
cdef float F_ONE = <float>1.0
cdef float F_TWO = <float>2.0
cdef float F_ZERO = <float>0.0
cdef float F_FOUR = <float>4.0


def tables():
    """(cos table, sin table) as Python floats (for the tests)."""
    return tuple(COS_T[i] for i in range(NC)), tuple(SIN_T[i] for i in range(NC))


# --------------------------------------------------------------------------- float32 maths


cdef inline float fast_atanf(float xx) noexcept nogil:
    cdef float x = -xx if xx < F_ZERO else xx
    cdef float y, z, t, a, b
    if x > F_ATAN_HI:
        y = F_PI_2
        a = F_ONE / x
        x = -a
    elif x > F_ATAN_LO:
        y = F_PI_4
        a = x + (-F_ONE)
        b = x + F_ONE
        x = a / b
    else:
        y = F_ZERO
    z = x * x
    t = fmaf(F_K0, z, -F_K1)
    t = fmaf(t, z, F_K2)
    t = fmaf(t, z, -F_K3)
    t = t * z
    a = fmaf(t, x, x)
    y = y + a
    return -y if xx < F_ZERO else y


cdef inline float fast_atan2f(float y, float x) noexcept nogil:
    cdef float q, a
    if x > F_ZERO and y >= F_ZERO:
        q = y / x
        return fast_atanf(q)
    if x < F_ZERO and y >= F_ZERO:
        q = (-y) / x
        a = fast_atanf(q)
        return F_PI + (-a)
    if x < F_ZERO and y < F_ZERO:
        q = y / x
        a = fast_atanf(q)
        return F_PI + a
    if x > F_ZERO and y < F_ZERO:
        q = (-y) / x
        a = fast_atanf(q)
        return F_TWO_PI + (-a)
    if y == F_ZERO:
        return F_ZERO
    return F_PI if y > F_ZERO else -F_PI


cdef inline float cosf_(float r) noexcept nogil:
    return bn_cosf(r)


cdef inline float sinf_(float r) noexcept nogil:
    return bn_sinf(r)


cdef inline float calc_roundness(float a, float b, float c) noexcept nogil:
    cdef float amc = a + (-c)
    cdef float sq = amc * amc
    cdef float d2 = fmaf(b, b, sq)
    cdef float div = <float>sqrt(<double>d2)
    cdef float rsin = F_ZERO
    cdef float rcos = F_ZERO
    if div != F_ZERO:
        rsin = b / div
        rcos = amc / div
    cdef float apc = a + c
    cdef float add = apc / F_TWO
    cdef float cos_mul = amc / F_TWO
    cdef float sin_mul = b / F_TWO
    cdef float cc = rcos * cos_mul
    cdef float p = add + cc
    cdef float m = add + (-cc)
    cdef float r[4]
    r[0] = fmaf(rsin, sin_mul, p)
    r[1] = fmaf(-rsin, sin_mul, p)
    r[2] = fmaf(rsin, sin_mul, m)
    r[3] = fmaf(-rsin, sin_mul, m)
    cdef float rmax = r[0]
    cdef float rmin = r[0]
    cdef int k
    for k in range(1, 4):  # Python's max/min: the first extreme wins ties
        if r[k] > rmax:
            rmax = r[k]
        if r[k] < rmin:
            rmin = r[k]
    if rmax != F_ZERO:
        return rmin / rmax
    return F_ZERO


cdef inline float corner_z(int x, int y, int i) noexcept nogil:
    cdef float ys = (<float>y) * SIN_T[i]
    return fmaf(<float>x, COS_T[i], ys)


#: Below this, a pixel coordinate makes :func:`span_z`'s double sum exact.
cdef int EXACT_Z_LIMIT = 1 << 24


cdef inline float span_z(int x, float ysin, int i, bint exact) noexcept nogil:
    """``fmaf(float(x), cos_table[i], ysin)`` with ``ysin = float(y * sin_table[i])``, the
    flood's hot corner value, for 0 <= x, y < 2**24.

    With ``exact`` (the image is below EXACT_Z_LIMIT) it is one double multiply-add,
    rounded once to float: the table's non-zero entries are >= 0.309 > 2**-2 in
    magnitude, so x * cos and ysin are multiples of 2**-25, and both are below 2**25:
    the exact sum has at most 50 significant bits and the double sum is exact. One
    rounding of the exact value is what fmaf returns. Otherwise, fmaf."""
    if exact:
        return <float>((<double>x) * (<double>COS_T[i]) + <double>ysin)
    return fmaf(<float>x, COS_T[i], ysin)


cdef inline void rotate_trunc(int x, int y, float c, float s, int cx, int cy, int* ox, int* oy) noexcept nogil:
    """``point_rotate`` with cosf/sinf given: rotate about (cx, cy), truncate."""
    cdef float px = <float>(x - cx)
    cdef float py = <float>(y - cy)
    cdef float ys = py * s
    cdef float yc = py * c
    cdef float fx = fmaf(px, c, -ys)
    cdef float fy = fmaf(px, s, yc)
    cdef float nx = fx + <float>cx
    cdef float ny = fy + <float>cy
    ox[0] = <int>nx
    oy[0] = <int>ny


cdef inline int64_t sat16(int64_t v) noexcept nogil:
    return -32768 if v < -32768 else (32767 if v > 32767 else v)


cdef inline int64_t usat15(int64_t v) noexcept nogil:
    return 0 if v < 0 else (32767 if v > 32767 else v)


cdef inline int32_t wrap32(uint64_t v) noexcept nogil:
    return <int32_t>(<uint32_t>v)


# --------------------------------------------------------------------------- flood fill


cdef struct Frame:
    int y
    int left
    int right
    int top_left
    int bot_left


cdef struct Raw:
    int x
    int y
    int w
    int h
    int64_t pixels
    int64_t perimeter
    int64_t code
    int64_t count
    int crx[NC]
    int cry[NC]
    float cxf
    float cyf
    float rotation
    float roundness
    float cx_acc
    float cy_acc
    float rot_acc_x
    float rot_acc_y
    float round_acc


cdef struct Fill:
    int64_t pixels
    int64_t perimeter
    int64_t sx
    int64_t sy
    int64_t sxx
    int64_t sxy
    int64_t syy
    int x1
    int y1
    int x2
    int y2
    int crx[NC]
    int cry[NC]


cdef struct Ctx:
    # Pixel states (see bn_states: 0 not a member, 1 to fill, 2 filled) of the scan window
    # with a frame of 0s around it: image pixel (x, y) is st[(y - oy) * stride + x - ox],
    # for ox <= x <= ox + stride - 1 and oy <= y <= oy + (window height + 1).
    uint8_t* st
    int ox  # the window's x0 - 1
    int oy  # the window's y0 - 1
    int stride  # the window's width + 2
    int w  # the image's width and height (the initial corners, the top and bottom rows)
    int h
    bint exact_z  # both below EXACT_Z_LIMIT (see span_z)
    Frame* stack
    Py_ssize_t cap


cdef int push(Ctx* c, Py_ssize_t sp, int y, int left, int right, int top_left, int bot_left) noexcept nogil:
    cdef Frame* grown
    cdef Py_ssize_t cap
    if sp >= c.cap:
        cap = c.cap * 2
        grown = <Frame*>realloc(c.stack, cap * sizeof(Frame))
        if grown == NULL:
            return -1
        c.stack = grown
        c.cap = cap
    c.stack[sp].y = y
    c.stack[sp].left = left
    c.stack[sp].right = right
    c.stack[sp].top_left = top_left
    c.stack[sp].bot_left = bot_left
    return 0


cdef inline uint8_t* state_row(Ctx* c, int y) noexcept nogil:
    """Row y of the state buffer, indexed by x - c.ox."""
    return c.st + <Py_ssize_t>(y - c.oy) * c.stride


cdef int flood(Ctx* c, int x, int y, Fill* f) noexcept nogil:
    """Fill the component of seed (x, y) (state 1); returns -1 when out of memory.

    Image coordinates throughout; the state buffer is read at x - ox (the window's frame
    of 0s stops every span and scan where the whole image's non-members would)."""
    cdef int W = c.w
    cdef int H = c.h
    cdef int ox = c.ox
    cdef int xlast = c.ox + c.stride - 2  # the window's last column
    cdef uint8_t* srow
    cdef int left, right, top_left, bot_left, i, k, xs, avg
    cdef int64_t cnt, s1, perim = 0, ll, rr, yy
    cdef Py_ssize_t sp = 0
    cdef bint done = False
    cdef float acc[NC]
    cdef float ysin[NC]
    cdef int64_t nn[NC]
    cdef float z, fy
    cdef int64_t n

    f.pixels = 0
    f.sx = 0
    f.sy = 0
    f.sxx = 0
    f.sxy = 0
    f.syy = 0
    f.x1 = x
    f.x2 = x
    f.y1 = y
    f.y2 = y
    for k in range(NC):
        # IM_CLAMP(max * sign(t), 0, max): sign(0) is NaN, which clamps to max.
        f.crx[k] = 0 if COS_T[k] < 0 else W - 1
        f.cry[k] = 0 if SIN_T[k] < 0 else H - 1
        acc[k] = corner_z(f.crx[k], f.cry[k], k)
        nn[k] = 1

    while True:
        # A new span through (x, y): the unfilled members left and right of it.
        srow = state_row(c, y)
        left = bn_left(srow, x - ox) + ox
        right = bn_right(srow, x - ox, xlast - ox) + ox
        memset(srow + (left - ox), 2, right - left + 1)
        if left < f.x1:
            f.x1 = left
        if right > f.x2:
            f.x2 = right
        if y < f.y1:
            f.y1 = y
        if y > f.y2:
            f.y2 = y
        ll = left
        rr = right
        yy = y
        cnt = rr - ll + 1
        s1 = (ll + rr) * cnt // 2
        f.pixels += cnt
        f.sx += s1
        f.sy += yy * cnt
        f.sxx += (rr * (rr + 1) * (2 * rr + 1) - ll * (ll - 1) * (2 * ll - 1)) // 6
        f.sxy += yy * s1
        f.syy += yy * yy * cnt
        perim += 2
        avg = <int>(s1 // cnt)
        fy = <float>y
        for k in range(NC):
            ysin[k] = fy * SIN_T[k]
        for k in range(NC):
            xs = left if SEL_T[k] == 0 else (avg if SEL_T[k] == 1 else right)
            z = span_z(xs, ysin[k], k, c.exact_z)
            if z < acc[k]:
                acc[k] = z
                f.crx[k] = xs
                f.cry[k] = y
                nn[k] = 1
            elif z == acc[k]:
                nn[k] += 1
                n = nn[k]
                f.crx[k] = <int>((xs + (n - 1) * f.crx[k]) // n)
                f.cry[k] = <int>((y + (n - 1) * f.cry[k]) // n)
        top_left = left
        bot_left = left

        # Scan the rows above and below (again after every child, from where it stopped).
        while True:
            if y > 0:
                i = bn_scan(state_row(c, y - 1), top_left - ox, left - ox, right - ox, &perim)
                if i >= 0:
                    i += ox
                    if push(c, sp, y, left, right, i + 1, bot_left) < 0:
                        return -1
                    sp += 1
                    x = i
                    y = y - 1
                    break
            else:
                perim += right - left + 1
            if y < H - 1:
                i = bn_scan(state_row(c, y + 1), bot_left - ox, left - ox, right - ox, &perim)
                if i >= 0:
                    i += ox
                    if push(c, sp, y, left, right, top_left, i + 1) < 0:
                        return -1
                    sp += 1
                    x = i
                    y = y + 1
                    break
            else:
                perim += right - left + 1
            if sp == 0:  # the component is filled
                done = True
                break
            sp -= 1
            y = c.stack[sp].y
            left = c.stack[sp].left
            right = c.stack[sp].right
            top_left = c.stack[sp].top_left
            bot_left = c.stack[sp].bot_left
        if done:
            break
    f.perimeter = perim
    return 0


cdef void to_raw(Fill* f, Raw* b) noexcept nogil:
    """The pre-merge blob of a fill: float32 centroid, rotation, roundness, accumulators."""
    cdef int64_t n = f.pixels
    cdef float fn = <float>n
    cdef float b_mx = (<float>f.sx) / fn
    cdef float b_my = (<float>f.sy) / fn
    cdef int64_t mx = <int64_t>nearbyint(<double>b_mx)
    cdef int64_t my = <int64_t>nearbyint(<double>b_my)
    cdef uint64_t un = <uint64_t>n
    cdef uint64_t umx = <uint64_t>mx
    cdef uint64_t umy = <uint64_t>my
    cdef uint64_t ucx = <uint64_t>f.sx
    cdef uint64_t ucy = <uint64_t>f.sy
    cdef int32_t sa = wrap32(<uint64_t>f.sxx - 2 * umx * ucx + un * umx * umx)
    cdef int32_t sb = wrap32(<uint64_t>f.sxy - (umx * ucy + umy * ucx) + un * umx * umy)
    cdef int32_t sc = wrap32(<uint64_t>f.syy - 2 * umy * ucy + un * umy * umy)
    cdef float rotation = F_ZERO
    cdef float t
    if sa != sc:
        t = fast_atan2f(<float>(2.0 * <double>sb), <float>(<int64_t>sa - <int64_t>sc))
        rotation = t / F_TWO
    cdef float roundness = calc_roundness(<float>sa, <float>sb, <float>sc)
    b.x = f.x1
    b.y = f.y1
    b.w = f.x2 - f.x1 + 1
    b.h = f.y2 - f.y1 + 1
    b.pixels = n
    b.perimeter = f.perimeter
    b.code = 1
    b.count = 1
    memcpy(b.crx, f.crx, sizeof(f.crx))
    memcpy(b.cry, f.cry, sizeof(f.cry))
    b.cxf = b_mx
    b.cyf = b_my
    b.rotation = rotation
    b.roundness = roundness
    b.cx_acc = b_mx * fn
    b.cy_acc = b_my * fn
    b.rot_acc_x = cosf_(rotation) * fn
    b.rot_acc_y = sinf_(rotation) * fn
    b.round_acc = roundness * fn


# --------------------------------------------------------------------------- merge


cdef void merge_into(Raw* cur, Raw* o) noexcept nogil:
    cdef int i, x0, y0, x1, y1
    cdef float z_dst, z_src, t, fn, qy, qx
    for i in range(NC):
        z_dst = corner_z(cur.crx[i], cur.cry[i], i)
        # The firmware multiplies the source's y by cos_table too.
        t = (<float>o.cry[i]) * COS_T[i]
        z_src = fmaf(<float>o.crx[i], COS_T[i], t)
        if z_src < z_dst:
            cur.crx[i] = o.crx[i]
            cur.cry[i] = o.cry[i]
    x0 = cur.x if cur.x < o.x else o.x
    y0 = cur.y if cur.y < o.y else o.y
    x1 = cur.x + cur.w
    if o.x + o.w > x1:
        x1 = o.x + o.w
    y1 = cur.y + cur.h
    if o.y + o.h > y1:
        y1 = o.y + o.h
    cur.x = x0
    cur.y = y0
    cur.w = x1 - x0
    cur.h = y1 - y0
    cur.pixels += o.pixels
    cur.perimeter += o.perimeter
    cur.code |= o.code
    cur.count += o.count
    cur.cx_acc = cur.cx_acc + o.cx_acc
    cur.cy_acc = cur.cy_acc + o.cy_acc
    cur.rot_acc_x = cur.rot_acc_x + o.rot_acc_x
    cur.rot_acc_y = cur.rot_acc_y + o.rot_acc_y
    cur.round_acc = cur.round_acc + o.round_acc
    fn = <float>cur.pixels
    cur.cxf = cur.cx_acc / fn
    cur.cyf = cur.cy_acc / fn
    qy = cur.rot_acc_y / fn
    qx = cur.rot_acc_x / fn
    cur.rotation = fast_atan2f(qy, qx)
    cur.roundness = cur.round_acc / fn


cdef Py_ssize_t merge_all(Raw* blobs, Py_ssize_t n, int64_t margin, Py_ssize_t* out, Py_ssize_t* res) noexcept nogil:
    """The firmware's merge passes; the surviving blob indices end up in ``out``."""
    cdef Py_ssize_t m = n, r, k, t, i, ci
    cdef bint merged_any
    cdef Raw* cur
    cdef Raw* o
    cdef int64_t tx, ty, tw, th
    for i in range(n):
        out[i] = i
    while True:
        merged_any = False
        r = 0
        while m > 0:
            ci = out[0]
            cur = &blobs[ci]
            k = 0
            for t in range(1, m):
                o = &blobs[out[t]]
                tx = sat16(<int64_t>o.x - margin)
                ty = sat16(<int64_t>o.y - margin)
                tw = usat15(<int64_t>o.w + 2 * margin)
                th = usat15(<int64_t>o.h + 2 * margin)
                if cur.x < tx + tw and cur.y < ty + th and tx < cur.x + cur.w and ty < cur.y + cur.h:
                    merge_into(cur, o)
                    merged_any = True
                else:
                    out[k] = out[t]
                    k += 1
            res[r] = ci
            r += 1
            m = k
        for i in range(r):
            out[i] = res[i]
        m = r
        if not merged_any:
            return m


# --------------------------------------------------------------------------- finishing


cdef int64_t min_area_rect(const int* X, const int* Y, int* mx, int* my) noexcept nogil:
    """``point_min_area_rectangle`` of the 20 corners -> 4 points in mx/my.

    The corners of a blob repeat a lot (a box has four), and repeats change nothing, so
    they are skipped: a candidate's box is the min / max of the rotated points (the
    pivot's own corner excepted, as the firmware skips it: a repeat of the pivot's point
    does count), where a repeated point adds nothing; and a candidate depends only on
    its point and its edge's (dx, dy), so one equal to an earlier candidate has the same
    area and cannot be the first minimum.
    """
    cdef int ux[NC]
    cdef int uy[NC]
    cdef int un[NC]  # the distinct corners and how often each occurs
    cdef int nu = 0, i, j, t, rx, ry, minx, maxx, miny, maxy, bi = 0, dx, dy
    cdef int bx0 = 0, bx1 = 0, by0 = 0, by1 = 0
    cdef float r, c, s, br = 0
    cdef int64_t area, best = 0
    cdef bint seen
    for j in range(NC):
        for t in range(nu):
            if ux[t] == X[j] and uy[t] == Y[j]:
                un[t] += 1
                break
        else:
            ux[nu] = X[j]
            uy[nu] = Y[j]
            un[nu] = 1
            nu += 1
    for i in range(NC):
        j = i + 1 if i + 1 < NC else 0
        dx = X[j] - X[i]
        dy = Y[j] - Y[i]
        seen = False
        for t in range(i):
            if X[t] == X[i] and Y[t] == Y[i] and X[t + 1] - X[t] == dx and Y[t + 1] - Y[t] == dy:
                seen = True
                break
        if seen:
            continue
        r = -fast_atan2f(<float>dy, <float>dx)
        c = cosf_(r)
        s = sinf_(r)
        minx = X[i]
        maxx = X[i]
        miny = Y[i]
        maxy = Y[i]
        for t in range(nu):
            if ux[t] == X[i] and uy[t] == Y[i] and un[t] == 1:
                continue  # the pivot's own corner
            rotate_trunc(ux[t], uy[t], c, s, X[i], Y[i], &rx, &ry)
            if rx < minx:
                minx = rx
            if rx > maxx:
                maxx = rx
            if ry < miny:
                miny = ry
            if ry > maxy:
                maxy = ry
        area = (<int64_t>(maxx - minx + 1)) * (<int64_t>(maxy - miny + 1))
        if i == 0 or area < best:  # the first minimum
            best = area
            bi = i
            br = r
            bx0 = minx
            bx1 = maxx
            by0 = miny
            by1 = maxy
    c = cosf_(-br)
    s = sinf_(-br)
    rotate_trunc(bx0, by0, c, s, X[bi], Y[bi], &mx[0], &my[0])
    rotate_trunc(bx1, by0, c, s, X[bi], Y[bi], &mx[1], &my[1])
    rotate_trunc(bx1, by1, c, s, X[bi], Y[bi], &mx[2], &my[2])
    rotate_trunc(bx0, by1, c, s, X[bi], Y[bi], &mx[3], &my[3])
    return best


#: Bits of ``need``: the optional field groups of blobs.find_blobs(fields=...).
NEED_CORNERS = 1
NEED_PERIMETER = 2
NEED_ROTATION = 4
NEED_ROUNDNESS = 8
NEED_ALL = 15
#: The Blob fields, in order (the positional arguments of ``blob_cls``).
FIELDS = ("x", "y", "w", "h", "pixels", "cx", "cy", "cxf", "cyf", "rotation", "roundness", "elongation",
          "density", "compactness", "solidity", "perimeter", "code", "count", "area", "corners", "min_corners")


cdef object finish(Raw* b, int need, object blob_cls, bint plain):
    """The ``py_image.c`` method values of a blob, as a ``blob_cls`` (placeholders outside ``need``)."""
    cdef int64_t area = <int64_t>b.w * b.h
    cdef int mcx[4]
    cdef int mcy[4]
    cdef int i
    cdef int64_t twice
    cdef float farea, q, solidity, per, four_pi_n, per2, compactness, density, elongation
    cdef double nan = math.nan
    cdef dict d
    if need & NEED_CORNERS:
        corners = tuple([(b.crx[i], b.cry[i]) for i in range(NC)])
        min_area_rect(b.crx, b.cry, mcx, mcy)
        min_corners = ((mcx[0], mcy[0]), (mcx[1], mcy[1]), (mcx[2], mcy[2]), (mcx[3], mcy[3]))
        twice = ((<int64_t>mcx[0] * mcy[1] + <int64_t>mcx[1] * mcy[2] + <int64_t>mcx[2] * mcy[3]
                  + <int64_t>mcx[3] * mcy[0])
                 - (<int64_t>mcy[0] * mcx[1] + <int64_t>mcy[1] * mcx[2] + <int64_t>mcy[2] * mcx[3]
                    + <int64_t>mcy[3] * mcx[0]))
        farea = <float>(<double>twice / 2.0)
        if farea == F_ZERO:
            solidity = F_ZERO
        else:
            q = <float>(<double>b.pixels / <double>farea)
            solidity = F_ONE if F_ONE < q else q
        py_solidity = <double>solidity
    else:
        corners = ()
        min_corners = ()
        py_solidity = nan
    if need & NEED_PERIMETER:
        per = <float>b.perimeter
        four_pi_n = (F_FOUR * F_PI) * (<float>b.pixels)
        if b.perimeter != 0:
            per2 = per * per
            compactness = four_pi_n / per2
        else:
            compactness = F_ZERO
        py_perimeter = b.perimeter
        py_compactness = <double>compactness
    else:
        py_perimeter = -1
        py_compactness = nan
    py_rotation = <double>b.rotation if need & NEED_ROTATION else nan
    if need & NEED_ROUNDNESS:
        elongation = F_ONE + (-b.roundness)
        py_roundness = <double>b.roundness
        py_elongation = <double>elongation
    else:
        py_roundness = nan
        py_elongation = nan
    if area != 0:
        density = (<float>b.pixels) / (<float>area)
    else:
        density = F_ZERO
    py_cx = <long long>nearbyint(<double>b.cxf)
    py_cy = <long long>nearbyint(<double>b.cyf)
    if not plain:
        return blob_cls(
            b.x, b.y, b.w, b.h, b.pixels, py_cx, py_cy, <double>b.cxf, <double>b.cyf, py_rotation,
            py_roundness, py_elongation, <double>density, py_compactness, py_solidity,
            py_perimeter, b.code, b.count, area, corners, min_corners,
        )
    # A plain dataclass (no __post_init__, no slots): fill the instance dict directly,
    # in field order, exactly what its generated __init__ does.
    obj = object.__new__(blob_cls)
    d = obj.__dict__
    d["x"] = b.x
    d["y"] = b.y
    d["w"] = b.w
    d["h"] = b.h
    d["pixels"] = b.pixels
    d["cx"] = py_cx
    d["cy"] = py_cy
    d["cxf"] = <double>b.cxf
    d["cyf"] = <double>b.cyf
    d["rotation"] = py_rotation
    d["roundness"] = py_roundness
    d["elongation"] = py_elongation
    d["density"] = <double>density
    d["compactness"] = py_compactness
    d["solidity"] = py_solidity
    d["perimeter"] = py_perimeter
    d["code"] = b.code
    d["count"] = b.count
    d["area"] = area
    d["corners"] = corners
    d["min_corners"] = min_corners
    return obj


# --------------------------------------------------------------------------- entry point


cdef long long clamp(object v, long long bound) except? -1:
    """An integer argument as a C long long, saturated at +-bound (same results)."""
    if v > bound:
        return bound
    if v < -bound:
        return -bound
    return v


def find_blobs(const uint8_t[:, ::1] mask, object pixels_threshold, object area_threshold,
               bint merge, object margin, object x_stride, object y_stride,
               object lo, object hi, bint invert, int need, object blob_cls, bint plain=False,
               object window=None):
    """Blobs of ``mask`` as ``blob_cls`` objects (fields in :data:`FIELDS` order), firmware order.

    Arguments as :func:`balloon_cli.imlib.blobs.find_blobs` (threshold = inclusive
    ``lo``..``hi``; strides >= 1). ``need``: the ``NEED_*`` bits of the optional field
    groups; the fields of the others hold blobs.py's placeholders (perimeter -1, NaN
    floats, empty corner tuples). ``plain=True`` promises that ``blob_cls`` is a
    dataclass with exactly :data:`FIELDS`, an instance ``__dict__`` and no
    ``__post_init__``: its objects are then built without calling ``__init__``.

    ``window=(x0, y0, x1, y1)`` (clipped to the image; default the whole image) promises
    that every member pixel has x0 <= x < x1 and y0 <= y < y1: only that block of the
    mask is read, the rest counts as non-members. The results are those of the whole
    image (then the promise holds): the fill never leaves a component's pixels and the
    non-members next to them, which the window and its frame of 0s hold; what depends
    on the image's size (the initial corners, the perimeter of spans on the top and
    bottom rows) still uses the whole image's; the seeds are the same grid points.
    """
    cdef int H = <int>mask.shape[0]
    cdef int W = <int>mask.shape[1]
    # Integers (Python ints or numpy integers): pixel counts, areas and boxes are far
    # below the saturation points, so the results equal those of the exact values.
    cdef long long c_pixels = clamp(pixels_threshold, 1LL << 62)
    cdef long long c_area = clamp(area_threshold, 1LL << 62)
    cdef long long c_margin = clamp(margin, 1LL << 40)
    cdef long long c_xs = clamp(x_stride, 1LL << 30)
    cdef long long c_ys = clamp(y_stride, 1LL << 30)
    cdef long long c_lo = clamp(lo, 256)
    cdef long long c_hi = clamp(hi, 256)
    if H <= 0 or W <= 0:
        return []
    if c_xs < 1 or c_ys < 1:
        raise ValueError("x_stride and y_stride must be >= 1")
    cdef int x0 = 0, y0 = 0, x1 = W, y1 = H
    if window is not None:
        x0 = <int>min(max(window[0], 0), W)
        y0 = <int>min(max(window[1], 0), H)
        x1 = <int>min(max(window[2], 0), W)
        y1 = <int>min(max(window[3], 0), H)
        if x1 <= x0 or y1 <= y0:
            return []
    cdef int ww = x1 - x0, wh = y1 - y0
    cdef Ctx c
    cdef int x, y, xs, ys, r
    cdef int64_t seed_row
    cdef Py_ssize_t nb = 0, cap_b = 16, nout, i
    cdef Raw* blobs = NULL
    cdef Raw* grown
    cdef Py_ssize_t* order = NULL
    cdef Py_ssize_t* res = NULL
    cdef Fill f
    cdef uint8_t* srow
    cdef int err = 0
    cdef int* first = NULL
    cdef int* last = NULL
    xs = <int>c_xs
    ys = <int>c_ys
    c.w = W
    c.h = H
    c.exact_z = W < EXACT_Z_LIMIT and H < EXACT_Z_LIMIT
    c.ox = x0 - 1
    c.oy = y0 - 1
    c.stride = ww + 2
    c.cap = 256
    c.st = <uint8_t*>malloc(<size_t>(wh + 2) * <size_t>c.stride)
    c.stack = <Frame*>malloc(c.cap * sizeof(Frame))
    blobs = <Raw*>malloc(cap_b * sizeof(Raw))
    first = <int*>malloc(2 * <size_t>wh * sizeof(int))  # per window row, image columns
    last = first + wh
    try:
        if c.st == NULL or c.stack == NULL or blobs == NULL or first == NULL:
            raise MemoryError()
        with nogil:
            # The frame of 0s (non-members) around the window, then its states.
            memset(c.st, 0, c.stride)
            memset(c.st + <Py_ssize_t>(wh + 1) * c.stride, 0, c.stride)
            for r in range(1, wh + 1):
                c.st[<Py_ssize_t>r * c.stride] = 0
                c.st[<Py_ssize_t>r * c.stride + ww + 1] = 0
            bn_states(&mask[y0, x0], <size_t>mask.strides[0], c.st + c.stride + 1, <size_t>c.stride,
                      wh, ww, c_lo, c_hi, invert, first, last)
            for r in range(wh):
                first[r] += x0
                last[r] += x0
            seed_row = ((<int64_t>y0 + ys - 1) // ys) * ys  # the first seed row in the window
            y = <int>seed_row if seed_row < y1 else y1
            while y < y1 and err == 0:
                if first[y - y0] > last[y - y0]:  # no member in this row
                    if y1 - y <= ys:
                        break
                    y += ys
                    continue
                srow = state_row(&c, y)
                x = y % xs
                if x < first[y - y0]:  # the first seed at or after the row's first member
                    x += ((first[y - y0] - x + xs - 1) // xs) * xs
                while True:
                    x = bn_next_seed(srow, x - c.ox, last[y - y0] + 1 - c.ox, xs)
                    if x < 0:
                        break
                    x += c.ox
                    if flood(&c, x, y, &f) < 0:
                        err = 1
                        break
                    if (<int64_t>(f.x2 - f.x1 + 1)) * (f.y2 - f.y1 + 1) >= c_area and f.pixels >= c_pixels:
                        if nb >= cap_b:
                            grown = <Raw*>realloc(blobs, 2 * cap_b * sizeof(Raw))
                            if grown == NULL:
                                err = 1
                                break
                            blobs = grown
                            cap_b *= 2
                        to_raw(&f, &blobs[nb])
                        nb += 1
                    # the seed is filled now: bn_next_seed moves on from it
                if y1 - y <= ys:
                    break
                y += ys
        if err:
            raise MemoryError()
        if nb == 0:
            return []
        order = <Py_ssize_t*>malloc(nb * sizeof(Py_ssize_t))
        res = <Py_ssize_t*>malloc(nb * sizeof(Py_ssize_t))
        if order == NULL or res == NULL:
            raise MemoryError()
        if merge:
            with nogil:
                nout = merge_all(blobs, nb, c_margin, order, res)
        else:
            nout = nb
            for i in range(nb):
                order[i] = i
        return [finish(&blobs[order[i]], need, blob_cls, plain) for i in range(nout)]
    finally:
        free(c.st)
        free(first)
        free(c.stack)
        free(blobs)
        free(order)
        free(res)
