"""The pictures of `balloon view`: a camera frame with switchable detector overlays (JPEG),
and the A/B scatter of live cells over the profile's model (PNG).

Overlays (:data:`OVERLAYS`) are drawn with :mod:`balloon_cli.scoring.overlay`'s colours and
marks (the ones `balloon eval --out` draws): the confidence heat map, the cells filled this
frame, every blob with its score, the chosen blob, the track cross with its uncertainty
circle, and the sampling block of ``--side``.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable, Sequence
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from balloon_cli.scoring.overlay import (BLOB_BGR, FILLED_BGR, HEAT_ALPHA, Scale, draw_marks,
                                          heat_colours)

#: Overlay names, in drawing order.
OVERLAYS = ("heat", "filled", "blobs", "chosen", "track", "block")
#: What the page shows when it opens.
DEFAULT_OVERLAYS = ("heat", "chosen", "track", "block")
BLOBS_BGR = (0, 165, 255)
BLOCK_BGR = (255, 255, 0)
SELECTION_BGR = (255, 0, 255)
#: The page's frame is drawn this many times the camera's size.
ZOOM = 3


def parse_overlays(text: str | None) -> tuple[str, ...]:
    """``"heat,track"`` -> the known overlay names in it (unknown ones are ignored)."""
    if text is None:
        return DEFAULT_OVERLAYS
    asked = {t.strip() for t in text.split(",")}
    return tuple(o for o in OVERLAYS if o in asked)


def _cells_layer(values: NDArray[Any], cell_wh: tuple[int, int], size_wh: tuple[int, int],
                 k: int) -> NDArray[Any]:
    """Per-cell values (rows, cols, ...) repeated over each cell's pixels at zoom `k`."""
    cw, ch = cell_wh[0] * k, cell_wh[1] * k
    out = np.repeat(np.repeat(values, ch, axis=0), cw, axis=1)
    w, h = size_wh
    full = np.zeros((h, w, *values.shape[2:]), dtype=values.dtype)
    hh, ww = min(h, out.shape[0]), min(w, out.shape[1])
    full[:hh, :ww] = out[:hh, :ww]
    return full


def _heat(img: NDArray[np.uint8], conf: NDArray[np.float64], cell_wh: tuple[int, int],
          k: int) -> NDArray[np.uint8]:
    h, w = img.shape[:2]
    colour = _cells_layer(heat_colours(conf), cell_wh, (w, h), k).astype(np.float32)
    alpha = _cells_layer((np.clip(conf, 0.0, 1.0) * HEAT_ALPHA).astype(np.float32), cell_wh,
                         (w, h), k)[..., None]
    return np.round(img * (1.0 - alpha) + colour * alpha).astype(np.uint8)


def _cell_rects(img: NDArray[np.uint8], cells: Iterable[tuple[int, int]],
                cell_wh: tuple[int, int], k: int, colour: Any, thickness: int = 1) -> None:
    cw, ch = cell_wh
    for r, c in cells:
        cv2.rectangle(img, (c * cw * k, r * ch * k), ((c + 1) * cw * k - 1, (r + 1) * ch * k - 1),
                      colour, thickness)


def _label(img: NDArray[np.uint8], text: str, org: tuple[int, int], colour: Any) -> None:
    cv2.putText(img, text, org, cv2.FONT_HERSHEY_SIMPLEX, 0.4, (0, 0, 0), 3, cv2.LINE_AA)
    cv2.putText(img, text, org, cv2.FONT_HERSHEY_SIMPLEX, 0.4, colour, 1, cv2.LINE_AA)


def draw_frame(frame_bgr: NDArray[np.uint8], overlays: Sequence[str], *,
               cell_wh: tuple[int, int], result: Any = None,
               blobs: Sequence[tuple[Any, float]] = (),
               block: Sequence[tuple[int, int]] = (), block_cell_wh: tuple[int, int] = (1, 1),
               k: int = ZOOM) -> NDArray[np.uint8]:
    """The frame `k` times its size with the chosen overlays drawn on it.

    Args:
        frame_bgr: (H, W, 3) uint8 frame at the detector's resolution (not modified).
        overlays: names from :data:`OVERLAYS`.
        cell_wh: the detector grid's cell size in frame pixels (the profile's
            ``detector.grid_rows`` x ``grid_cols``: heat map and filled cells).
        result: the frame's :class:`~balloon_cli.pipeline.FrameResult` (None: no detector
            yet; only ``block`` is drawn).
        blobs: (blob, score) of every blob the detector found this frame.
        block: the (row, col) cells of the sampling block, cells of `block_cell_wh` pixels
            (the sampling grid's, 21 x 28, which is not the detector's).
    """
    h, w = frame_bgr.shape[:2]
    img = cv2.resize(frame_bgr, (w * k, h * k), interpolation=cv2.INTER_NEAREST)
    scale = Scale(float(k), float(k))
    if result is not None:
        if "heat" in overlays:
            img = _heat(img, np.asarray(result.confidence_rows, dtype=np.float64), cell_wh, k)
        if "filled" in overlays:
            _cell_rects(img, result.filled, cell_wh, k, FILLED_BGR)
        if "blobs" in overlays:
            for blob, score in blobs:
                x0, y0 = blob.x * k, blob.y * k
                cv2.rectangle(img, (x0, y0), (x0 + blob.w * k - 1, y0 + blob.h * k - 1),
                              BLOBS_BGR, 1)
                _label(img, f"{score:.0f}", (x0 + 2, max(10, y0 - 3)), BLOBS_BGR)
        if "chosen" in overlays and result.blob is not None:
            draw_marks(img, dataclasses.replace(result, tracking=False), scale, thickness=2)
            b = result.blob
            _label(img, f"{b.score:.0f}", (b.x * k + 2, (b.y + b.h) * k + 12), BLOB_BGR)
        if "track" in overlays and result.tracking:
            draw_marks(img, dataclasses.replace(result, blob=None), scale, thickness=2)
    if "block" in overlays and block:
        _cell_rects(img, block, block_cell_wh, k, BLOCK_BGR)
    return img


def encode_jpeg(img_bgr: NDArray[np.uint8], quality: int = 85) -> bytes:
    ok, buf = cv2.imencode(".jpg", img_bgr, [cv2.IMWRITE_JPEG_QUALITY, quality])
    if not ok:  # pragma: no cover - OpenCV encodes any uint8 BGR image
        raise ValueError("cannot encode the frame")
    return buf.tobytes()


def scatter_png(frame_ab: NDArray[np.floating], block_ab: NDArray[np.floating],
                taught: Sequence[tuple[str, NDArray[np.floating]]], colour: Any,
                threshold: float | None, title: str) -> bytes:
    """The A/B scatter beside the frame: the latest frame's cells, the block's recent cells
    and the samples taught this session over `colour`'s model (None: no model yet)."""
    from balloon_cli.colour.plot import model_scatter_png

    groups = [("frame cells", frame_ab, "0.65", "."), ("block", block_ab, "tab:orange", "o")]
    marks = {"target": ("tab:green", "+"), "background": ("black", "x")}
    for name, ab in taught:
        groups.append((f"taught {name}", ab, *marks.get(name, ("tab:purple", "x"))))
    mean = cov = None
    if colour is not None:
        mean, cov = colour.mean, colour.model_covariance
    return model_scatter_png(groups, mean, cov, threshold, title)
