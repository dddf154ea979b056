"""The per-pixel half of the detector (platform code): frame -> cell means, mask -> blobs.

Everything here has an OpenMV twin on the camera (``get_statistics``,
``draw_rectangle``, ``binary``, ``close``, ``open``, ``find_blobs``) and is
bit-exact with it through :mod:`balloon_cli.imlib`.
"""

from __future__ import annotations

import threading
from collections import OrderedDict
from collections.abc import Sequence
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from balloon_cli._native import native as _native
from balloon_cli.errors import VideoError
from balloon_cli.imlib.blobs import Blob, at_least, plain_blob, find_blobs
from balloon_cli.imlib.lab import l_table
from balloon_cli.imlib.stats import (ab_grid_means_lists, changed_cells_means, clip_roi,
                                     histogram_mean)
from balloon_cli.pipeline.resize import area_resize

#: A blob as the portable decisions see it: (x, y, w, h, cx, cy, solidity, elongation).
BlobTuple = tuple[int, int, int, int, int, int, float, float]


def sensor_frame(frame: NDArray[Any], resolution_wh: tuple[int, int],
                 min_hw: tuple[int, int] = (1, 1), *, native: bool = True
                 ) -> tuple[NDArray[Any], tuple[int, int] | None]:
    """A frame at the profile's resolution, still BGR or RGB565 as it came.

    Args:
        frame: (H, W, 3) uint8 BGR (OpenCV order) or (H, W) uint16 RGB565.
        resolution_wh: the profile's (width, height).
        min_hw: (grid_rows, grid_cols): a frame to be resized must have at least one
            pixel per cell.
        native: resize with the compiled kernel when it is built (the same bytes).

    Returns:
        ((height, width, 3) uint8 BGR or (height, width) uint16 RGB565, the input's (w, h)
        if it was resized else None). BGR frames of another size are resized as
        ``cv2.INTER_AREA`` does (:func:`balloon_cli.pipeline.resize.area_resize`).

    Raises:
        VideoError: for another array shape or dtype, an RGB565 frame of the wrong
            size, or a frame smaller than the grid.
    """
    arr = np.asarray(frame)
    w, h = resolution_wh
    if arr.shape == (h, w, 3) and arr.dtype == np.uint8:  # the usual case, first
        return arr, None
    if arr.ndim == 2 and arr.dtype == np.uint16:
        if arr.shape != (h, w):
            raise VideoError(f"RGB565 frame is {arr.shape[1]}x{arr.shape[0]}, the profile "
                             f"expects {w}x{h}", hint="RGB565 frames cannot be resized")
        return arr, None
    if arr.ndim != 3 or arr.shape[2] != 3 or arr.dtype != np.uint8:
        raise VideoError(f"expected a BGR uint8 (H, W, 3) frame or an RGB565 uint16 (H, W) "
                         f"frame, got {arr.dtype} {arr.shape}")
    if arr.shape[0] < min_hw[0] or arr.shape[1] < min_hw[1]:
        raise VideoError(f"frame is {arr.shape[1]}x{arr.shape[0]} pixels: the "
                         f"{min_hw[0]}x{min_hw[1]} grid cannot divide it (a cell needs at "
                         f"least one pixel)")
    resized = None
    if arr.shape[:2] != (h, w):
        resized = (int(arr.shape[1]), int(arr.shape[0]))
        arr = area_resize(arr, (w, h), native=native)
    return arr, resized


def to_rgb565(frame: NDArray[Any], resolution_wh: tuple[int, int],
              min_hw: tuple[int, int] = (1, 1)
              ) -> tuple[NDArray[np.uint16], tuple[int, int] | None]:
    """The sensor's view of a frame: RGB565 at the profile's resolution.

    :func:`sensor_frame`, then the RGB565 truncation of a BGR frame.
    """
    arr, resized = sensor_frame(frame, resolution_wh, min_hw)
    return (bgr_to_rgb565(arr) if arr.ndim == 3 else arr), resized


# Per-channel RGB565 bit fields of an 8-bit value, in OpenCV's B, G, R channel order.
_V = np.arange(256, dtype=np.uint16)
_RGB565_LUT = np.stack([_V >> 3, (_V >> 2) << 5, (_V >> 3) << 11], axis=-1)[None].astype(np.uint16)


