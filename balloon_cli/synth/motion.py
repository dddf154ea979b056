"""Seeded motion plans: where each object of a synthetic scene is at frame ``i``.

Everything here is numbers, no pixels. Paths are closed-form functions of the frame
index (sums of sinusoids plus smooth dashes), so any frame can be rendered on its own and
memory does not grow with the clip. Events (occluder passes, crossings, dashes) are drawn
in order from their own random stream until the clip's horizon, so a longer clip starts
with exactly the frames of a shorter one.

Coordinates are pixels with the centre of the top-left pixel at (0, 0).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from balloon_cli.synth.scene import Scene


@dataclass(frozen=True)
class BalloonPose:
    """One balloon at one frame: centre (px), semi-axes (px), tilt (rad), spin phase (rad)."""

    cx: float
    cy: float
    a: float
    b: float
    tilt: float
    spin: float


@dataclass(frozen=True)
class Event:
    """A pass of an occluder or a crossing balloon near the target.

    The object is at `anchor` at frame `t0` and moves with `velocity` (px/frame) before
    and after, pausing for about `hold` frames around `t0`. ``kind == "hand"`` reaches in
    from the direction of `velocity` and withdraws the same way; other kinds pass through.
    """

    kind: str
    t0: float
    start: float
    stop: float
    anchor: tuple[float, float]
    velocity: tuple[float, float]
    hold: float
    size: float
    colour: str
    front: bool
    angle: float
    seed: int

    def active(self, i: int) -> bool:
        return self.start <= i <= self.stop

    def position(self, i: float) -> tuple[float, float]:
        tau = i - self.t0
        half = self.hold / 2.0
        if self.kind == "hand":
            d = _soft_plus(abs(tau) - half)
        else:
            d = tau - half * math.tanh(tau / half) if half > 0 else tau
        return (self.anchor[0] + self.velocity[0] * d, self.anchor[1] + self.velocity[1] * d)


def _soft_plus(x: float, k: float = 3.0) -> float:
    return k * math.log1p(math.exp(x / k)) if x < 30 * k else x


def _smoothstep(s: float) -> float:
    s = min(1.0, max(0.0, s))
    return s * s * (3.0 - 2.0 * s)


class _Wander:
    """Smooth bounded wandering: three sinusoids per axis with random phases."""

    def __init__(self, rng: np.random.Generator, amp_x: float, amp_y: float, fps: float,
                 slow: float = 1.0) -> None:
        self._fx = rng.uniform([0.04, 0.13, 0.35], [0.09, 0.25, 0.6]) * slow / fps
        self._fy = rng.uniform([0.05, 0.15, 0.4], [0.1, 0.3, 0.7]) * slow / fps
        self._px = rng.uniform(0, 2 * np.pi, 3)
        self._py = rng.uniform(0, 2 * np.pi, 3)
        self._ax = amp_x * np.array([0.62, 0.28, 0.1])
        self._ay = amp_y * np.array([0.6, 0.3, 0.1])

    def at(self, i: float) -> tuple[float, float]:
        dx = float(np.dot(self._ax, np.sin(2 * np.pi * self._fx * i + self._px)))
        dy = float(np.dot(self._ay, np.sin(2 * np.pi * self._fy * i + self._py)))
        return dx, dy


class TargetPath:
    """The target's pose at any frame: wander around an anchor that dashes now and then."""

    def __init__(self, scene: Scene, horizon: int, rng: np.random.Generator) -> None:
        w, h = scene.resolution_wh
        self.radius = scene.target_size * h
        self._wander = _Wander(rng, 0.3 * w * scene.motion, 0.22 * h * scene.motion, scene.fps)
        self._depth = (rng.uniform(0.03, 0.07) / scene.fps, rng.uniform(0, 2 * np.pi))
        self._swing = (rng.uniform(0.3, 0.6) / scene.fps, rng.uniform(0, 2 * np.pi))
        self._aspect = rng.uniform(1.04, 1.12)
        self._spin = (2 * np.pi * scene.spin / scene.fps, rng.uniform(0, 2 * np.pi))
        home = (w * rng.uniform(0.42, 0.58), h * rng.uniform(0.4, 0.55))
        # Dashes: (start frame, duration, from anchor, to anchor), drawn until the horizon.
        self._dashes: list[tuple[float, float, tuple[float, float], tuple[float, float]]] = []
        if scene.fast_moves > 0:
            mean_gap = 100.0 / scene.fast_moves
            t, here, outside = rng.uniform(0.3, 1.0) * mean_gap, home, False
            while t < horizon:
                dur = rng.uniform(4, 10)
                if not outside and rng.random() < scene.exits:
                    side = rng.choice([-1.0, 1.0])
                    there = (w / 2 + side * (w / 2 + 2.5 * self.radius + 0.3 * w * scene.motion),
                             h * rng.uniform(0.3, 0.7))
                    outside = True
                else:
                    there = (w * rng.uniform(0.25, 0.75), h * rng.uniform(0.3, 0.7))
                    outside = False
                self._dashes.append((t, dur, here, there))
                here = there
                t += dur + max(20.0, rng.exponential(mean_gap))
        self._home = home

    def anchor(self, i: float) -> tuple[float, float]:
        x, y = self._home
        for start, dur, here, there in self._dashes:
            if i < start:
                break
            s = _smoothstep((i - start) / dur)
            x, y = here[0] + (there[0] - here[0]) * s, here[1] + (there[1] - here[1]) * s
        return x, y

    def centre(self, i: float) -> tuple[float, float]:
        ax, ay = self.anchor(i)
        dx, dy = self._wander.at(i)
        return ax + dx, ay + dy

    def pose(self, i: int) -> BalloonPose:
        cx, cy = self.centre(i)
        scale = 1.0 + 0.15 * math.sin(2 * math.pi * self._depth[0] * i + self._depth[1])
        a = self.radius * scale
        tilt = 0.08 * math.sin(2 * math.pi * self._swing[0] * i + self._swing[1])
        spin = self._spin[0] * i + self._spin[1] + 0.3 * math.sin(0.05 * i)
        return BalloonPose(cx, cy, a, a * self._aspect, tilt, spin)


