"""Rendering synthetic frames and their exact truth, one frame at a time.

:class:`Renderer` turns a :class:`~balloon_cli.synth.scene.Scene` into frames (uint8 BGR,
what ``cv2.imread`` returns) and a :class:`Truth` row each. Drawing is depth ordered:
background, objects behind the target, the target, then objects in front of it. The
truth comes from the same masks: a target pixel is visible when its coverage is at least
one half and nothing in front of it covers the pixel by at least one half.

Example:
    >>> from balloon_cli.synth.scene import get_scene
    >>> r = Renderer(get_scene("clean"), frames=10)
    >>> frame_bgr, truth = r.render(0)
    >>> frame_bgr.shape, truth.visible
    ((240, 320, 3), 1)
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from balloon_cli.synth import shapes
from balloon_cli.synth.background import gain_map, make_background
from balloon_cli.synth.motion import BalloonPose, Drifter, Event, TargetPath, plan_events
from balloon_cli.synth.scene import Scene

# Independent random streams per ingredient, so switching one off keeps the others.
_STREAM_TARGET, _STREAM_EVENTS, _STREAM_CROSS, _STREAM_DRIFT = 1, 2, 3, 4
_STREAM_BACKGROUND, _STREAM_EXPOSURE, _STREAM_NOISE, _STREAM_TEXTURE = 5, 6, 7, 8
_NOISE_BANK, _NOISE_PAD = 4, 16


@dataclass(frozen=True)
class Truth:
    """Ground truth for the target in one frame.

    Attributes:
        frame: 0-based frame index.
        x, y, w, h: bounding box of the target's visible pixels (top-left corner and size,
            pixels); all 0 when it is not visible.
        visible: 1 if any target pixel is visible, 0 when fully occluded or out of frame.
        cx, cy: centre of the whole balloon (visible or not), pixels, pixel centres at
            integer coordinates; may lie outside the frame.
        occluded_fraction: share of the whole balloon's area that is not visible, hidden
            by objects in front of it or cut off by the frame edge (0..1).
    """

    frame: int
    x: int
    y: int
    w: int
    h: int
    visible: int
    cx: float
    cy: float
    occluded_fraction: float


@dataclass(frozen=True)
class SceneObject:
    """Something drawn in a frame besides the background (for tests and debugging).

    `kind` is ``target``, ``distractor``, ``crosser`` or an occluder kind; (`cx`, `cy`)
    its centre in pixels; `size` its radius (balloons) or half-size in pixels.
    """

    kind: str
    colour: str
    cx: float
    cy: float
    size: float
    front: bool


class _Visibility:
    """The target's visible-pixel mask, clipped to the frame, in frame coordinates."""

    def __init__(self, x0: int, y0: int, mask: NDArray[np.bool_]) -> None:
        self.x0, self.y0, self.mask = x0, y0, mask

    def cover(self, layer: shapes.Layer) -> None:
        h, w = self.mask.shape
        lh, lw = layer.alpha.shape
        ax0, ay0 = max(self.x0, layer.x0), max(self.y0, layer.y0)
        ax1, ay1 = min(self.x0 + w, layer.x0 + lw), min(self.y0 + h, layer.y0 + lh)
        if ax1 <= ax0 or ay1 <= ay0:
            return
        over = layer.alpha[ay0 - layer.y0:ay1 - layer.y0, ax0 - layer.x0:ax1 - layer.x0] >= 0.5
        self.mask[ay0 - self.y0:ay1 - self.y0, ax0 - self.x0:ax1 - self.x0] &= ~over


