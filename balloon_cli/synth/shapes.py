"""Drawing the objects of a synthetic scene as layers: foil balloons, hands, poles, boards.

A :class:`Layer` is a small patch, an alpha (coverage 0..1) and a colour, placed at a
pixel offset in the frame; it is clipped to the frame. Balloons are shaded per pixel
(numpy, vectorised over their bounding box): a crinkled-foil normal map that turns with
the balloon's spin, diffuse and environment light, sharp specular highlights and a hue
that shifts with the surface angle. Occluders are drawn with OpenCV (anti-aliased).

Colours are BGR in 8-bit units, float32.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

from balloon_cli.synth.motion import BalloonPose


@dataclass(frozen=True)
class Foil:
    """A foil colour: tints facing one way and the other (the hue shift), highlight colour."""

    tint_a: tuple[float, float, float]
    tint_b: tuple[float, float, float]
    spec: tuple[float, float, float]


FOILS = {
    "green": Foil((88, 200, 175), (120, 196, 112), (215, 255, 240)),
    "purple": Foil((190, 60, 120), (175, 70, 90), (245, 215, 235)),
    "red": Foil((60, 55, 215), (85, 45, 190), (210, 215, 255)),
    "blue": Foil((205, 95, 40), (190, 120, 50), (255, 235, 210)),
}

def _unit(x: float, y: float, z: float) -> tuple[float, float, float]:
    n = math.sqrt(x * x + y * y + z * z)
    return x / n, y / n, z / n


_LIGHT = _unit(-0.35, -0.65, 0.68)  # key light from the upper left, towards the camera
_HALF = _unit(_LIGHT[0], _LIGHT[1], _LIGHT[2] + 1.0)  # half vector with the view direction
_TEX_LAT, _TEX_LON = 32, 64
_SLEEVES = ((40.0, 40.0, 42.0), (90.0, 55.0, 35.0), (30.0, 45.0, 75.0), (120.0, 118.0, 115.0),
            (50.0, 35.0, 110.0), (25.0, 25.0, 25.0))  # grey, navy, brown, light grey, maroon
_SHIFT = 4  # OpenCV drawing: 4 fractional bits of sub-pixel precision
_ONE = 1 << _SHIFT


@dataclass(frozen=True)
class Layer:
    """A patch to composite: `alpha` (h, w) float32 0..1 and `colour` (h, w, 3) float32,
    top-left at frame pixel (`x0`, `y0`), already clipped to the frame; `area` is the
    unclipped shape's pixel count where known (balloons), else 0."""

    x0: int
    y0: int
    alpha: NDArray[np.float32]
    colour: NDArray[np.float32]
    area: int = 0

    def draw(self, frame: NDArray[np.float32]) -> None:
        h, w = self.alpha.shape
        roi = frame[self.y0:self.y0 + h, self.x0:self.x0 + w]
        a = self.alpha
        roi += (self.colour - roi) * cv2.merge([a, a, a])


class Scratch:
    """Reusable full-frame buffers for drawing occluders with OpenCV."""

    def __init__(self, w: int, h: int) -> None:
        self.mask = np.zeros((h, w), np.uint8)
        self.colour = np.zeros((h, w, 3), np.float32)

    def clear(self) -> None:
        self.mask.fill(0)
        self.colour.fill(0.0)

    def layer(self, shade_depth: float = 0.0) -> Layer | None:
        x, y, w, h = cv2.boundingRect(self.mask)
        if w == 0 or h == 0:
            return None
        mask = self.mask[y:y + h, x:x + w]
        alpha = mask.astype(np.float32) * np.float32(1 / 255)
        colour = self.colour[y:y + h, x:x + w].copy()
        if shade_depth > 0:  # darker near the outline: a cheap sense of volume
            inside = cv2.distanceTransform(mask, cv2.DIST_L2, 3)
            shade = np.minimum(inside * np.float32(1 / shade_depth), 1.0) * 0.3 + 0.7
            colour *= cv2.merge([shade, shade, shade])
        return Layer(x, y, alpha, colour)