class Drifter:
    """A distractor balloon drifting slowly around its home position."""

    def __init__(self, scene: Scene, index: int, rng: np.random.Generator) -> None:
        w, h = scene.resolution_wh
        self.colour = scene.distractor_colours[index % len(scene.distractor_colours)]
        self.front = bool(rng.random() < 0.3)
        near = 1.15 if self.front else 1.0
        self.radius = scene.target_size * h * rng.uniform(0.55, 1.0) * near
        self.home = (w * rng.uniform(0.08, 0.92), h * rng.uniform(0.25, 0.85))
        self._wander = _Wander(rng, 0.12 * w, 0.08 * h, scene.fps, slow=0.6)
        self._aspect = rng.uniform(1.03, 1.12)
        self._spin = (2 * np.pi * rng.uniform(0.03, 0.15) / scene.fps, rng.uniform(0, 2 * np.pi))
        self.seed = int(rng.integers(2**31))

    def pose(self, i: int) -> BalloonPose:
        dx, dy = self._wander.at(i)
        return BalloonPose(self.home[0] + dx, self.home[1] + dy, self.radius,
                           self.radius * self._aspect, 0.0, self._spin[0] * i + self._spin[1])


def plan_events(scene: Scene, horizon: int, target: TargetPath,
                occluder_rng: np.random.Generator,
                crossing_rng: np.random.Generator) -> list[Event]:
    """Occluder passes and same-colour crossings up to frame `horizon`, in start order.

    Each event draws its time and parameters from its ingredient's stream in a fixed order,
    so the events of a shorter horizon are a prefix of those of a longer one.
    """
    events: list[Event] = []
    for t0 in _times(occluder_rng, scene.occluders, (12.0, 35.0), horizon):
        events.append(_occluder(scene, t0, target, occluder_rng))
    for t0 in _times(crossing_rng, scene.crossings, (20.0, 60.0), horizon):
        events.append(_crosser(scene, t0, target, crossing_rng))
    events.sort(key=lambda e: (e.start, e.t0))
    return events


def _times(rng: np.random.Generator, rate: float, first: tuple[float, float],
           horizon: int):
    # A generator: the caller draws the event's parameters between two times.
    if rate <= 0:
        return
    gap = 100.0 / rate
    t = rng.uniform(*first)
    while t < horizon + 40:
        yield t
        t += max(25.0, rng.uniform(0.5, 1.5) * gap)


def _occluder(scene: Scene, t0: float, target: TargetPath, rng: np.random.Generator) -> Event:
    w, h = scene.resolution_wh
    r = target.radius
    kind = str(rng.choice(scene.occluder_kinds))
    size = scene.occluder_size * r * rng.uniform(0.85, 1.15)
    if kind == "hand":
        heading = rng.uniform(-0.9, 0.9) + (math.pi if rng.random() < 0.5 else 0.0)
        if rng.random() < 0.3:  # sometimes from below
            heading = math.pi / 2 + rng.uniform(-0.4, 0.4)
        speed = rng.uniform(7.0, 14.0) * w / 320
        size *= 0.75  # the palm's half-length; fingers and arm come on top
        hold = rng.uniform(4, 16)
        offset = rng.normal(0, 0.15, 2) * r
    elif kind == "pole":
        heading = (0.0 if rng.random() < 0.5 else math.pi) + rng.uniform(-0.2, 0.2)
        speed = rng.uniform(3.0, 8.0) * w / 320
        hold = 0.0
        offset = rng.normal(0, 0.25, 2) * r
        size = size * rng.uniform(0.25, 0.5)  # poles are thin: never a full occluder
    else:  # board or near balloon
        heading = rng.uniform(-0.5, 0.5) + (math.pi if rng.random() < 0.5 else 0.0)
        speed = rng.uniform(3.0, 7.0) * w / 320
        hold = rng.uniform(0, 14) if kind == "board" else 0.0
        offset = rng.normal(0, 0.2, 2) * r
    colour = str(rng.choice(("purple", "red")))
    angle = rng.uniform(-0.3, 0.3)
    seed = int(rng.integers(2**31))
    cx, cy = target.centre(t0)
    span = hold / 2 + (math.hypot(w, h) + 4 * size) / speed + 2
    return Event(kind, t0, t0 - span, t0 + span, (cx + offset[0], cy + offset[1]),
                 (speed * math.cos(heading), speed * math.sin(heading)), hold, size, colour,
                 True, angle, seed)


def _crosser(scene: Scene, t0: float, target: TargetPath, rng: np.random.Generator) -> Event:
    w, h = scene.resolution_wh
    r = target.radius
    heading = rng.uniform(-0.35, 0.35) + (math.pi if rng.random() < 0.5 else 0.0)
    speed = rng.uniform(2.5, 5.0) * w / 320
    size = r * rng.uniform(0.85, 1.1)
    offset = (rng.normal(0, 0.2) * r, rng.uniform(-0.6, 0.6) * r)
    front = bool(rng.random() < 0.4)
    seed = int(rng.integers(2**31))
    cx, cy = target.centre(t0)
    span = (math.hypot(w, h) + 4 * size) / speed + 2
    return Event("crosser", t0, t0 - span, t0 + span, (cx + offset[0], cy + offset[1]),
                 (speed * math.cos(heading), speed * math.sin(heading)), 0.0, size,
                 scene.target_colour, front, 0.0, seed)