def bgr_to_rgb565(frame_bgr: NDArray[np.uint8]) -> NDArray[np.uint16]:
    """:func:`balloon_cli.imlib.lab.bgr888_to_rgb565` (truncation), with one ``cv2.LUT``.

    Equal to imlib's bit for bit (tests/pipeline/test_measure.py); about 3x faster.
    """
    x = cv2.LUT(np.ascontiguousarray(frame_bgr), _RGB565_LUT)
    return x[..., 0] | x[..., 1] | x[..., 2]


def box_l_stats(frame: NDArray[Any], box: Sequence[int], board: str = "nicla", *,
                native: bool = True) -> tuple[int, int]:
    """The camera's ``get_statistics(roi=box)`` ``l_max()`` and ``l_mean()`` of a frame at
    the profile's size: what the second stage reads of a candidate blob's box.

    Args:
        frame: (H, W, 3) uint8 BGR or (H, W) uint16 RGB565, as :func:`sensor_frame` returns.
        box: (x, y, w, h) inside the frame (a blob's bounding box).
        board: LAB variant.
        native: use the compiled kernel when it is built (the same values, read in
            place: no crop, conversion or gathered copy).

    Returns:
        (the largest L of the box's pixels (0..100), the firmware's float32 histogram mean
        of their L, floored: :func:`balloon_cli.imlib.stats.histogram_mean`).
    """
    x, y, w, h = clip_roi(frame.shape, box[:4])   # as the firmware clips an ROI
    kernel = _native("means") if native else None
    if kernel is not None and frame.strides[-1] == frame.itemsize \
            and frame.strides[1] == frame.itemsize * (3 if frame.ndim == 3 else 1):
        l_max, l_mean = kernel.box_l_stats(frame, x, y, w, h, l_table(board))
        return int(l_max), int(l_mean)
    crop = frame[y:y + h, x:x + w]
    rgb565 = crop if crop.ndim == 2 else bgr_to_rgb565(crop)
    values = l_table(board)[rgb565].reshape(-1)
    counts = np.bincount(values.astype(np.intp), minlength=101)
    return int(values.max()), histogram_mean(counts, 0, int(values.size))


class CellMeans:
    """Firmware ``get_statistics`` A/B means of every grid cell.

    With the compiled kernel, each thread keeps the previous frame it measured and
    recomputes only the cells whose pixels changed (exact: see
    :func:`balloon_cli.imlib.stats.changed_cells_means`); a still camera's background
    then costs one comparison.

    Args:
        rows, cols: grid size.
        board: LAB variant of :mod:`balloon_cli.imlib.lab` (``"nicla"``).
        native: use the compiled kernel when it is built (False: numpy only).
    """

    def __init__(self, rows: int, cols: int, board: str = "nicla", native: bool = True) -> None:
        self.rows, self.cols, self.board, self.native = rows, cols, board, native
        self._local = threading.local()

    def __getstate__(self) -> dict[str, Any]:  # picklable (process pools): no thread state
        return {"rows": self.rows, "cols": self.cols, "board": self.board,
                "native": self.native}

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__init__(state["rows"], state["cols"], state["board"],  # type: ignore[misc]
                      state.get("native", True))

    def _stream(self, frame: NDArray[Any]) -> Any:
        """This thread's ChangedCells for frames of `frame`'s geometry, or None."""
        if not ((frame.ndim == 3 and frame.dtype == np.uint8 and frame.shape[2] == 3)
                or (frame.ndim == 2 and frame.dtype == np.uint16)):
            return None
        h, w = frame.shape[:2]
        key = (h, w, frame.ndim)
        if getattr(self._local, "key", None) != key:
            if h < self.rows or w < self.cols:
                return None
            self._local.key = key
            self._local.fn = changed_cells_means(self.rows, self.cols, h // self.rows,
                                                 w // self.cols, self.board,
                                                 native=self.native)
        return self._local.fn

    def __call__(self, frame: NDArray[Any]) -> Sequence[Sequence[Sequence[int]]]:
        """(rows) rows of (cols) (a, b) means, as the portable code reads them: nested
        tuples of integer-valued floats from the compiled kernel, nested lists of ints
        from the pure path (the decisions give the same results for both).

        Args:
            frame: (H, W) uint16 RGB565, or (H, W, 3) uint8 BGR (truncated to RGB565 first,
                as the sensor does).
        """
        fn = self._stream(frame)
        if fn is not None:
            return fn(frame)
        return ab_grid_means_lists(frame, self.rows, self.cols, self.board,
                                   native=self.native)