class Renderer:
    """Renders frame ``i`` of a scene, for ``0 <= i < frames``, independently of the others.

    Args:
        scene: the scene parameters.
        frames: clip length; events are planned up to it (a longer clip starts with the
            same frames as a shorter one).
    """

    def __init__(self, scene: Scene, frames: int) -> None:
        self.scene = scene
        self.frames = int(frames)
        self.resolution_wh = scene.resolution_wh
        seed = scene.seed

        def stream(k: int) -> np.random.Generator:
            return np.random.default_rng([seed, k])

        self.target = TargetPath(scene, self.frames, stream(_STREAM_TARGET))
        self.events: tuple[Event, ...] = tuple(plan_events(
            scene, self.frames, self.target, stream(_STREAM_EVENTS), stream(_STREAM_CROSS)))
        drift = stream(_STREAM_DRIFT)
        self.drifters = tuple(Drifter(scene, k, drift) for k in range(scene.distractors))
        self._background = make_background(scene, stream(_STREAM_BACKGROUND))
        self._gain = gain_map(scene)
        ex = stream(_STREAM_EXPOSURE)
        self._exposure = (ex.uniform(8, 14) * scene.fps, ex.uniform(3, 5) * scene.fps,
                          ex.uniform(0, 2 * np.pi), ex.uniform(0, 2 * np.pi))
        w, h = self.resolution_wh
        noise = stream(_STREAM_NOISE)
        self._noise = (noise.standard_normal((_NOISE_BANK, h + _NOISE_PAD, w + _NOISE_PAD, 3),
                                             dtype=np.float32) * np.float32(scene.noise)
                       if scene.noise > 0 else None)
        tex = stream(_STREAM_TEXTURE)
        self._target_texture = shapes.crinkle_texture(tex)
        self._drifter_textures = tuple(shapes.crinkle_texture(np.random.default_rng(d.seed))
                                       for d in self.drifters)
        self._event_textures = tuple(
            shapes.crinkle_texture(np.random.default_rng(e.seed))
            if e.kind in ("crosser", "balloon") else None for e in self.events)
        self._frame = np.empty((h, w, 3), np.float32)
        self._scratch = shapes.Scratch(w, h)

    def exposure(self, i: int) -> float:
        """Global brightness gain at frame `i` (1 = nominal)."""
        p1, p2, f1, f2 = self._exposure
        drift = (0.7 * math.sin(2 * math.pi * i / p1 + f1)
                 + 0.3 * math.sin(2 * math.pi * i / p2 + f2))
        return 1.0 + self.scene.exposure_drift * drift

    def objects(self, i: int) -> tuple[SceneObject, ...]:
        """What is drawn at frame `i` besides the background, target first."""
        pose = self.target.pose(i)
        out = [SceneObject("target", self.scene.target_colour, pose.cx, pose.cy, pose.a, False)]
        for d in self.drifters:
            p = d.pose(i)
            out.append(SceneObject("distractor", d.colour, p.cx, p.cy, p.a, d.front))
        for e in self.events:
            if e.active(i):
                x, y = e.position(i)
                colour = e.colour if e.kind in ("crosser", "balloon") else ""
                out.append(SceneObject(e.kind, colour, x, y, e.size, e.front))
        return tuple(out)

    def render(self, i: int) -> tuple[NDArray[np.uint8], Truth]:
        """Frame `i` as (height, width, 3) uint8 BGR, and the target's truth."""
        if not 0 <= i < self.frames:
            raise IndexError(f"frame {i} outside 0..{self.frames - 1}")
        w, h = self.resolution_wh
        frame = self._frame
        np.copyto(frame, self._background)
        behind: list[tuple[shapes.Layer, ...]] = []
        front: list[tuple[shapes.Layer, ...]] = []
        for d, tex in zip(self.drifters, self._drifter_textures):
            layer = shapes.balloon(d.pose(i), d.colour, tex, w, h)
            if layer is not None:
                (front if d.front else behind).append((layer,))
        for e, tex in zip(self.events, self._event_textures):
            if not e.active(i):
                continue
            layers = self._event_layers(e, tex, i)
            if layers:
                (front if e.front else behind).append(layers)
        for layers in behind:
            for layer in layers:
                layer.draw(frame)
        pose = self.target.pose(i)
        target = shapes.balloon(pose, self.scene.target_colour, self._target_texture, w, h)
        if target is not None:
            target.draw(frame)
            vis = _Visibility(target.x0, target.y0, target.alpha >= 0.5)
            for layers in front:
                for layer in layers:
                    layer.draw(frame)
                    vis.cover(layer)
        else:
            for layers in front:
                for layer in layers:
                    layer.draw(frame)
            vis = None
        truth = _truth(i, pose, vis, target.area if target is not None else 0)
        return self._finish(frame, i), truth

    def __iter__(self) -> Iterator[tuple[NDArray[np.uint8], Truth]]:
        for i in range(self.frames):
            yield self.render(i)

    def _event_layers(self, e: Event, tex: NDArray[np.float32] | None,
                      i: int) -> tuple[shapes.Layer, ...]:
        w, h = self.resolution_wh
        x, y = e.position(i)
        if tex is not None:
            r = e.size
            pose = BalloonPose(x, y, r, r * 1.07, 0.0, e.seed % 628 / 100 + 0.02 * i)
            layer = shapes.balloon(pose, e.colour, tex, w, h)
            return (layer,) if layer is not None else ()
        heading = math.atan2(e.velocity[1], e.velocity[0])
        if e.kind == "hand":
            return shapes.hand(self._scratch, x, y, e.size, heading, e.seed)
        if e.kind == "pole":
            return shapes.pole(self._scratch, x, y, e.size, heading + math.pi / 2 + e.angle)
        return shapes.board(self._scratch, x, y, e.size, e.angle, e.seed)

    def _finish(self, frame: NDArray[np.float32], i: int) -> NDArray[np.uint8]:
        np.multiply(frame, self._gain, out=frame)
        frame *= np.float32(self.exposure(i))
        if self._noise is not None:
            pick = np.random.default_rng([self.scene.seed, _STREAM_NOISE, i]).integers(
                0, [_NOISE_BANK, _NOISE_PAD, _NOISE_PAD])
            h, w = frame.shape[:2]
            frame += self._noise[pick[0], pick[1]:pick[1] + h, pick[2]:pick[2] + w]
        frame += np.float32(0.5)
        np.clip(frame, 0.0, 255.0, out=frame)
        return frame.astype(np.uint8)


def _truth(i: int, pose: BalloonPose, vis: _Visibility | None, full: int) -> Truth:
    if vis is None or not vis.mask.any():
        return Truth(i, 0, 0, 0, 0, 0, round(pose.cx, 3), round(pose.cy, 3), 1.0)
    rows = np.flatnonzero(vis.mask.any(axis=1))
    cols = np.flatnonzero(vis.mask.any(axis=0))
    count = int(np.count_nonzero(vis.mask))
    hidden = min(1.0, max(0.0, 1.0 - count / full)) if full else 0.0
    return Truth(i, vis.x0 + int(cols[0]), vis.y0 + int(rows[0]), int(cols[-1] - cols[0] + 1),
                 int(rows[-1] - rows[0] + 1), 1, round(pose.cx, 3), round(pose.cy, 3),
                 round(hidden, 4))
