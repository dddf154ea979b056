"""What `balloon eval --out` and `--frames-out` draw: one frame as the detector saw it, at
the input's resolution.

The detector works at the profile's resolution (240x160 or 320x240); its coordinates are
mapped to the picture drawn on with :class:`Scale` (the rule the scores use: a point ``p``
goes to ``(p + 0.5) * s - 0.5``, a box edge ``e`` to ``e * s``). :func:`annotate` draws on
a frame of the input (the video); :func:`compose` builds the four-panel PNG of
``--frames-out`` (see :data:`PANELS`).

Colours (BGR) are the camera's where it draws: the chosen blob red, the track cross white,
the uncertainty yellow; the truth box is magenta (dashed while the truth says the target
is hidden); the confidence grid is a heat map (:data:`HEAT_STOPS_RGB`), on the frame
transparent where the confidence is 0.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from balloon_cli.pipeline.portable.confidence import blob_confidence

BLOB_BGR = (0, 0, 255)
CROSS_BGR = (255, 255, 255)
CIRCLE_BGR = (0, 255, 255)
TRUTH_BGR = (255, 0, 255)
FILLED_BGR = (0, 200, 0)
#: The heat map's colours (RGB) at confidence 0, 0.5 and 1: dark to light blue, away from
#: the red, yellow and magenta of the boxes and marks (and from a green balloon).
HEAT_STOPS_RGB = ((16, 16, 40), (30, 100, 210), (90, 235, 255))
#: Opacity of a cell of confidence 1 on the frame (a cell of c: c times this).
HEAT_ALPHA = 0.45
#: The panels of a ``--frames-out`` PNG, left to right, top to bottom.
PANELS = ("frame", "confidence", "values", "mask")

_FONT = cv2.FONT_HERSHEY_SIMPLEX


@dataclass(frozen=True)
class Scale:
    """Detector pixels -> the pixels of a picture `sx` and `sy` times as large.

    Example:
        >>> s = Scale.between((240, 160), (320, 240))
        >>> s.point(119.5, 79.5)
        (159.5, 119.5)
    """

    sx: float = 1.0
    sy: float = 1.0

    @classmethod
    def between(cls, detector_wh: Sequence[int], size_wh: Sequence[int]) -> Scale:
        return cls(size_wh[0] / detector_wh[0], size_wh[1] / detector_wh[1])

    @property
    def identity(self) -> bool:
        return self.sx == 1.0 and self.sy == 1.0

    def times(self, k: float) -> Scale:
        return Scale(self.sx * k, self.sy * k)

    def point(self, x: float, y: float) -> tuple[float, float]:
        """A pixel position (pixel centres at integers)."""
        return ((x + 0.5) * self.sx - 0.5, (y + 0.5) * self.sy - 0.5)

    def box(self, x: float, y: float, w: float, h: float) -> tuple[float, float, float, float]:
        """A box (x, y, w, h) whose edges are at x and x + w."""
        return (x * self.sx, y * self.sy, w * self.sx, h * self.sy)

    def radius(self, r: float) -> float:
        """The uncertainty radius sqrt(P00 + P11): the tracker's P00 and P11 are equal, so
        this is exact (``r * sqrt((sx^2 + sy^2) / 2)``)."""
        return r * math.sqrt((self.sx * self.sx + self.sy * self.sy) / 2.0)


def _box_corners(box_xywh: Sequence[float]) -> tuple[tuple[int, int], tuple[int, int]]:
    """Inclusive pixel corners of a box with edges at x and x + w."""
    x, y, w, h = box_xywh
    x0, y0 = int(round(x)), int(round(y))
    return (x0, y0), (max(x0, int(round(x + w)) - 1), max(y0, int(round(y + h)) - 1))


def blob_corners(result: Any, scale: Scale) -> tuple[tuple[int, int], tuple[int, int]] | None:
    """Where :func:`annotate` draws the chosen blob's box: its inclusive pixel corners."""
    b = result.blob
    return None if b is None else _box_corners(scale.box(b.x, b.y, b.w, b.h))