class MaskBlobs:
    """Filled cells -> ``find_blobs`` of the closed and opened mask, memoised.

    The mask, and so its blobs, depends only on which cells were filled (and the fixed
    parameters), so results are kept for the last `size` distinct cell patterns: a still
    or slowly moving scene repeats them often. Results are immutable Blob tuples (and
    their :func:`blob_tuple` forms, :meth:`blobs_and_tuples`).

    With both compiled kernels (``cellmask`` and ``blobs_native``, looked up once here)
    a pattern costs two direct calls: ``cell_mask`` draws and closes/opens only around
    the cells, into this thread's reused frame buffer, and returns the box holding every
    set pixel; ``find_blobs`` then reads only that box. The results are those of
    :func:`build_mask` and :func:`mask_blobs` (tests/pipeline/test_measure.py): the same
    mask (see ``cellmask.pyx``), and the same blobs (``find_blobs(window=)`` promises
    it when every member is inside the window; nothing outside it is read, so the
    buffer's stale pixels there do not matter). Without them, those two functions run.
    """

    def __init__(self, params: dict[str, Any], size: int = 512, native: bool = True) -> None:
        self.params = params
        self.size = size
        self.native = native
        self._memo: OrderedDict[tuple, tuple[list[Blob], list[BlobTuple]]] = OrderedDict()
        self._local = threading.local()
        cellmask, blobs = (_native("cellmask"), _native("blobs_native")) if native else \
            (None, None)
        self._cellmask = self._find_blobs = None
        if cellmask is not None and blobs is not None:
            p = params
            self._cellmask = cellmask.cell_mask
            self._find_blobs = blobs.find_blobs
            self._mask_args = (p["cell_w"], p["cell_h"], p["width"], p["height"], p["close"], p["open"])
            # mask_blobs' find_blobs call as the public wrapper hands it to the kernel:
            # default strides (2, 1), threshold (127, 255), not inverted, every field.
            self._blob_args = (at_least(p["pixels_threshold"]), at_least(p["area_threshold"]),
                               bool(p["merge"]), int(p["margin"]), 2, 1, 127, 255, False,
                               blobs.NEED_ALL, Blob, plain_blob(blobs))

    def __getstate__(self) -> dict[str, Any]:  # picklable (process pools): no kernels, no buffers
        return {"params": self.params, "size": self.size, "native": self.native}

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__init__(state["params"], state["size"], state.get("native", True))  # type: ignore[misc]

    def __call__(self, filled: Sequence[tuple[int, int]]) -> list[Blob]:
        return list(self._lookup(filled)[0])

    def blobs_and_tuples(self, filled: Sequence[tuple[int, int]]
                         ) -> tuple[list[Blob], list[BlobTuple]]:
        """(the blobs, their :func:`blob_tuple` forms): new lists, memoised contents."""
        blobs, tuples = self._lookup(filled)
        return list(blobs), list(tuples)

    def _lookup(self, filled: Sequence[tuple[int, int]]) -> tuple[list[Blob], list[BlobTuple]]:
        try:
            key: tuple = tuple(filled)
            hit = self._memo.get(key)
        except TypeError:  # cells given as lists
            key = tuple(map(tuple, filled))
            hit = self._memo.get(key)
        if hit is not None:
            self._memo.move_to_end(key)
            return hit
        blobs = self._blobs(filled)
        hit = (blobs, [blob_tuple(b) for b in blobs])
        self._memo[key] = hit
        if len(self._memo) > self.size:
            self._memo.popitem(last=False)
        return hit

    def _blobs(self, filled: Sequence[tuple[int, int]]) -> list[Blob]:
        if self._cellmask is None:
            return mask_blobs(build_mask(filled, self.params, native=self.native), self.params,
                              native=self.native)
        if not filled:
            return []
        buf = getattr(self._local, "buf", None)
        if buf is None:
            buf = self._local.buf = np.zeros((self.params["height"], self.params["width"]), np.uint8)
        _, window = self._cellmask(filled, *self._mask_args, buf)
        return self._find_blobs(buf, *self._blob_args, window)