def crinkle_texture(rng: np.random.Generator) -> NDArray[np.float32]:
    """A (lat, lon, 3) map of foil crinkles: normal tilt x, tilt y, brightness factor.

    Smooth wrinkles plus some sharper facets; wraps around in longitude so the balloon
    can spin.
    """
    fine = rng.standard_normal((_TEX_LAT, _TEX_LON, 3)).astype(np.float32)
    padded = np.pad(fine, ((4, 4), (4, 4), (0, 0)), mode="wrap")
    wrinkles = cv2.GaussianBlur(padded, (0, 0), 1.6)[4:-4, 4:-4]
    wrinkles /= wrinkles.std(axis=(0, 1)) + 1e-6
    facets = cv2.GaussianBlur(padded, (0, 0), 0.6)[4:-4, 4:-4]
    facets /= facets.std(axis=(0, 1)) + 1e-6
    tex = 0.75 * wrinkles + 0.35 * facets
    tex[..., :2] = np.clip(tex[..., :2] * 0.42, -1.2, 1.2)
    tex[..., 2] = np.clip(1.0 + 0.12 * tex[..., 2], 0.7, 1.3)
    return np.ascontiguousarray(tex, dtype=np.float32)


@dataclass(frozen=True)
class _Sprite:
    """Geometry of an upright balloon with integer semi-axes, centred in a square grid."""

    reach: int
    u: NDArray[np.float32]
    v: NDArray[np.float32]
    nz: NDArray[np.float32]
    lon: NDArray[np.float32]  # texture column before the spin
    lat: NDArray[np.float32]  # texture row
    rim: NDArray[np.float32]  # darkening towards the outline
    alpha: NDArray[np.float32]


@functools.lru_cache(maxsize=96)
def _sprite(ia: int, ib: int) -> _Sprite:
    reach = max(ia, ib) + 2
    xs = np.arange(-reach, reach + 1, dtype=np.float32)
    u = np.broadcast_to(xs[None, :] / np.float32(ia), (xs.size, xs.size)).copy()
    v = np.broadcast_to(xs[:, None] / np.float32(ib), (xs.size, xs.size)).copy()
    rho = np.sqrt(u * u + v * v)
    alpha = np.clip((1.0 - rho) * np.float32(min(ia, ib)) + 0.5, 0.0, 1.0)
    nz = np.sqrt(np.clip(1.0 - u * u - v * v, 0.0, 1.0))
    lon = np.arctan2(u, nz + 1e-6) * np.float32(_TEX_LON / (2 * math.pi))
    lat = (np.clip(v, -1.0, 1.0) + 1.0) * np.float32(0.5 * (_TEX_LAT - 1))
    rim = 0.55 + 0.45 * np.sqrt(nz)
    arrays = [a.astype(np.float32) for a in (u, v, nz, lon, lat, rim, alpha)]
    for a in arrays:
        a.flags.writeable = False
    return _Sprite(reach, *arrays)