def track_pixel(result: Any, scale: Scale) -> tuple[int, int] | None:
    """Where :func:`annotate` centres the track cross (None when not tracking)."""
    if not result.tracking or result.track_x is None:
        return None
    x, y = scale.point(result.track_x, result.track_y)
    return int(round(x)), int(round(y))


def _cell_edges(params: dict[str, Any], scale: Scale
                ) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Pixel edges of the grid's columns and rows in the picture (cols + 1, rows + 1)."""
    xs = np.round(np.arange(params["grid_cols"] + 1) * params["cell_w"] * scale.sx)
    ys = np.round(np.arange(params["grid_rows"] + 1) * params["cell_h"] * scale.sy)
    return xs.astype(np.int64), ys.astype(np.int64)


def _heat_lut() -> NDArray[np.uint8]:
    t = np.linspace(0.0, 1.0, 256)
    at = np.linspace(0.0, 1.0, len(HEAT_STOPS_RGB))
    rgb = np.array(HEAT_STOPS_RGB, dtype=np.float64)
    bgr = [np.interp(t, at, rgb[:, c]) for c in (2, 1, 0)]
    return np.round(np.stack(bgr, axis=-1)).astype(np.uint8)


_LUT = _heat_lut()


def heat_colours(values: NDArray[np.floating]) -> NDArray[np.uint8]:
    """(..., 3) BGR colours of confidences in [0, 1] (:data:`HEAT_STOPS_RGB`)."""
    v = np.clip(np.nan_to_num(np.asarray(values, dtype=np.float64)), 0.0, 1.0)
    return _LUT[np.round(v * 255).astype(np.intp)]


def _grid_image(cells: NDArray[Any], params: dict[str, Any], scale: Scale,
                size_wh: tuple[int, int], fill: Any = 0) -> NDArray[Any]:
    """A (h, w, ...) picture of per-cell values, each cell its rectangle; outside the
    grid (the frame's last pixels when the cells do not divide it): `fill`."""
    xs, ys = _cell_edges(params, scale)
    w, h = size_wh
    xs, ys = np.minimum(xs, w), np.minimum(ys, h)
    out = np.repeat(np.repeat(cells, np.diff(ys), axis=0), np.diff(xs), axis=1)
    if out.shape[:2] == (h, w):
        return out
    full = np.full((h, w, *cells.shape[2:]), fill, dtype=cells.dtype)
    full[:out.shape[0], :out.shape[1]] = out
    return full


