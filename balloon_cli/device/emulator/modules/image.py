"""The OpenMV ``image`` module on the emulator, backed by :mod:`balloon_cli.imlib`.

``image.Image`` holds an RGB565 (uint16) or GRAYSCALE (uint8) numpy array. The maths that the
tracker depends on (LAB, ``get_statistics``, ``binary``, morphology, ``find_blobs``) is the
bit-exact host re-implementation in ``balloon_cli.imlib``, imported lazily; drawing uses OpenCV.
"""

from __future__ import annotations

import struct

import numpy as np

from ..camera import GRAYSCALE, JPEG, RGB565
from .factory import new_module


def _imlib():
    try:
        from balloon_cli import imlib
    except ImportError as exc:  # pragma: no cover - imlib ships with the package
        raise RuntimeError(f"image maths unavailable in the emulator: {exc}") from None
    return imlib


#: How many cells of one grid a script may ask for one by one before the whole grid is
#: computed at once (the sampler asks for 9, the detector for every cell).
_PER_CELL_ASKS = 16


class Statistics:
    """``img.get_statistics()`` result: every field is a method, as on the board.

    The means come from imlib's exact fast path (``grid_means``, equal to ``statistics()``'s
    means): ``means`` when the image already computed them for a grid the ROI is a cell of,
    else the ROI as a one-cell grid. The other fields are computed in full on first use.
    """

    def __init__(self, image, roi, means=None) -> None:
        self._image, self._roi, self._means, self._full = image, roi, means, None
        self._clipped = None
        if means is None:
            from balloon_cli.imlib.stats import clip_roi

            # ValueError now, as the board raises at once; kept for the means.
            self._clipped = clip_roi(image._a.shape, roi)

    @property
    def _lab(self):
        return self._image._lab_array()

    def _mean(self, channel: int) -> int:
        if self._means is None or self._means[channel] is None:
            from balloon_cli.imlib.stats import clip_roi

            pixels = self._image._a
            x, y, w, h = self._clipped or clip_roi(pixels.shape, self._roi)
            if channel and pixels.dtype == np.uint16:  # A/B: the fused exact path on the ROI
                a, b = _imlib().ab_cell_means_rgb565(pixels[y:y + h, x:x + w])
                self._means = [None if self._means is None else self._means[0], int(a), int(b)]
            else:
                block = self._lab[y:y + h, x:x + w]
                self._means = [int(v) for v in _imlib().grid_means(block, 1, 1)[0, 0]]
        return self._means[channel]

    def l_mean(self):
        return self._mean(0)

    def a_mean(self):
        return self._mean(1)

    def b_mean(self):
        return self._mean(2)

    @property
    def _stats(self):
        if self._full is None:
            self._full = _imlib().statistics(self._lab, self._roi)
        return self._full

    def __getattr__(self, name: str):
        if name.startswith("_"):
            raise AttributeError(name)
        value = getattr(self._stats, name)
        return lambda: value

    def __repr__(self) -> str:
        s = self._stats
        return (f"{{\"l_mean\":{s.l_mean}, \"l_median\":{s.l_median}, \"a_mean\":{s.a_mean}, "
                f"\"a_median\":{s.a_median}, \"b_mean\":{s.b_mean}, \"b_median\":{s.b_median}}}")