def balloon(pose: BalloonPose, colour: str, texture: NDArray[np.float32],
            w: int, h: int) -> Layer | None:
    """A shaded foil balloon clipped to a `w` × `h` frame, or None when off-frame.

    The balloon is shaded on a cached upright sprite of integer size (crinkles turning
    with the spin, diffuse and environment light, specular highlights, hue shift with the
    surface angle), then warped to its exact centre, size and tilt. The layer's `area`
    counts the whole balloon's pixels (coverage >= 1/2), including any off-frame part.
    """
    reach = max(pose.a, pose.b) + 2
    x0, y0 = math.floor(pose.cx - reach), math.floor(pose.cy - reach)
    x1, y1 = math.ceil(pose.cx + reach) + 1, math.ceil(pose.cy + reach) + 1
    if x1 <= 0 or y1 <= 0 or x0 >= w or y0 >= h:
        return None
    ia, ib = max(2, round(pose.a)), max(2, round(pose.b))
    sp = _sprite(ia, ib)
    foil = FOILS[colour]
    shift = np.float32((pose.spin % (2 * math.pi)) * _TEX_LON / (2 * math.pi))
    facet = cv2.remap(texture, sp.lon + shift, sp.lat, cv2.INTER_LINEAR,
                      borderMode=cv2.BORDER_WRAP)
    nx = sp.u + facet[..., 0]
    ny = sp.v + facet[..., 1]
    norm = 1.0 / np.sqrt(nx * nx + ny * ny + sp.nz * sp.nz + 1e-6)
    nx *= norm
    ny *= norm
    nzn = sp.nz * norm
    lx, ly, lz = _LIGHT
    hx, hy, hz = _HALF
    # Unit normals: dot products are <= 1 already.
    diffuse = np.maximum(nx * lx + ny * ly + nzn * lz, 0.0)
    spec = np.maximum(nx * hx + ny * hy + nzn * hz, 0.5)  # 0.5: no denormals below
    spec *= spec
    spec *= spec
    spec *= spec  # ^8
    spec *= spec * spec * np.float32(0.9)  # ^24
    # The bright ceiling and curtains above, the dark floor below; foil edges turn dark.
    shade = (0.1 + 0.5 * diffuse + 0.19 * (1.0 - ny)) * facet[..., 2] * sp.rim
    mix = np.clip(0.5 + 0.6 * nx + 0.4 * facet[..., 0], 0.0, 1.0)
    ms = mix * shade
    channels = [np.float32(ta) * shade + np.float32(tb - ta) * ms + np.float32(sc) * spec
                for ta, tb, sc in zip(foil.tint_a, foil.tint_b, foil.spec)]
    rgba = cv2.merge([*channels, sp.alpha])
    # Sprite pixel s -> frame pixel c + R(tilt) S (s - reach), in the box's coordinates.
    c, s = math.cos(pose.tilt), math.sin(pose.tilt)
    sx, sy = pose.a / ia, pose.b / ib
    m00, m01, m10, m11 = c * sx, -s * sy, s * sx, c * sy
    r = sp.reach
    m = np.array([[m00, m01, pose.cx - x0 - (m00 + m01) * r],
                  [m10, m11, pose.cy - y0 - (m10 + m11) * r]])
    out = cv2.warpAffine(rgba, m, (x1 - x0, y1 - y0), flags=cv2.INTER_LINEAR,
                         borderMode=cv2.BORDER_CONSTANT, borderValue=(0, 0, 0, 0))
    area = int(np.count_nonzero(out[..., 3] >= 0.5))
    cx0, cy0 = max(0, -x0), max(0, -y0)
    cx1, cy1 = min(x1 - x0, w - x0), min(y1 - y0, h - y0)
    clip = out[cy0:cy1, cx0:cx1]
    return Layer(x0 + cx0, y0 + cy0, np.ascontiguousarray(clip[..., 3]), clip[..., :3], area)


def _pt(x: float, y: float) -> tuple[int, int]:
    return int(float(x) * _ONE + 0.5), int(float(y) * _ONE + 0.5)


def _stroke(s: Scratch, p: tuple[float, float], q: tuple[float, float], width: float,
            colour: tuple[float, float, float]) -> None:
    t = max(1, int(round(width)))
    cv2.line(s.mask, _pt(*p), _pt(*q), 255, t, cv2.LINE_AA, _SHIFT)
    cv2.line(s.colour, _pt(*p), _pt(*q), colour, t + 2, cv2.LINE_8, _SHIFT)