def build_mask(filled: Sequence[tuple[int, int]], params: dict[str, Any], *,
               native: bool = True) -> NDArray[np.uint8]:
    """The GRAYSCALE mask of a frame: cleared, filled cells drawn at 255, then
    ``binary([(127, 255)])``, ``close(k)``, ``open(k)``.

    The compiled ``cellmask`` kernel when it is built (``cellmask.pyx`` says why it is
    exact), else :func:`_build_mask_cv2`; both equal the firmware's morphology of the
    whole frame (tests/pipeline/test_measure.py).

    Returns:
        (height, width) uint8 0/255 mask.
    """
    kernel = _native("cellmask") if native else None
    if kernel is None:
        return _build_mask_cv2(filled, params)
    return kernel.cell_mask(filled, params["cell_w"], params["cell_h"], params["width"],
                            params["height"], params["close"], params["open"])[0]


def _build_mask_cv2(filled: Sequence[tuple[int, int]], params: dict[str, Any],
                    grow: int | None = None) -> NDArray[np.uint8]:
    """:func:`build_mask` with numpy and two ``cv2.morphologyEx``.

    The morphology runs only on the filled cells' bounding box grown by ``grow`` =
    ``2 * max(close, open) + 1`` pixels (clipped to the frame), and the rest stays 0.
    That is exact: close and open of a set leave its bounding box only towards the
    frame's border (where the crop is clipped), within k; pixels within k of the crop's
    edge elsewhere are at least k + 1 from every set pixel, so the cut-off window
    cannot change them (the tests compare with the whole frame, and show that a
    smaller `grow` is wrong).
    """
    h, w = params["height"], params["width"]
    mask = np.zeros((h, w), dtype=np.uint8)
    if not filled:
        return mask
    cw, ch = params["cell_w"], params["cell_h"]
    kc, ko = params["close"], params["open"]
    rows = [rc[0] for rc in filled]
    cols = [rc[1] for rc in filled]
    if grow is None:
        grow = 2 * max(kc, ko, 0) + 1
    y0, y1 = max(0, min(rows) * ch - grow), min(h, (max(rows) + 1) * ch + grow)
    x0, x1 = max(0, min(cols) * cw - grow), min(w, (max(cols) + 1) * cw + grow)
    sub = mask[y0:y1, x0:x1]
    for r, c in filled:  # draw_rectangle(fill=True), clipped
        sub[max(0, r * ch - y0) : max(0, (r + 1) * ch - y0),
            max(0, c * cw - x0) : max(0, (c + 1) * cw - x0)] = 255
    # binary([(127, 255)]) is the identity on a 0/255 mask: skipped.
    mask[y0:y1, x0:x1] = morph_open(morph_close(np.ascontiguousarray(sub), kc), ko)
    return mask


def _kernel(k: int) -> NDArray[np.uint8]:
    return np.ones((2 * k + 1, 2 * k + 1), dtype=np.uint8)


def morph_close(mask: NDArray[np.uint8], k: int) -> NDArray[np.uint8]:
    """``close(k)`` (threshold 0) of a 0/255 mask.

    On 0/255 masks the firmware's clamped-window min/max equals OpenCV's morphology
    with a (2k+1)^2 ones kernel (its default border ignores outside pixels); proven
    against :func:`balloon_cli.imlib.morph.close` in tests/pipeline/test_measure.py.
    """
    if k <= 0:
        return mask
    return cv2.morphologyEx(mask, cv2.MORPH_CLOSE, _kernel(k))


def morph_open(mask: NDArray[np.uint8], k: int) -> NDArray[np.uint8]:
    """``open(k)`` (threshold 0) of a 0/255 mask; see :func:`morph_close`."""
    if k <= 0:
        return mask
    return cv2.morphologyEx(mask, cv2.MORPH_OPEN, _kernel(k))


def mask_blobs(mask: NDArray[np.uint8], params: dict[str, Any], *,
               native: bool = True) -> list[Blob]:
    """``mask.find_blobs([(127, 255)], ...)`` with the profile's thresholds."""
    if not mask.any():
        return []
    return find_blobs(mask, pixels_threshold=params["pixels_threshold"],
                      area_threshold=params["area_threshold"], merge=params["merge"],
                      margin=params["margin"], native=native)


def blob_tuple(b: Blob) -> BlobTuple:
    """The portable form of a blob."""
    return (b.x, b.y, b.w, b.h, b.cx, b.cy, b.solidity, b.elongation)
