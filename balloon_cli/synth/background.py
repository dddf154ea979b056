"""Static backgrounds for synthetic scenes, drawn once per clip.

Three kinds, modelled on the Nicla Vision frames of the test arena: ``arena`` (a hall:
white curtains, concrete walls, windows, shelving with hanging balloons, a dark floor with
light mats and arrows, tables and stands), ``white-wall`` (a white curtain filling most
of the frame) and ``plain`` (a grey wall over a grey floor). All are neutral grey/white;
the sensor's green cast and the vignette are applied later, per frame, with the exposure.
"""

from __future__ import annotations

import cv2
import numpy as np
from numpy.typing import NDArray

from balloon_cli.synth.scene import Scene


def make_background(scene: Scene, rng: np.random.Generator) -> NDArray[np.float32]:
    """The scene's background: (height, width, 3) float32 BGR in 8-bit units (0..255)."""
    w, h = scene.resolution_wh
    if scene.background == "white-wall":
        img = _white_wall(w, h, scene.clutter, rng)
    elif scene.background == "plain":
        img = _plain(w, h, scene.clutter, rng)
    else:
        img = _arena(w, h, scene.clutter, rng)
    img = cv2.GaussianBlur(img, (3, 3), 0.7)
    return np.clip(img, 0.0, 255.0).astype(np.float32)


def gain_map(scene: Scene) -> NDArray[np.float32]:
    """Per-pixel, per-channel gain: vignette times the green cast, (height, width, 3) float32.

    The cast lifts green and pulls blue (most) and red down, so white and grey surfaces
    look slightly green-yellow as on the real sensor.
    """
    w, h = scene.resolution_wh
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
    r2 = ((xx - (w - 1) / 2) / (w / 2)) ** 2 + ((yy - (h - 1) / 2) / (h / 2)) ** 2
    vignette = 1.0 - 0.11 * r2
    c = scene.green_cast
    cast = np.array([1.0 - 0.9 * c, 1.0 + 0.35 * c, 1.0 - 0.35 * c], np.float32)
    return (vignette[..., None] * cast).astype(np.float32)


def _vertical_gradient(h: int, w: int, top: float, bottom: float) -> NDArray[np.float32]:
    col = np.linspace(top, bottom, h, dtype=np.float32)[:, None, None]
    return np.broadcast_to(col, (h, w, 3)).copy()


def _curtain(img: NDArray[np.float32], x0: int, x1: int, y0: int, y1: int,
             rng: np.random.Generator, level: float) -> None:
    """White curtain with soft vertical folds between x0..x1, y0..y1."""
    x0, x1, y0, y1 = max(0, x0), min(img.shape[1], x1), max(0, y0), min(img.shape[0], y1)
    if x1 <= x0 or y1 <= y0:
        return
    xs = np.arange(x0, x1, dtype=np.float32)
    period = rng.uniform(9, 22) * img.shape[1] / 320
    folds = (np.sin(2 * np.pi * xs / period + rng.uniform(0, 6.3))
             + 0.5 * np.sin(2 * np.pi * xs / (period * 2.7) + rng.uniform(0, 6.3)))
    row = level * (1.0 - 0.035 * (folds + 1.5))
    ys = np.linspace(0.0, 1.0, y1 - y0, dtype=np.float32)[:, None]
    shade = row[None, :] * (1.0 - 0.06 * ys)
    img[y0:y1, x0:x1] = shade[..., None]