def hand(s: Scratch, x: float, y: float, size: float, heading: float,
         seed: int) -> tuple[Layer, ...]:
    """A hand reaching in: palm centred at (x, y), arm and sleeve trailing along `heading`."""
    s.clear()
    rng = np.random.default_rng(seed)
    skin = tuple(float(c) for c in np.array([120, 150, 195]) * rng.uniform(0.75, 1.1))
    sleeve = _SLEEVES[int(rng.integers(len(_SLEEVES)))]
    x, y, size = float(x), float(y), float(size)
    ux, uy = math.cos(heading), math.sin(heading)
    px, py = -uy, ux
    far = 4 * (s.mask.shape[0] + s.mask.shape[1])
    wrist = (x + ux * 1.6 * size, y + uy * 1.6 * size)
    _stroke(s, wrist, (x + ux * far, y + uy * far), 1.25 * size, sleeve)
    _stroke(s, (x, y), (x + ux * 2.2 * size, y + uy * 2.2 * size), 0.95 * size, skin)
    axes = (int(round(1.0 * size * _ONE)), int(round(0.85 * size * _ONE)))
    centre, angle = _pt(x, y), math.degrees(heading)
    cv2.ellipse(s.mask, centre, axes, angle, 0, 360, 255, -1, cv2.LINE_AA, _SHIFT)
    cv2.ellipse(s.colour, centre, (axes[0] + _ONE, axes[1] + _ONE), angle, 0, 360, skin, -1,
                cv2.LINE_8, _SHIFT)
    spread = rng.uniform(0.8, 1.2)
    for k, off in enumerate((-0.55, -0.2, 0.15, 0.5)):
        base = (x - ux * 0.7 * size + px * off * size, y - uy * 0.7 * size + py * off * size)
        length = size * (0.8 + 0.2 * (k in (1, 2)))
        fan = off * 0.35 * spread
        dx, dy = -ux * math.cos(fan) + px * math.sin(fan), -uy * math.cos(fan) + py * math.sin(fan)
        _stroke(s, base, (base[0] + dx * length, base[1] + dy * length), 0.3 * size, skin)
    thumb = (x + px * 0.8 * size, y + py * 0.8 * size)
    _stroke(s, thumb, (thumb[0] + (px - ux) * 0.6 * size, thumb[1] + (py - uy) * 0.6 * size),
            0.32 * size, skin)
    layer = s.layer(shade_depth=max(1.0, 0.35 * size))
    return (layer,) if layer is not None else ()


def pole(s: Scratch, x: float, y: float, width: float, axis: float) -> tuple[Layer, ...]:
    """A long dark pole (a light stand) through (x, y) along direction `axis`."""
    s.clear()
    far = 2 * (s.mask.shape[0] + s.mask.shape[1])
    ux, uy = math.cos(axis), math.sin(axis)
    p, q = (x - ux * far, y - uy * far), (x + ux * far, y + uy * far)
    _stroke(s, p, q, width, (42.0, 42.0, 46.0))
    off = (-uy * 0.25 * width, ux * 0.25 * width)
    t = max(1, int(round(0.2 * width)))
    cv2.line(s.colour, _pt(p[0] + off[0], p[1] + off[1]), _pt(q[0] + off[0], q[1] + off[1]),
             (92.0, 92.0, 98.0), t, cv2.LINE_8, _SHIFT)
    layer = s.layer()
    return (layer,) if layer is not None else ()


def board(s: Scratch, x: float, y: float, size: float, angle: float,
          seed: int) -> tuple[Layer, ...]:
    """A white board (a sheet, a whiteboard) centred at (x, y), larger than the target."""
    s.clear()
    rng = np.random.default_rng(seed)
    level = float(rng.uniform(222, 240))
    box = ((x, y), (2.6 * size, 2.0 * size), math.degrees(angle))
    pts = np.round(cv2.boxPoints(box) * _ONE).astype(np.int32)
    cv2.fillPoly(s.mask, [pts], 255, cv2.LINE_AA, _SHIFT)
    cv2.fillPoly(s.colour, [pts], (150.0, 150.0, 152.0), cv2.LINE_8, _SHIFT)
    cv2.polylines(s.colour, [pts], True, (150.0, 150.0, 152.0), 2, cv2.LINE_8, _SHIFT)
    inner = ((x, y), (2.6 * size - 4, 2.0 * size - 4), math.degrees(angle))
    ipts = np.round(cv2.boxPoints(inner) * _ONE).astype(np.int32)
    cv2.fillPoly(s.colour, [ipts], (level, level + 1, level), cv2.LINE_8, _SHIFT)
    layer = s.layer()
    return (layer,) if layer is not None else ()
