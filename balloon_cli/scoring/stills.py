"""Still-frame scoring: how a profile does on labelled stills, one frame at a time.

Real Nicla frames are stills about 2 s apart, so each frame is scored on its own (the boxes
come from :mod:`balloon_cli.truth.boxes`). **The rule:** the detector is reset, fed the same
frame ``repeats`` times (default 3, so the confidence grid builds up as over a still scene),
and the blob it chooses on the last step is taken. The frame is a *hit* when that blob's
centre lies inside a box of the target label, a *false lock* when a blob is chosen and its
centre lies inside none, and a *miss* when no blob is chosen. A frame labelled ``none`` can
only be a false lock or a correct rejection. ``success AUC`` is the mean over the frames of
the IoU of the chosen blob's box with the best-overlapping target box (0 for a miss or false
lock), which equals the area under the success curve over IoU thresholds in [0, 1].
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from balloon_cli import profile as profiles
from balloon_cli.truth.boxes import DEFAULT_LABEL, Box, LabelledFrame

if TYPE_CHECKING:
    from balloon_cli.pipeline import Detector

# The detector (OpenCV, imlib) is imported where it is used, so that importing this module
# stays cheap.

DEFAULT_REPEATS = 3
#: Outcomes of one still frame.
HIT, FALSE_LOCK, MISS, REJECT = "hit", "false_lock", "miss", "reject"


@dataclass(frozen=True)
class StillOutcome:
    """One frame's result: outcome, the chosen blob centre (source px) and IoU."""

    name: str
    outcome: str
    centre_xy: tuple[float, float] | None
    iou: float


@dataclass(frozen=True)
class StillScore:
    """Still-frame scores of one profile on some frames."""

    frames: int
    hits: int
    false_locks: int
    misses: int
    auc: float
    outcomes: tuple[StillOutcome, ...] = ()

    def objective(self, name: str = "hits-2fl") -> float:
        """``hits-2fl`` (hits − 2 × false locks, the default) or ``auc``."""
        if name == "auc":
            return self.auc
        return float(self.hits - 2 * self.false_locks)

    def to_dict(self) -> dict[str, Any]:
        return {"frames": self.frames, "hits": self.hits, "false_locks": self.false_locks,
                "misses": self.misses, "auc": self.auc}


def _iou(b: Box, x: float, y: float, w: float, h: float) -> float:
    inter = b.overlap(x, y, w, h)
    union = b.w * b.h + w * h - inter
    return inter / union if union > 0 else 0.0


def score_still(detector: Detector, fr: LabelledFrame, *, label: str = DEFAULT_LABEL,
                repeats: int = DEFAULT_REPEATS) -> StillOutcome:
    """Score one still with the module's rule (the detector is reset first)."""
    detector.reset()
    result = None
    for i in range(max(1, repeats)):
        result = detector.step(fr.frame, i)
    assert result is not None
    targets = [b for b in fr.boxes if b.label == label]
    if result.blob is None:
        return StillOutcome(fr.name, MISS if targets else REJECT, None, 0.0)
    width, height = detector.resolution_wh
    sx, sy = fr.size_wh[0] / width, fr.size_wh[1] / height
    b = result.blob
    cx, cy = (b.cx + 0.5) * sx - 0.5, (b.cy + 0.5) * sy - 0.5
    bx, by, bw, bh = b.x * sx, b.y * sy, b.w * sx, b.h * sy
    inside = [t for t in targets if t.contains(cx, cy)]
    iou = max((_iou(t, bx, by, bw, bh) for t in inside), default=0.0)
    return StillOutcome(fr.name, HIT if inside else FALSE_LOCK, (cx, cy), iou)


def score_stills(frames: Sequence[LabelledFrame], profile: profiles.Profile, *,
                 label: str = DEFAULT_LABEL, repeats: int = DEFAULT_REPEATS,
                 board: str | None = None) -> StillScore:
    """Score `profile` on every frame of `frames` (see the module docstring for the rule)."""
    from balloon_cli.pipeline import Detector

    det = Detector(profile, board=board)
    outs = tuple(score_still(det, fr, label=label, repeats=repeats) for fr in frames)
    n = len(outs)
    return StillScore(
        frames=n, hits=sum(o.outcome == HIT for o in outs),
        false_locks=sum(o.outcome == FALSE_LOCK for o in outs),
        misses=sum(o.outcome == MISS for o in outs),
        auc=float(sum(o.iou for o in outs) / n) if n else 0.0, outcomes=outs)