def _line(img: NDArray[np.uint8], a: tuple[int, int], b: tuple[int, int], colour: Any,
          thickness: int, dashed: bool) -> None:
    if not dashed:
        cv2.line(img, a, b, colour, thickness)
        return
    length = math.hypot(b[0] - a[0], b[1] - a[1])
    dash = max(3, 3 * thickness)
    n = max(1, int(length // dash))
    for k in range(0, n, 2):
        t0, t1 = k / n, min(1.0, (k + 1) / n)
        p = (int(round(a[0] + (b[0] - a[0]) * t0)), int(round(a[1] + (b[1] - a[1]) * t0)))
        q = (int(round(a[0] + (b[0] - a[0]) * t1)), int(round(a[1] + (b[1] - a[1]) * t1)))
        cv2.line(img, p, q, colour, thickness)


def _rect(img: NDArray[np.uint8], corners: tuple[tuple[int, int], tuple[int, int]],
          colour: Any, thickness: int, dashed: bool = False) -> None:
    (x0, y0), (x1, y1) = corners
    if not dashed:
        cv2.rectangle(img, (x0, y0), (x1, y1), colour, thickness)
        return
    for a, b in (((x0, y0), (x1, y0)), ((x1, y0), (x1, y1)), ((x1, y1), (x0, y1)),
                 ((x0, y1), (x0, y0))):
        _line(img, a, b, colour, thickness, True)


def draw_marks(img: NDArray[np.uint8], result: Any, scale: Scale, *,
               truth_xywh: Sequence[float] | None = None, truth_visible: bool = True,
               thickness: int = 1, uncertainty: bool = True) -> None:
    """Draw the truth box, the chosen blob, the track cross and the uncertainty on `img`
    (in place). `truth_xywh` is in `img`'s pixels."""
    if truth_xywh is not None and np.all(np.isfinite(truth_xywh)):
        _rect(img, _box_corners(truth_xywh), TRUTH_BGR, thickness, dashed=not truth_visible)
    corners = blob_corners(result, scale)
    if corners is not None:
        _rect(img, corners, BLOB_BGR, thickness)
    at = track_pixel(result, scale)
    if at is not None:
        if uncertainty and result.radius is not None:
            # The camera's circle of radius r, as it lands in the picture: an ellipse
            # when the two axes scale differently.
            axes = (max(1, int(round(result.radius * scale.sx))),
                    max(1, int(round(result.radius * scale.sy))))
            cv2.ellipse(img, at, axes, 0.0, 0.0, 360.0, CIRCLE_BGR, thickness)
        arm = max(5, int(round(5 * max(scale.sx, scale.sy))))
        # a dark outline keeps the white cross visible on white walls and light cells
        cv2.drawMarker(img, at, (0, 0, 0), cv2.MARKER_CROSS, 2 * arm + 3, thickness + 2)
        cv2.drawMarker(img, at, CROSS_BGR, cv2.MARKER_CROSS, 2 * arm + 1, thickness)


def _text(img: NDArray[np.uint8], text: str, org: tuple[int, int], scale: float,
          colour: Any = (255, 255, 255), thickness: int = 1) -> None:
    cv2.putText(img, text, org, _FONT, scale, colour, thickness, cv2.LINE_AA)


def hud_text(result: Any) -> str:
    """The status line: frame number, lock state, the chosen blob's score."""
    state = "LOCKED" if result.tracking else "no lock"
    score = f"blob score {result.blob.score:.0f}" if result.blob is not None else "no blob"
    return f"frame {result.index}  {state}  {score}"


def annotate(frame_bgr: NDArray[np.uint8], result: Any, params: dict[str, Any],
             detector_wh: tuple[int, int], *, truth_xywh: Sequence[float] | None = None,
             truth_visible: bool | None = None, hud: bool = True, k: int = 1
             ) -> NDArray[np.uint8]:
    """The frame with the detector's view drawn on it, `k` times the frame's size.

    Draws the confidence grid as a semi-transparent heat map (:data:`HEAT_ALPHA`), the
    truth box (input pixels, magenta; dashed while hidden), the chosen blob (red), the
    track cross (white) and the uncertainty (yellow), and, with `hud`, a status line
    (frame number, lock state, blob score) on a dark band at the top.

    Args:
        frame_bgr: an (H, W, 3) uint8 frame of the input (not modified).
        result: the frame's :class:`~balloon_cli.pipeline.FrameResult`.
        params: the detector's parameters (grid and cell size).
        detector_wh: the profile's resolution, which the result's coordinates are in.
        truth_xywh: the truth box in the frame's pixels, or None.
        truth_visible: the truth's visibility flag for the frame (None: no truth for it);
            False draws the box dashed, and the status line says the target is hidden.
        k: draw at `k` times the frame's size (``--frames-out``; 1 for the video).
    """
    h, w = frame_bgr.shape[:2]
    img = frame_bgr if k == 1 else cv2.resize(frame_bgr, (w * k, h * k),
                                              interpolation=cv2.INTER_LINEAR)
    scale = Scale.between(detector_wh, (w, h)).times(k)
    conf = np.asarray(result.confidence_rows, dtype=np.float64)
    if conf.size:
        cells = np.concatenate([heat_colours(conf).astype(np.float32),
                                (np.clip(conf, 0.0, 1.0) * HEAT_ALPHA)[..., None]
                                .astype(np.float32)], axis=-1)
        layer = _grid_image(cells, params, scale, (w * k, h * k), fill=0.0)
        alpha = np.ascontiguousarray(layer[..., 3])
        colour = np.ascontiguousarray(np.round(layer[..., :3])).astype(np.uint8)
        img = cv2.blendLinear(np.ascontiguousarray(img), colour, 1.0 - alpha, alpha)
    else:
        img = img.copy()
    thickness = max(1, k // 2 + (k > 1))
    truth = None if truth_xywh is None else [v * k for v in truth_xywh]
    draw_marks(img, result, scale, truth_xywh=truth, truth_visible=truth_visible is not False,
               thickness=thickness)
    if hud:
        text = hud_text(result) + ("  target hidden" if truth_visible is False else "")
        size = min(0.4 * max(1.0, w * k / 400.0), _fit_text(text, w * k - 8, 10 ** 6) / 0.85)
        (tw, th), base = cv2.getTextSize(text, _FONT, size, 1)
        band = th + base + 6
        top = img[:band].astype(np.float32)
        img[:band] = np.round(top * 0.35).astype(np.uint8)
        _text(img, text, (4, band - base - 3), size)
    return img


# ------------------------------------------------------------------ --frames-out panels


def panel_scale(params: dict[str, Any], size_wh: tuple[int, int],
                detector_wh: tuple[int, int]) -> int:
    """The integer factor the panels of :func:`compose` enlarge the input by, so that a
    grid cell is at least 30 pixels wide (room for its value)."""
    cell = params["cell_w"] * size_wh[0] / detector_wh[0]
    return max(1, math.ceil(30.0 / max(cell, 1e-9)))


@dataclass(frozen=True)
class Layout:
    """Where the panels of a :func:`compose` image are.

    Attributes:
        k: the panels' enlargement of the input frame (:func:`panel_scale`).
        panel_wh: each panel's (width, height): k times the input's.
        origins: :data:`PANELS` name -> the (x, y) of the panel's top-left pixel; input
            pixel ``(u, v)`` of the frame panel is at
            ``(x + (u + 0.5) * k - 0.5, y + (v + 0.5) * k - 0.5)``.
        size_wh: the whole image's (width, height).
    """

    k: int
    panel_wh: tuple[int, int]
    origins: dict[str, tuple[int, int]]
    size_wh: tuple[int, int]


_MARGIN = 8
_TITLE = 24
_HEADER = 50


def layout(params: dict[str, Any], size_wh: tuple[int, int],
           detector_wh: tuple[int, int]) -> Layout:
    """The :class:`Layout` of :func:`compose` for input frames of `size_wh`."""
    k = panel_scale(params, size_wh, detector_wh)
    pw, ph = size_wh[0] * k, size_wh[1] * k
    origins = {}
    for i, name in enumerate(PANELS):
        r, c = divmod(i, 2)
        origins[name] = (_MARGIN + c * (pw + _MARGIN),
                         _HEADER + r * (ph + _TITLE + _MARGIN) + _TITLE)
    size = (_MARGIN + 2 * (pw + _MARGIN), _HEADER + 2 * (ph + _TITLE + _MARGIN))
    return Layout(k, (pw, ph), origins, size)


def _fit_text(text: str, width: int, height: int, thickness: int = 1) -> float:
    (tw, th), base = cv2.getTextSize(text, _FONT, 1.0, thickness)
    return min(0.85 * width / max(tw, 1), 0.6 * height / max(th + base, 1))


def _value_text(v: float) -> str:
    if v >= 0.995:
        return "1"
    return f".{int(round(v * 100)):02d}"


def _values_panel(result: Any, params: dict[str, Any], scale: Scale, size_wh: tuple[int, int]
                  ) -> NDArray[np.uint8]:
    w, h = size_wh
    img = np.full((h, w, 3), 255, np.uint8)
    xs, ys = _cell_edges(params, scale)
    conf = np.asarray(result.confidence_rows, dtype=np.float64)
    filled = result.cells if conf.size else np.zeros((0, 0), bool)
    cw, ch = int(xs[1] - xs[0]), int(ys[1] - ys[0])
    size = _fit_text("1.00", cw, ch)
    (_, th), _ = cv2.getTextSize("0", _FONT, size, 1)
    for r in range(conf.shape[0]):
        for c in range(conf.shape[1]):
            x0, x1, y0, y1 = int(xs[c]), int(xs[c + 1]), int(ys[r]), int(ys[r + 1])
            if filled[r, c]:
                img[y0:y1, x0:x1] = (190, 240, 190)
            v = float(conf[r, c])
            if v < 0.005:
                continue  # blank: 0 (to two decimals)
            text = _value_text(v)
            (tw, _), _ = cv2.getTextSize(text, _FONT, size, 1)
            _text(img, text, ((x0 + x1 - tw) // 2, (y0 + y1 + th) // 2), size, (0, 0, 0))
    for x in xs:
        cv2.line(img, (int(x), 0), (int(x), int(ys[-1])), (200, 200, 200), 1)
    for y in ys:
        cv2.line(img, (0, int(y)), (int(xs[-1]), int(y)), (200, 200, 200), 1)
    _outside(img, xs, ys)
    return img


def _outside(img: NDArray[np.uint8], xs: NDArray[np.int64], ys: NDArray[np.int64]) -> None:
    """Hatch the part of the frame the grid does not cover (its right and bottom strips)."""
    h, w = img.shape[:2]
    x1, y1 = int(min(xs[-1], w)), int(min(ys[-1], h))
    for strip, x0, y0 in ((img[:, x1:], x1, 0), (img[y1:, :x1], 0, y1)):
        if strip.size == 0:
            continue
        sh, sw = strip.shape[:2]
        stripe = ((np.arange(sw)[None, :] + x0 + np.arange(sh)[:, None] + y0) // 3) % 2 == 0
        strip[stripe] = (150, 150, 150)
        strip[~stripe] = (215, 215, 215)


def compose(frame_bgr: NDArray[np.uint8], result: Any, params: dict[str, Any],
            detector_wh: tuple[int, int], *, truth_xywh: Sequence[float] | None = None,
            truth_visible: bool | None = None, title: str = ""
            ) -> tuple[NDArray[np.uint8], Layout]:
    """The ``--frames-out`` image of one frame: four panels (:data:`PANELS`), each `k`
    times the input's size (:func:`layout`), under a header line.

    - ``frame``: :func:`annotate` of the frame (heat map, truth, blob, track, uncertainty);
    - ``confidence``: the confidence grid after this frame as a heat map on its own
      (scale 0 to 1 in the title), with the blob box and the track cross;
    - ``values``: the grid's values printed in the cells (1 = full confidence, .xx
      hundredths; green: a cell filled this frame);
    - ``mask``: the cells filled this frame (white), as the camera's binary mask, with the
      chosen blob's box.

    Returns:
        (the BGR image, its :class:`Layout`).
    """
    h, w = frame_bgr.shape[:2]
    lay = layout(params, (w, h), detector_wh)
    k = lay.k
    pw, ph = lay.panel_wh
    scale = Scale.between(detector_wh, (w, h)).times(k)
    truth_k = None if truth_xywh is None else [v * k for v in truth_xywh]
    thickness = max(1, k // 2 + (k > 1))
    out = np.full((lay.size_wh[1], lay.size_wh[0], 3), 255, np.uint8)

    frame_panel = annotate(frame_bgr, result, params, detector_wh, truth_xywh=truth_xywh,
                           truth_visible=truth_visible, hud=False, k=k)
    conf = np.asarray(result.confidence_rows, dtype=np.float64)
    heat = _grid_image(heat_colours(conf), params, scale, (pw, ph), fill=0) if conf.size \
        else np.zeros((ph, pw, 3), np.uint8)
    xs, ys = _cell_edges(params, scale)
    _outside(heat, xs, ys)
    draw_marks(heat, result, scale, truth_xywh=truth_k, truth_visible=truth_visible is not False,
               thickness=thickness, uncertainty=False)
    values = _values_panel(result, params, scale, (pw, ph))
    cells = result.cells if conf.size else np.zeros((1, 1), bool)
    mask = _grid_image(np.where(cells[..., None], np.uint8(255), np.uint8(0))
                       .repeat(3, axis=-1), params, scale, (pw, ph), fill=0)
    mask = np.ascontiguousarray(mask)
    _outside(mask, xs, ys)
    corners = blob_corners(result, scale)
    if corners is not None:
        _rect(mask, corners, BLOB_BGR, thickness)
        _rect(values, corners, BLOB_BGR, thickness)

    n_filled = len(result.filled)
    n_cells = int(conf.size)
    titles = {
        "frame": f"frame {w}x{h}: red blob, white + track, yellow uncertainty"
                 + (", magenta truth" if truth_xywh is not None else ""),
        "confidence": "confidence grid after this frame"
                      + (" (3x3 of 1 at the track: lock boost)"
                         if params.get("lock_boost") and result.tracking
                         and (params.get("legacy") or result.blob is not None) else ""),
        "values": "confidence per cell (.xx hundredths, blank = 0; green: filled)",
        "mask": f"mask: cells filled this frame ({n_filled} of {n_cells})",
    }
    panels = {"frame": frame_panel, "confidence": heat, "values": values, "mask": mask}
    for name in PANELS:
        x, y = lay.origins[name]
        out[y:y + ph, x:x + pw] = panels[name]
        cv2.rectangle(out, (x - 1, y - 1), (x + pw, y + ph), (120, 120, 120), 1)
        size = min(0.5, _fit_text(titles[name], pw - (130 if name == "confidence" else 0),
                                  _TITLE + 6))
        _text(out, titles[name], (x, y - 7), size, (0, 0, 0))
    _colour_bar(out, lay.origins["confidence"], pw)
    state = "LOCKED" if result.tracking else "no lock"
    if result.tracking and result.track_x is not None:
        tx, ty = Scale.between(detector_wh, (w, h)).point(result.track_x, result.track_y)
        state += f" at x {tx:.1f}, y {ty:.1f} px"
    blob = (f"blob score {result.blob.score:.1f}" if result.blob is not None else "no blob")
    header = f"frame {result.index}   {state}   {blob}"
    if truth_visible is False:
        header += "   target hidden (truth)"
    size = min(0.7, _fit_text(header, lay.size_wh[0] - 2 * _MARGIN, 30))
    _text(out, header, (_MARGIN, 24), size, (0, 0, 0), 2 if size >= 0.6 else 1)
    if int(xs[-1]) < pw or int(ys[-1]) < ph:
        title = (title + "; " if title else "") + "hatched: pixels outside the detector's grid"
    if title:
        size = min(0.45, _fit_text(title, lay.size_wh[0] - 2 * _MARGIN, 20))
        _text(out, title, (_MARGIN, 42), size, (80, 80, 80))
    return out, lay


def _colour_bar(out: NDArray[np.uint8], origin: tuple[int, int], pw: int) -> None:
    """A 0..1 colour scale at the right end of the confidence panel's title."""
    x, y = origin
    bar_w, bar_h = 80, 10
    x1 = x + pw - 14
    x0 = x1 - bar_w
    y0 = y - 7 - bar_h
    ramp = heat_colours(np.linspace(0.0, 1.0, bar_w))
    out[y0:y0 + bar_h, x0:x1] = ramp[None, :, :]
    cv2.rectangle(out, (x0 - 1, y0 - 1), (x1, y0 + bar_h), (120, 120, 120), 1)
    _text(out, "0", (x0 - 12, y0 + bar_h), 0.4, (0, 0, 0))
    _text(out, "1", (x1 + 3, y0 + bar_h), 0.4, (0, 0, 0))


def blob_mean_confidence(result: Any, params: dict[str, Any]) -> float | None:
    """The chosen blob's avg_conf (mean confidence of the cells under its box, as the
    detector scores it), on the grid after the frame; None without a blob."""
    b = result.blob
    if b is None:
        return None
    return float(blob_confidence(result.confidence_rows, b.x, b.y, b.w, b.h, params))
