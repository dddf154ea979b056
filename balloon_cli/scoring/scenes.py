"""Leave one scene out: how a way of making a profile does on a scene it has not seen.

A *recipe* makes a profile from labelled frames (say: fit the colour model and its
background from the cells of the boxes, keep the detector settings). For every scene, the
recipe is given the frames of the other scenes and its profile is scored, with the still
rule of :mod:`balloon_cli.scoring.stills`, on the scene left out. That is what calibrating
at some venues and flying at another gives; scoring frames seconds away from the ones a
profile was made from is not (see :mod:`balloon_cli.scoring.tune`). A profile that is not
remade per scene (the seed's, fitted from a sample file) is scored the same way with
:func:`fixed`, so the two can be compared scene by scene.

Scenes come from :func:`balloon_cli.truth.boxes.scenes`.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from balloon_cli import profile as profiles
from balloon_cli.scoring.stills import DEFAULT_REPEATS, StillScore, score_stills
from balloon_cli.truth.boxes import DEFAULT_LABEL, DEFAULT_SCENE_GAP, LabelledFrame

#: A recipe: the frames of the scenes it may use -> a profile.
Recipe = Callable[[Sequence[LabelledFrame]], profiles.Profile]


@dataclass(frozen=True)
class SceneScore:
    """One scene left out.

    Attributes:
        scene: its name.
        targets: its frames with a box of the target label.
        held: the recipe's profile (made without this scene) on this scene.
        tuning: the same profile on the scenes it was made from (in-sample), or None.
    """

    scene: str
    targets: int
    held: StillScore
    tuning: StillScore | None = None

    def to_dict(self) -> dict[str, Any]:
        return {"scene": self.scene, "targets": self.targets, "held": self.held.to_dict(),
                "tuning": None if self.tuning is None else self.tuning.to_dict()}


@dataclass(frozen=True)
class SceneReport:
    """Leave-one-scene-out scores of one recipe, per scene and pooled."""

    name: str
    label: str
    scenes: tuple[SceneScore, ...]

    @property
    def frames(self) -> int:
        return sum(s.held.frames for s in self.scenes)

    @property
    def targets(self) -> int:
        return sum(s.targets for s in self.scenes)

    @property
    def hits(self) -> int:
        return sum(s.held.hits for s in self.scenes)

    @property
    def false_locks(self) -> int:
        return sum(s.held.false_locks for s in self.scenes)

    @property
    def misses(self) -> int:
        return sum(s.held.misses for s in self.scenes)

    @property
    def hit_rate(self) -> float:
        """Hits over the frames with a target, all scenes together."""
        return self.hits / self.targets if self.targets else 0.0

    def scene(self, name: str) -> SceneScore:
        return next(s for s in self.scenes if s.scene == name)

    def to_dict(self) -> dict[str, Any]:
        return {"name": self.name, "label": self.label,
                "scenes": [s.to_dict() for s in self.scenes],
                "pooled": {"frames": self.frames, "targets": self.targets, "hits": self.hits,
                           "false_locks": self.false_locks, "misses": self.misses,
                           "hit_rate": self.hit_rate}}


def group(frames: Sequence[LabelledFrame], scene_of: Mapping[str, str]
          ) -> dict[str, list[LabelledFrame]]:
    """`frames` by scene (``scene_of``: frame key -> scene), scenes in order of first frame."""
    out: dict[str, list[LabelledFrame]] = {}
    for fr in frames:
        out.setdefault(scene_of[fr.name], []).append(fr)
    return out


def _targets(frames: Sequence[LabelledFrame], label: str) -> int:
    return sum(any(b.label == label for b in fr.boxes) for fr in frames)


def leave_one_scene_out(by_scene: Mapping[str, Sequence[LabelledFrame]], recipe: Recipe, *,
                        name: str = "recipe", label: str = DEFAULT_LABEL,
                        repeats: int = DEFAULT_REPEATS, tuning: bool = False) -> SceneReport:
    """Score `recipe` leaving each scene out in turn.

    Args:
        by_scene: scene -> its labelled frames (:func:`group`); at least two scenes.
        recipe: makes the profile from the other scenes' frames.
        tuning: also score each profile on the frames it was made from.

    Raises:
        ValueError: fewer than two scenes.
    """
    if len(by_scene) < 2:
        raise ValueError(f"leaving one scene out needs at least two scenes, got {len(by_scene)}")
    rows = []
    for scene, held in by_scene.items():
        others = [fr for s, frames in by_scene.items() if s != scene for fr in frames]
        prof = recipe(others)
        rows.append(SceneScore(
            scene, _targets(held, label),
            score_stills(held, prof, label=label, repeats=repeats),
            score_stills(others, prof, label=label, repeats=repeats) if tuning else None))
    return SceneReport(name, label, tuple(rows))


def fixed(by_scene: Mapping[str, Sequence[LabelledFrame]], profile: profiles.Profile, *,
          name: str | None = None, label: str = DEFAULT_LABEL,
          repeats: int = DEFAULT_REPEATS) -> SceneReport:
    """`profile` itself on every scene (a profile made without any of these frames)."""
    return SceneReport(name or profile.name, label, tuple(
        SceneScore(scene, _targets(frames, label),
                   score_stills(frames, profile, label=label, repeats=repeats))
        for scene, frames in by_scene.items()))


def score_boxes(source: str | os.PathLike[str], boxes: str | os.PathLike[str],
                profile: profiles.Profile | str | os.PathLike[str], *,
                label: str = DEFAULT_LABEL, scene_gap: int = DEFAULT_SCENE_GAP,
                repeats: int = DEFAULT_REPEATS) -> SceneReport:
    """``balloon eval FRAMES --truth boxes.csv``: `profile` on every labelled still of
    `source`, with the still rule, per scene (:func:`balloon_cli.truth.boxes.scenes`).

    Raises:
        TruthError, VideoError, ProfileError.
    """
    from balloon_cli.truth.boxes import load_boxes, load_frames, scenes

    prof = profile if isinstance(profile, profiles.Profile) else profiles.load_named(profile)
    table = load_boxes(boxes)
    frames = load_frames(source, table)
    scene_of = {k: s for s, keys in scenes(table, scene_gap).items() for k in keys}
    return fixed(group(frames, scene_of), prof, label=label, repeats=repeats)


def check_fit(profile: profiles.Profile, source: str | os.PathLike[str],
              boxes: str | os.PathLike[str],
              refit: Callable[[Sequence[LabelledFrame]], profiles.Colour], *,
              label: str = DEFAULT_LABEL, target: str | None = None,
              scene_gap: int = DEFAULT_SCENE_GAP, repeats: int = DEFAULT_REPEATS
              ) -> SceneReport:
    """``balloon fit --check-scenes``: how the fit that made `profile` does on each scene of
    the labelled frames when that scene is left out of it. For every scene, `refit` fits the
    colour from the other scenes' frames; `profile` with that colour as `target` (None: the
    active one) is scored on the scene left out. Nothing else of `profile` changes.

    Raises:
        TruthError, VideoError, FitError; ValueError: fewer than two scenes.
    """
    from balloon_cli.truth.boxes import load_boxes, load_frames, scenes

    table = load_boxes(boxes)
    frames = load_frames(source, table)
    scene_of = {k: s for s, keys in scenes(table, scene_gap).items() for k in keys}
    name = target if target is not None else profile.active_name

    def recipe(others: Sequence[LabelledFrame]) -> profiles.Profile:
        return profile.with_colour(refit(others), name).with_active(name)

    return leave_one_scene_out(group(frames, scene_of), recipe, name=profile.name,
                               label=label, repeats=repeats)


def fitted_on(colour: profiles.Colour, boxes_sha256: str) -> bool:
    """True when `colour` was fitted from the boxes file with this sha256 (``balloon fit
    --frames --boxes`` records it among the model's and the background's sources): scores on
    those frames are then in-sample, not a test of how the profile does elsewhere."""
    sources = colour.sources + (colour.background.sources if colour.background else ())
    return any(src.sha256 == boxes_sha256 for src in sources)


#: :func:`weak_scenes`: a scene left out whose hit rate is below this is reported.
WEAK_HIT_RATE = 0.8


def weak_scenes(report: SceneReport) -> list[str]:
    """What a leave-one-scene-out report says about where a calibration will not hold:
    one line per scene left out with false locks, or a hit rate under
    :data:`WEAK_HIT_RATE`, with what helps."""
    out = []
    for s in report.scenes:
        held = s.held
        if held.false_locks:
            out.append(f"scene {s.scene}: {held.false_locks} false lock"
                       f"{'s' if held.false_locks != 1 else ''} in its {held.frames} frames "
                       f"when the fit is made without it: the other scenes do not show what "
                       f"to reject there; label more frames like it")
        if s.targets and held.hits < WEAK_HIT_RATE * s.targets:
            out.append(f"scene {s.scene}: the {report.label} balloon found in {held.hits} of "
                       f"the {s.targets} frames that have one, when the fit is made without "
                       f"it: the other scenes do not show how it looks there; label more "
                       f"frames like it")
    return out


__all__ = ["Recipe", "SceneReport", "SceneScore", "WEAK_HIT_RATE", "check_fit", "fitted_on",
           "fixed", "group", "leave_one_scene_out", "score_boxes", "weak_scenes"]
