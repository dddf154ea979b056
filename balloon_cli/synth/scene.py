"""Scene parameters for the synthetic-clip generator, and the fixed suite of named scenes.

A :class:`Scene` is a frozen, validated set of knobs, one (or two) per ingredient:
the target foil balloon and its motion, occluders, distractor balloons, same-coloured
crossers, the background, the sensor's green cast, exposure drift and noise. Every
strength is a plain number where ``0`` switches the ingredient off. With the same
`seed` a scene renders the same frames, bit for bit.

Example:
    >>> scene = get_scene("occlusion", seed=7)
    >>> scene.resolution_wh
    (320, 240)
    >>> with_more = scene.replace(occluders=4.0)
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

from balloon_cli.errors import SceneError


SIZES: Mapping[str, tuple[int, int]] = MappingProxyType({"QVGA": (320, 240),
                                                         "HQVGA": (240, 160)})
BACKGROUNDS = ("arena", "white-wall", "plain")
BALLOON_COLOURS = ("green", "purple", "red", "blue")
OCCLUDER_KINDS = ("hand", "pole", "board", "balloon")


@dataclass(frozen=True)
class Scene:
    """Everything that defines a synthetic clip except its length.

    Sizes are relative to the frame height so a scene looks alike in QVGA and HQVGA;
    rates are events per 100 frames; durations are in frames.

    Attributes:
        name: the suite name, or ``"custom"``.
        seed: seeds every random choice (paths, events, textures, background, noise).
        size: ``"QVGA"`` (320×240) or ``"HQVGA"`` (240×160).
        fps: frames per second of the clip and of all motion.
        background: ``"arena"`` (cluttered hall, curtains, mats), ``"white-wall"``
            (a white curtain filling most of the frame) or ``"plain"`` (grey wall, grey floor).
        clutter: amount of background clutter, 0 (none) to 2 (busy).
        target_colour: colour of the tracked foil balloon.
        target_size: target radius as a share of the frame height.
        motion: amplitude of the target's smooth wandering (0 = hovers in place, 1 = most
            of the frame).
        fast_moves: fast dashes of the target to a new place, per 100 frames.
        exits: share of the dashes that leave the frame (the target comes back later).
        spin: spin of the target about its vertical axis, revolutions per second.
        occluders: occluder passes in front of the target, per 100 frames.
        occluder_kinds: which occluders to use (``hand``, ``pole``, ``board``, ``balloon``).
        occluder_size: occluder size relative to the target; above ~1.3 hands, boards and
            balloons can hide the target completely, poles never do.
        distractors: number of balloons of other colours wandering in the scene.
        distractor_colours: their colours, used in turn.
        crossings: passes of a balloon of the target's colour across the target's path,
            per 100 frames.
        green_cast: the sensor's infrared weakness — neutral surfaces turn green; 0 = none,
            0.05 = typical, 0.15 = strong.
        exposure_drift: amplitude of the slow global brightness change (0.1 = ±10 %).
        noise: sensor noise standard deviation in 8-bit counts.
    """

    name: str = "custom"
    seed: int = 0
    size: str = "QVGA"
    fps: float = 25.0
    background: str = "arena"
    clutter: float = 1.0
    target_colour: str = "green"
    target_size: float = 0.12
    motion: float = 0.8
    fast_moves: float = 0.0
    exits: float = 0.0
    spin: float = 0.12
    occluders: float = 0.0
    occluder_kinds: tuple[str, ...] = OCCLUDER_KINDS
    occluder_size: float = 1.0
    distractors: int = 0
    distractor_colours: tuple[str, ...] = ("purple", "red")
    crossings: float = 0.0
    green_cast: float = 0.05
    exposure_drift: float = 0.05
    noise: float = 1.5
    description: str = field(default="", compare=False)

    def __post_init__(self) -> None:
        if self.size.upper() != self.size and self.size.upper() in SIZES:
            object.__setattr__(self, "size", self.size.upper())
        _choice("size", self.size, tuple(SIZES))
        _choice("background", self.background, BACKGROUNDS)
        _choice("target colour", self.target_colour, BALLOON_COLOURS)
        for kind in self.occluder_kinds:
            _choice("occluder kind", kind, OCCLUDER_KINDS)
        for colour in self.distractor_colours:
            _choice("distractor colour", colour, BALLOON_COLOURS)
        if self.distractors and not self.distractor_colours:
            raise SceneError("distractors need at least one distractor colour")
        if self.occluders and not self.occluder_kinds:
            raise SceneError("occluders need at least one occluder kind")
        if not isinstance(self.seed, int) or self.seed < 0:
            raise SceneError(f"seed must be an integer >= 0, got {self.seed!r}")
        if not isinstance(self.distractors, int) or not 0 <= self.distractors <= 12:
            raise SceneError(f"distractors must be an integer 0..12, got {self.distractors!r}")
        _range("fps", self.fps, 1.0, 240.0)
        _range("clutter", self.clutter, 0.0, 2.0)
        _range("target size", self.target_size, 0.03, 0.4)
        _range("motion", self.motion, 0.0, 2.0)
        _range("fast moves", self.fast_moves, 0.0, 10.0)
        _range("exits", self.exits, 0.0, 1.0)
        _range("spin", self.spin, 0.0, 5.0)
        _range("occluders", self.occluders, 0.0, 10.0)
        _range("occluder size", self.occluder_size, 0.1, 4.0)
        _range("crossings", self.crossings, 0.0, 10.0)
        _range("green cast", self.green_cast, 0.0, 0.5)
        _range("exposure drift", self.exposure_drift, 0.0, 0.5)
        _range("noise", self.noise, 0.0, 30.0)

    @property
    def resolution_wh(self) -> tuple[int, int]:
        """(width, height) of the frames in pixels."""
        return SIZES[self.size]

    def replace(self, **changes: Any) -> Scene:
        """A copy with `changes` applied and validated; ``None`` values are ignored, so CLI
        options can be passed through as they are. The name is kept unless changed."""
        changes = {k: v for k, v in changes.items() if v is not None}
        unknown = sorted(set(changes) - {f.name for f in dataclasses.fields(self)})
        if unknown:
            raise SceneError(f"unknown scene parameter {unknown[0]!r}")
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict[str, Any]:
        """The parameters as plain JSON-able values."""
        data = dataclasses.asdict(self)
        data["occluder_kinds"] = list(self.occluder_kinds)
        data["distractor_colours"] = list(self.distractor_colours)
        return data


def _choice(what: str, value: str, choices: tuple[str, ...]) -> None:
    if value not in choices:
        raise SceneError(f"unknown {what} {value!r}", f"valid: {', '.join(choices)}")


def _range(what: str, value: float, lo: float, hi: float) -> None:
    if not isinstance(value, (int, float)) or not lo <= value <= hi:
        raise SceneError(f"{what} must be in {lo:g}..{hi:g}, got {value!r}")


_SUITE = (
    Scene(name="clean", seed=101, background="plain", clutter=0.3, motion=0.6, spin=0.1,
          green_cast=0.04, exposure_drift=0.02, noise=1.0,
          description="target alone on a plain grey wall and floor, gentle motion"),
    Scene(name="occlusion", seed=202, background="arena", clutter=0.6, motion=0.5,
          occluders=1.6, occluder_size=1.7, distractors=1, distractor_colours=("purple",),
          description="hands, poles, boards and a near balloon pass in front of the target, "
                      "often hiding it completely"),
    Scene(name="crossing", seed=303, background="arena", clutter=0.8, motion=0.7,
          distractors=3, crossings=1.2,
          description="a second green balloon crosses the target's path; purple and red "
                      "distractors"),
    Scene(name="white-wall", seed=404, background="white-wall", clutter=0.4, motion=0.8,
          green_cast=0.12, exposure_drift=0.15, noise=2.0, distractors=1,
          distractor_colours=("purple",),
          description="white curtain behind the target, strong green cast, exposure drift"),
    Scene(name="fast", seed=505, background="arena", clutter=1.0, motion=0.6, fast_moves=2.0,
          exits=0.3, spin=0.3, distractors=1,
          description="fast dashes across the frame, sometimes out of it and back"),
    Scene(name="arena", seed=606, background="arena", clutter=1.6, motion=0.9, fast_moves=0.8,
          exits=0.2, occluders=1.2, occluder_size=1.4, distractors=5,
          distractor_colours=("purple", "red", "purple", "blue"), crossings=0.6,
          green_cast=0.07, exposure_drift=0.1, noise=2.5,
          description="everything at once: busy arena, distractors, occluders, a crossing, "
                      "dashes, drift and noise"),
)

SCENES: Mapping[str, Scene] = MappingProxyType({s.name: s for s in _SUITE})
"""The fixed suite of named scenes, in a stable order; tests and the quality baseline use it."""


def scene_names() -> tuple[str, ...]:
    """Names of the suite's scenes, in suite order."""
    return tuple(SCENES)


def get_scene(name: str, **overrides: Any) -> Scene:
    """The named scene, with `overrides` applied (``None`` values are ignored).

    Raises:
        SceneError: the name is not in the suite (the message lists the valid names), or an
            override is invalid.
    """
    try:
        base = SCENES[name]
    except KeyError:
        raise SceneError(f"unknown scene {name!r}",
                         f"valid scenes: {', '.join(SCENES)}") from None
    return base.replace(**overrides)