def _hanging_balloons(img: NDArray[np.float32], x0: int, x1: int, y: int, r: int,
                      rng: np.random.Generator) -> None:
    colours = [(150, 55, 40), (120, 45, 70), (160, 70, 45)]  # blue / purple foil, far away
    x = x0 + r
    while x < x1 - r:
        c = colours[int(rng.integers(len(colours)))]
        cy = y + int(rng.integers(-2, 3))
        cv2.line(img, (x, 0), (x, cy), (70.0, 70.0, 70.0), 1)
        cv2.ellipse(img, (x, cy), (r, int(r * 1.1)), 0, 0, 360, c, -1, cv2.LINE_AA)
        cv2.circle(img, (x - r // 3, cy - r // 3), max(1, r // 4), (230, 200, 190), -1)
        x += int(2 * r + rng.integers(1, 2 * r + 2))


def _floor_features(img: NDArray[np.float32], horizon: int, clutter: float,
                    rng: np.random.Generator) -> None:
    h, w = img.shape[:2]
    n_mats = int(round(clutter * 2.5))
    for _ in range(n_mats):  # dark puzzle mats, in rough perspective
        cx, cy = rng.uniform(0, w), rng.uniform(horizon + 0.15 * (h - horizon), h)
        depth = (cy - horizon) / max(1, h - horizon)
        mw, mh = rng.uniform(0.25, 0.5) * w * depth, rng.uniform(0.08, 0.18) * h * depth
        pts = np.array([[cx - mw, cy - mh], [cx + mw, cy - mh],
                        [cx + mw * 1.2, cy + mh], [cx - mw * 1.2, cy + mh]], np.int32)
        cv2.fillPoly(img, [pts], (44.0, 44.0, 46.0), cv2.LINE_AA)
        cv2.polylines(img, [pts], True, (70.0, 70.0, 72.0), 1, cv2.LINE_AA)
    for _ in range(int(round(clutter * 1.5)) + 1):  # light mats and white arrows
        cx, cy = rng.uniform(0.1, 0.9) * w, rng.uniform(horizon + 0.3 * (h - horizon), h)
        s = rng.uniform(0.12, 0.25) * w * (cy - horizon) / max(1, h - horizon) + 6
        level = rng.uniform(195, 225)
        if rng.random() < 0.5:  # arrow
            d = rng.choice([-1.0, 1.0])
            pts = np.array([[cx - d * s, cy - 0.25 * s], [cx, cy - 0.25 * s], [cx, cy - 0.6 * s],
                            [cx + d * s, cy], [cx, cy + 0.6 * s], [cx, cy + 0.25 * s],
                            [cx - d * s, cy + 0.25 * s]], np.int32)
        else:
            pts = np.array([[cx - s, cy - 0.3 * s], [cx + s, cy - 0.3 * s],
                            [cx + 1.2 * s, cy + 0.35 * s], [cx - 1.2 * s, cy + 0.35 * s]],
                           np.int32)
        cv2.fillPoly(img, [pts], (level, level, level), cv2.LINE_AA)


def _furniture(img: NDArray[np.float32], horizon: int, clutter: float,
               rng: np.random.Generator) -> None:
    h, w = img.shape[:2]
    for _ in range(int(round(clutter * 3))):
        kind = rng.integers(3)
        x = int(rng.uniform(0, w))
        base = int(horizon + rng.uniform(0.0, 0.25) * (h - horizon))
        s = rng.uniform(0.06, 0.14) * h
        dark = float(rng.uniform(20, 55))
        if kind == 0:  # table: top and legs
            tw = int(s * rng.uniform(1.5, 3))
            top = int(base - s)
            cv2.rectangle(img, (x, top), (x + tw, top + 2), (dark + 90,) * 3, -1)
            for lx in (x + 2, x + tw - 2):
                cv2.line(img, (lx, top), (lx, base), (dark,) * 3, 1, cv2.LINE_AA)
        elif kind == 1:  # box / case / chair
            bw, bh = int(s * rng.uniform(0.8, 1.6)), int(s * rng.uniform(0.6, 1.3))
            tint = rng.uniform(0.8, 1.2, 3) * dark
            cv2.rectangle(img, (x, base - bh), (x + bw, base), tuple(float(t) for t in tint), -1)
        else:  # light stand: a tripod
            top = int(base - s * rng.uniform(2, 4))
            for dx in (-s * 0.5, 0, s * 0.5):
                cv2.line(img, (x, int(base - s * 0.5)), (int(x + dx), base), (dark,) * 3, 1,
                         cv2.LINE_AA)
            cv2.line(img, (x, top), (x, int(base - s * 0.5)), (dark,) * 3, 1, cv2.LINE_AA)


def _arena(w: int, h: int, clutter: float, rng: np.random.Generator) -> NDArray[np.float32]:
    horizon = int(h * rng.uniform(0.38, 0.5))
    img = _vertical_gradient(h, w, 168, 150)
    floor = _vertical_gradient(h - horizon, w, rng.uniform(105, 135), rng.uniform(55, 75))
    img[horizon:] = floor
    x = 0
    while x < w:  # wall segments
        seg = int(rng.uniform(0.18, 0.45) * w)
        kind = rng.choice(["curtain", "concrete", "window", "shelf"], p=[0.4, 0.25, 0.15, 0.2])
        if kind == "curtain":
            _curtain(img, x, x + seg, int(h * 0.04), horizon + 2, rng, rng.uniform(222, 240))
        elif kind == "concrete":
            level = rng.uniform(140, 180)
            img[:horizon, x:x + seg] = level
            for y in range(int(rng.uniform(4, 9)), horizon, int(rng.uniform(6, 10))):
                img[y, x:x + seg] *= 0.93
        elif kind == "window":
            img[:horizon, x:x + seg] = rng.uniform(120, 160)
            cv2.rectangle(img, (x + 3, int(h * 0.03)), (x + seg - 3, int(horizon * 0.55)),
                          (248.0, 248.0, 246.0), -1)
        else:
            img[:horizon, x:x + seg] = rng.uniform(60, 90)
            for y in range(int(horizon * 0.3), horizon, max(4, int(h * 0.06))):
                cv2.line(img, (x, y), (x + seg, y), (110.0, 110.0, 110.0), 1)
            if clutter > 0.3:
                _hanging_balloons(img, x, x + seg, int(h * 0.08), max(3, int(h * 0.04)), rng)
        x += seg
    img[: max(2, int(h * 0.035))] *= 0.45  # ceiling beams
    _floor_features(img, horizon, clutter, rng)
    _furniture(img, horizon, clutter, rng)
    return img


def _white_wall(w: int, h: int, clutter: float,
                rng: np.random.Generator) -> NDArray[np.float32]:
    horizon = int(h * rng.uniform(0.78, 0.86))
    img = _vertical_gradient(h, w, 120, 70)
    _curtain(img, 0, w, 0, horizon, rng, rng.uniform(228, 242))
    img[horizon:] = _vertical_gradient(h - horizon, w, 95, 62)
    cv2.line(img, (0, horizon), (w, horizon), (180.0, 180.0, 180.0), 1, cv2.LINE_AA)
    _furniture(img, horizon, clutter * 0.5, rng)
    return img


def _plain(w: int, h: int, clutter: float, rng: np.random.Generator) -> NDArray[np.float32]:
    horizon = int(h * rng.uniform(0.5, 0.6))
    img = _vertical_gradient(h, w, rng.uniform(165, 185), rng.uniform(150, 165))
    img[horizon:] = _vertical_gradient(h - horizon, w, rng.uniform(120, 135),
                                       rng.uniform(80, 95))
    for _ in range(int(round(clutter * 3))):  # a few doors / panels
        x, pw = int(rng.uniform(0, w)), int(rng.uniform(0.08, 0.2) * w)
        level = float(rng.uniform(120, 200))
        cv2.rectangle(img, (x, int(horizon * rng.uniform(0.2, 0.5))), (x + pw, horizon),
                      (level, level, level), -1)
    return img
