"""Shared, cached renders of the named scenes (rendering is the slow part of these tests)."""

from __future__ import annotations

import functools

import numpy as np
import pytest

from balloon_cli.synth import Renderer, SceneObject, Truth, get_scene

CLIP_FRAMES = 200


def rendered(name: str, frames: int = CLIP_FRAMES, seed: int | None = None,
             keep_every: int = 10):
    """Truth and objects of every frame of a named scene, and every `keep_every`-th frame."""
    return _rendered(name, frames, seed, keep_every)


@functools.lru_cache(maxsize=None)
def _rendered(name: str, frames: int, seed: int | None, keep_every: int
              ) -> tuple[tuple[Truth, ...], tuple[tuple[SceneObject, ...], ...],
                         dict[int, np.ndarray]]:
    renderer = Renderer(get_scene(name, seed=seed), frames)
    truths, objects, kept = [], [], {}
    for i in range(frames):
        frame, truth = renderer.render(i)
        truths.append(truth)
        objects.append(renderer.objects(i))
        if i % keep_every == 0:
            kept[i] = frame
    return tuple(truths), tuple(objects), kept


def green_share(frame_bgr: np.ndarray, t: Truth) -> float:
    """Share of the truth box's pixels that are green (HSV hue 25..90 of 180, saturation >= 60)."""
    import cv2

    box = frame_bgr[t.y:t.y + t.h, t.x:t.x + t.w]
    hsv = cv2.cvtColor(box, cv2.COLOR_BGR2HSV).reshape(-1, 3)
    green = (hsv[:, 0] >= 25) & (hsv[:, 0] <= 90) & (hsv[:, 1] >= 60)
    return float(green.mean())


@pytest.fixture(scope="session")
def render_scene():
    """``render_scene(name, frames=200, seed=None)`` -> (truths, objects, {i: frame}), cached."""
    return rendered


@pytest.fixture(scope="session")
def green():
    """``green(frame_bgr, truth)`` -> share of green pixels in the truth box."""
    return green_share