class Blob:
    """A v4.x blob: ``x() y() w() h() cx() cy() pixels() area() rect() density() …``."""

    def __init__(self, blob) -> None:
        self._b = blob

    def rect(self):
        return self._b.rect()

    def x(self):
        return self._b.x

    def y(self):
        return self._b.y

    def w(self):
        return self._b.w

    def h(self):
        return self._b.h

    def pixels(self):
        return self._b.pixels

    def area(self):
        return self._b.area

    def cx(self):
        return self._b.cx

    def cy(self):
        return self._b.cy

    def cxf(self):
        return self._b.cxf

    def cyf(self):
        return self._b.cyf

    def rotation(self):
        return self._b.rotation

    def roundness(self):
        return self._b.roundness

    def elongation(self):
        return self._b.elongation

    def density(self):
        return self._b.density

    def compactness(self):
        return self._b.compactness

    def solidity(self):
        return self._b.solidity

    def perimeter(self):
        return self._b.perimeter

    def code(self):
        return self._b.code

    def count(self):
        return self._b.count

    def corners(self):
        return [self._b.corners[i] for i in (0, 5, 10, 15)]

    def min_corners(self):
        return list(self._b.min_corners)

    def __getitem__(self, i):
        b = self._b
        return (b.x, b.y, b.w, b.h, b.pixels, b.cx, b.cy, b.rotation, b.code, b.count)[i]

    def __len__(self):
        return 10

    def __repr__(self):
        b = self._b
        return (f"{{\"x\":{b.x}, \"y\":{b.y}, \"w\":{b.w}, \"h\":{b.h}, \"pixels\":{b.pixels}, "
                f"\"cx\":{b.cx}, \"cy\":{b.cy}, \"rotation\":{b.rotation:f}, \"code\":{b.code}, \"count\":{b.count}}}")


class JpegImage(bytearray):
    """What ``img.compress()`` returns: the JPEG bytes (usable with ``binascii``) plus sizes."""

    def __init__(self, data: bytes, width: int, height: int) -> None:
        super().__init__(data)
        self._w, self._h = width, height

    def width(self):
        return self._w

    def height(self):
        return self._h

    def size(self):
        return len(self)

    def format(self):
        return JPEG

    def bytearray(self):
        return bytearray(self)


class Image:
    """An OpenMV image: ``Image(w, h, image.GRAYSCALE)`` or what ``sensor.snapshot()`` returns."""

    def __init__(self, width, height=None, pixformat=RGB565, *args, **kwargs) -> None:
        if isinstance(width, str):
            raise OSError(2, "ENOENT")  # loading files is not emulated
        shape = (int(height), int(width))
        # firmware memory is not cleared: scripts must clear() before drawing (openmv-imlib.md §3)
        rng = np.random.default_rng(shape[0] * 7919 + shape[1])
        if pixformat == GRAYSCALE:
            self._a = rng.integers(0, 256, shape, dtype=np.uint8)
        else:
            self._a = rng.integers(0, 65536, shape, dtype=np.uint16)
        self._lab = None
        self._grids = {}
        self._grid_asks = {}

    @classmethod
    def _wrap(cls, array: np.ndarray) -> "Image":
        img = cls.__new__(cls)
        img._a = array
        img._lab = None
        img._grids = {}
        img._grid_asks = {}
        return img

    # -- geometry --------------------------------------------------------------------------
    def width(self):
        return int(self._a.shape[1])

    def height(self):
        return int(self._a.shape[0])

    def format(self):
        return GRAYSCALE if self._a.dtype == np.uint8 else RGB565

    def size(self):
        return int(self._a.nbytes)

    def bytearray(self):
        return bytearray(self._a.astype("<u2").tobytes() if self._a.dtype == np.uint16 else self._a.tobytes())

    def copy(self, *args, **kwargs):
        return type(self)._wrap(self._a.copy())

    def _changed(self) -> "Image":
        self._lab = None
        self._grids = {}
        self._grid_asks = {}
        return self

    # -- pixels ----------------------------------------------------------------------------
    def _color(self, color):
        if color is None:
            return 255 if self._a.dtype == np.uint8 else 0xFFFF
        if isinstance(color, (tuple, list)):
            r, g, b = (int(c) for c in color)
            if self._a.dtype == np.uint8:
                return int(round(0.299 * r + 0.587 * g + 0.114 * b))
            return ((r >> 3) << 11) | ((g >> 2) << 5) | (b >> 3)
        return int(color)

    def get_pixel(self, x, y):
        if not (0 <= x < self.width() and 0 <= y < self.height()):
            return None
        v = int(self._a[y, x])
        if self._a.dtype == np.uint8:
            return v
        r5, g6, b5 = v >> 11, (v >> 5) & 0x3F, v & 0x1F
        return ((r5 << 3) | (r5 >> 2), (g6 << 2) | (g6 >> 4), (b5 << 3) | (b5 >> 2))

    def set_pixel(self, x, y, color):
        if 0 <= x < self.width() and 0 <= y < self.height():
            self._a[y, x] = self._color(color)
        return self._changed()

    def clear(self, mask=None):
        self._a[...] = 0
        return self._changed()

    # -- statistics (imlib) ----------------------------------------------------------------
    def _lab_array(self):
        if self._lab is None:
            if self._a.dtype == np.uint8:
                gray = self._a.astype(np.int16)
                lab = np.zeros(self._a.shape + (3,), np.int8)
                lab[..., 0] = (gray * 100 // 255).astype(np.int8)
                self._lab = lab
            else:
                self._lab = _imlib().rgb565_to_lab(self._a)
        return self._lab

    def get_statistics(self, roi=None, thresholds=None, invert=False, **kwargs):
        return Statistics(self, roi, self._cell_means(roi))

    def _cell_means(self, roi):
        """[L, A, B] means of `roi` if it is a cell of a grid of equal cells from (0, 0), else None.

        The detector asks for every cell of its grid in turn: the whole grid is computed at the
        first cell (one integral image) and the rest are look-ups, until the image changes.
        """
        try:
            x, y, w, h = roi
        except (TypeError, ValueError):
            return None
        if not (type(x) is int and type(y) is int and type(w) is int and type(h) is int):
            return None
        if w <= 0 or h <= 0 or x < 0 or y < 0 or x % w or y % h:
            return None
        height, width = self._a.shape
        if x + w > width or y + h > height:
            return None
        table = self._grids.get((w, h))
        if table is None:
            # A script that reads a few cells (the sampler's 3x3 block) pays per cell; one that
            # reads a whole grid (the detector's 216 cells) gets the grid in one pass.
            asked = self._grid_asks[(w, h)] = self._grid_asks.get((w, h), 0) + 1
            if asked <= _PER_CELL_ASKS:
                return None
            if self._a.dtype == np.uint16:
                # A and B straight from RGB565 (imlib's fused exact path); L only if asked for.
                table = _imlib().ab_grid_means_rgb565(self._a, height // h, width // w)
            else:
                table = _imlib().grid_means(self._lab_array(), height // h, width // w)
            self._grids[(w, h)] = table
        cell = table[y // h, x // w].tolist()
        return [None, *cell] if len(cell) == 2 else cell

    get_stats = get_statistics

    # -- binary and morphology ---------------------------------------------------------------
    def _mask(self, thresholds, invert=False):
        lib = _imlib()
        member = np.zeros(self._a.shape, bool)
        for t in thresholds:
            if self._a.dtype == np.uint8:
                lo, hi = int(t[0]), int(t[1]) if len(t) > 1 else 255
                member |= lib.binary(self._a, min(lo, hi), max(lo, hi)) > 0
            else:
                lab = self._lab_array().astype(np.int16)
                t = list(t) + [127] * (6 - len(t))
                ok = np.ones(self._a.shape, bool)
                for ch in range(3):
                    lo, hi = sorted((int(t[2 * ch]), int(t[2 * ch + 1])))
                    ok &= (lab[..., ch] >= lo) & (lab[..., ch] <= hi)
                member |= ok
        return member ^ bool(invert)

    def binary(self, thresholds, invert=False, zero=False, mask=None, to_bitmap=False, copy=False):
        member = self._mask(thresholds, invert)
        target = self.copy() if copy else self
        on = 255 if self._a.dtype == np.uint8 else 0xFFFF
        if zero:
            target._a[member] = 0
        else:
            target._a[...] = np.where(member, on, 0).astype(self._a.dtype)
        return target._changed()

    def _morph(self, op, size, threshold):
        lib = _imlib()
        if self._a.dtype == np.uint8:
            self._a[...] = getattr(lib, op)(self._a, int(size), int(threshold))
        else:
            gray = np.where(self._a > 0, 255, 0).astype(np.uint8)
            self._a[...] = np.where(getattr(lib, op)(gray, int(size), int(threshold)) > 0, 0xFFFF, 0)
        return self._changed()

    def erode(self, size, threshold=0, mask=None):
        return self._morph("erode", size, threshold)

    def dilate(self, size, threshold=0, mask=None):
        return self._morph("dilate", size, threshold)

    def open(self, size, threshold=0, mask=None):
        return self._morph("open_", size, threshold)

    def close(self, size, threshold=0, mask=None):
        return self._morph("close", size, threshold)

    # -- blobs ---------------------------------------------------------------------------------
    def find_blobs(self, thresholds, invert=False, roi=None, x_stride=2, y_stride=1, area_threshold=10,
                   pixels_threshold=10, merge=False, margin=0, **kwargs):
        lib = _imlib()
        if self._a.dtype == np.uint8 and len(thresholds) == 1:
            lo, hi = sorted((int(thresholds[0][0]), int(thresholds[0][1])))
            gray, threshold = self._a, (lo, hi)
        else:
            gray = np.where(self._mask(thresholds), 255, 0).astype(np.uint8)
            threshold, invert = (255, 255), False
        if roi is not None:
            x, y, w, h = (int(v) for v in roi)
            clipped = np.zeros_like(gray)
            clipped[max(y, 0):y + h, max(x, 0):x + w] = gray[max(y, 0):y + h, max(x, 0):x + w]
            gray = clipped if threshold != (0, 0) else gray
        blobs = lib.find_blobs(gray, pixels_threshold=pixels_threshold, area_threshold=area_threshold,
                               merge=merge, margin=margin, x_stride=x_stride, y_stride=y_stride,
                               threshold=threshold, invert=invert)
        return [Blob(b) for b in blobs]

    # -- drawing (OpenCV) --------------------------------------------------------------------------
    def _draw(self, fn, *args, **kwargs):
        import cv2

        target = np.ascontiguousarray(self._a)
        getattr(cv2, fn)(target, *args, **kwargs)
        self._a = target
        return self._changed()

    def draw_rectangle(self, x, y=None, w=None, h=None, color=None, thickness=1, fill=False):
        if isinstance(x, (tuple, list)):
            x, y, w, h = x
        c = self._color(color)
        if w <= 0 or h <= 0:
            return self
        if fill:
            x0, y0 = max(int(x), 0), max(int(y), 0)
            self._a[y0:max(int(y + h), 0), x0:max(int(x + w), 0)] = c
            return self._changed()
        return self._draw("rectangle", (int(x), int(y)), (int(x + w - 1), int(y + h - 1)), int(c), int(thickness))

    def draw_line(self, x0, y0=None, x1=None, y1=None, color=None, thickness=1):
        if isinstance(x0, (tuple, list)):
            x0, y0, x1, y1 = x0
        return self._draw("line", (int(x0), int(y0)), (int(x1), int(y1)), int(self._color(color)), int(thickness))

    def draw_cross(self, x, y=None, color=None, size=5, thickness=1):
        if isinstance(x, (tuple, list)):
            x, y = x
        self.draw_line(x - size, y, x + size, y, color, thickness)
        return self.draw_line(x, y - size, x, y + size, color, thickness)

    def draw_circle(self, x, y=None, radius=None, color=None, thickness=1, fill=False):
        if isinstance(x, (tuple, list)):
            x, y, radius = x
        return self._draw("circle", (int(x), int(y)), int(radius), int(self._color(color)),
                          -1 if fill else int(thickness))

    def draw_string(self, x, y, text, color=None, scale=1, *args, **kwargs):
        import cv2

        # cv2.putText draws on 8-bit images only: draw a stencil, then paint RGB565 or GRAY pixels
        stencil = np.zeros(self._a.shape, np.uint8)
        cv2.putText(stencil, str(text), (int(x), int(y) + int(8 * scale)), cv2.FONT_HERSHEY_PLAIN,
                    0.7 * float(scale), 255, 1)
        self._a[stencil > 0] = self._color(color)
        return self._changed()

    # -- conversion and output --------------------------------------------------------------------
    def _rgb888(self) -> np.ndarray:
        if self._a.dtype == np.uint8:
            return np.repeat(self._a[..., None], 3, axis=2)
        v = self._a.astype(np.uint16)
        r5, g6, b5 = v >> 11, (v >> 5) & 0x3F, v & 0x1F
        return np.stack([(r5 << 3) | (r5 >> 2), (g6 << 2) | (g6 >> 4), (b5 << 3) | (b5 >> 2)], -1).astype(np.uint8)

    def to_grayscale(self, copy=False):
        rgb = self._rgb888().astype(np.float32)
        gray = np.clip(rgb @ np.array([0.299, 0.587, 0.114], np.float32) + 0.5, 0, 255).astype(np.uint8)
        if copy:
            return type(self)._wrap(gray)
        self._a = gray
        return self._changed()

    def compress(self, quality=50, **kwargs):
        import cv2

        ok, data = cv2.imencode(".jpg", self._rgb888()[..., ::-1], [cv2.IMWRITE_JPEG_QUALITY, int(quality)])
        return JpegImage(data.tobytes(), self.width(), self.height())

    def save(self, path, roi=None, quality=50):
        data = self._encode(str(path), quality)
        with self._runtime_open(path) as f:
            f.write(data)
        return self

    def _encode(self, path: str, quality) -> bytes:
        import cv2

        lower = path.lower()
        if lower.endswith(".bmp"):
            return _bmp(self._a)
        if lower.endswith((".jpg", ".jpeg")):
            return bytes(self.compress(quality))
        ok, data = cv2.imencode(".png" if lower.endswith(".png") else ".ppm", self._rgb888()[..., ::-1])
        return data.tobytes()

    _runtime_open = None  # set per runtime by make_image

    def __repr__(self):
        kind = "grayscale" if self._a.dtype == np.uint8 else "rgb565"
        return f'{{"w":{self.width()}, "h":{self.height()}, "type"="{kind}", "size":{self.size()}}}'


def _bmp(array: np.ndarray) -> bytes:
    """16-bit BI_BITFIELDS BMP (masks F800/07E0/001F) for RGB565, 8-bit paletted for GRAYSCALE."""
    h, w = array.shape
    if array.dtype == np.uint16:
        row = (w * 2 + 3) & ~3
        pixels = np.zeros((h, row), np.uint8)
        pixels[:, : w * 2] = array[::-1].astype("<u2").view(np.uint8).reshape(h, w * 2)
        header_extra = struct.pack("<III", 0xF800, 0x07E0, 0x001F)
        info = struct.pack("<IiiHHIIiiII", 40, w, h, 1, 16, 3, row * h, 2835, 2835, 0, 0)
    else:
        row = (w + 3) & ~3
        pixels = np.zeros((h, row), np.uint8)
        pixels[:, :w] = array[::-1]
        header_extra = b"".join(struct.pack("<BBBB", i, i, i, 0) for i in range(256))
        info = struct.pack("<IiiHHIIiiII", 40, w, h, 1, 8, 0, row * h, 2835, 2835, 256, 0)
    offset = 14 + len(info) + len(header_extra)
    body = pixels.tobytes()
    return b"BM" + struct.pack("<IHHI", offset + len(body), 0, 0, offset) + info + header_extra + body


def make_image(runtime):
    class RuntimeImage(Image):
        _runtime_open = staticmethod(lambda path: runtime.open(path, "wb"))

    def rgb_to_lab(rgb):
        r, g, b = (int(c) for c in rgb)
        value = ((r >> 3) << 11) | ((g >> 2) << 5) | (b >> 3)
        return tuple(int(v) for v in _imlib().rgb565_to_lab(np.array([value], np.uint16))[0])

    def rgb_to_grayscale(rgb):
        r, g, b = (int(c) for c in rgb)
        return int(round(0.299 * r + 0.587 * g + 0.114 * b))

    return new_module("image", Image=RuntimeImage, RGB565=RGB565, GRAYSCALE=GRAYSCALE, JPEG=JPEG,
                      rgb_to_lab=rgb_to_lab, rgb_to_grayscale=rgb_to_grayscale)
