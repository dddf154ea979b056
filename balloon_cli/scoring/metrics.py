"""Scoring a single-target track against ground truth (pure numpy, no I/O).

Inputs are aligned per-frame arrays: the detector's chosen blob box, detected and tracking
flags and the track point (:class:`Predictions`), and the truth box and visibility
(:class:`GroundTruth`). Points are in pixel-index coordinates (pixel centres at integers, as
``find_blobs`` and the Kalman track report them); a box ``(x, y, w, h)`` covers pixels
``x .. x + w - 1``, so its centre is ``(x + (w - 1) / 2, y + (h - 1) / 2)``.

The rules (V = frames where the target is visible; "tracking" = the tracker holds a lock):

* **on target**: tracking, visible, and the track point lies inside the truth box grown by
  ``margin_px`` on every side (default 10 px).
* **centre error** (px): distance from the track point to the truth box centre; NaN when not
  tracking or not visible. ``centre_error_mean_px`` / ``_median_px`` summarise the defined ones.
* **precision20** (OTB): share of V with centre error <= 20 px; a frame without a lock is a
  miss. ``precision_curve`` is the same for thresholds 0, 1, …, 50 px.
* **success / auc** (OTB): IoU of the chosen blob's box with the truth box over V (no blob:
  IoU 0); ``success_curve[k]`` = share of V with IoU > t_k for t = 0, 0.05, …, 1 (21 steps);
  ``auc`` is its mean; ``success50`` the share with IoU > 0.5.
* **recall**: on-target frames / |V|.
* **false lock**: a tracking frame that is not on target (the target is hidden, or the track
  point is outside the grown box). ``false_lock_rate`` = false-lock frames / scored frames.
* **target switches**: within one unbroken lock, a visible frame that is off target when the
  last visible frame of that lock was on target (hidden frames in between neither count nor
  break the lock; losing the lock resets it).
* **re-acquisition**: for every run of hidden frames that follows a visible frame (an
  occlusion or exit), the frames from the first visible frame after the run to the first
  on-target frame (0 = on target at once), counted in frame numbers; None when the target
  is not on target again before the next hidden frame or the end ("failure").
* **MOT counts** (one object, hypotheses = lock segments, a new id each time a lock starts;
  an on-target frame is a match): objects = |V|, misses = visible and not on target,
  false positives = false-lock frames, id switches = matches whose lock segment differs
  from the previous match's, fragmentations = match → miss transitions between the first
  and last match (over visible frames), MOTA = 1 - (misses + fp + switches) / objects. These
  agree with ``motmetrics`` given the same on-target matrix.

Undefined scores (no visible frame, no defined error) are None.

Example:
    >>> s = score(predictions, truth)             # doctest: +SKIP
    >>> s.precision20, s.auc, s.target_switches    # doctest: +SKIP
    (0.93, 0.61, 0)
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from balloon_cli.scoring.metric_names import FAIL_UNDER_METRICS, METRICS, Metric  # noqa: F401 (re-exported)

PRECISION_PX = 20.0
#: Centre-error thresholds of the precision curve, pixels.
PRECISION_THRESHOLDS_PX = np.arange(0.0, 51.0)
#: IoU thresholds of the success curve.
SUCCESS_THRESHOLDS = np.linspace(0.0, 1.0, 21)
DEFAULT_MARGIN_PX = 10.0


def _arr(name: str, a: Any, dtype: Any, shape_tail: tuple[int, ...]) -> NDArray:
    out = np.asarray(a, dtype=dtype)
    if out.ndim != 1 + len(shape_tail) or out.shape[1:] != shape_tail:
        want = ", ".join(["n", *map(str, shape_tail)])
        raise ValueError(f"{name} must have shape ({want}), got {out.shape}")
    return out


@dataclass(frozen=True, eq=False)
class Predictions:
    """What the detector reported per frame.

    Attributes:
        frame: (n,) int64 frame numbers, increasing.
        blob_xywh_px: (n, 4) float64 chosen blob's box (pixels); NaN rows without a blob.
        detected: (n,) bool: a blob was chosen.
        tracking: (n,) bool: the tracker holds a lock.
        track_xy_px: (n, 2) float64 track point (pixels); NaN rows when not tracking.
    """

    frame: NDArray[np.int64]
    blob_xywh_px: NDArray[np.float64]
    detected: NDArray[np.bool_]
    tracking: NDArray[np.bool_]
    track_xy_px: NDArray[np.float64]

    def __post_init__(self) -> None:
        f = _arr("frame", self.frame, np.int64, ())
        n = f.shape[0]
        fields = {"frame": f,
                  "blob_xywh_px": _arr("blob_xywh_px", self.blob_xywh_px, np.float64, (4,)),
                  "detected": _arr("detected", self.detected, bool, ()),
                  "tracking": _arr("tracking", self.tracking, bool, ()),
                  "track_xy_px": _arr("track_xy_px", self.track_xy_px, np.float64, (2,))}
        for key, value in fields.items():
            if value.shape[0] != n:
                raise ValueError(f"{key} has {value.shape[0]} rows, frame has {n}")
            object.__setattr__(self, key, value)
        if n > 1 and np.any(np.diff(f) <= 0):
            raise ValueError("frame numbers must increase")
        if np.any(self.tracking & ~np.isfinite(self.track_xy_px).all(axis=1)):
            raise ValueError("track_xy_px must be finite where tracking")


@dataclass(frozen=True, eq=False)
class GroundTruth:
    """The target per frame, aligned with :class:`Predictions`.

    Attributes:
        box_xywh_px: (n, 4) float64 truth box; ignored (may be NaN) where not visible.
        visible: (n,) bool.
    """

    box_xywh_px: NDArray[np.float64]
    visible: NDArray[np.bool_]

    def __post_init__(self) -> None:
        box = _arr("box_xywh_px", self.box_xywh_px, np.float64, (4,))
        vis = _arr("visible", self.visible, bool, ())
        if box.shape[0] != vis.shape[0]:
            raise ValueError(f"box_xywh_px has {box.shape[0]} rows, visible has {vis.shape[0]}")
        if np.any(vis & ~(np.isfinite(box).all(axis=1) & (box[:, 2] > 0) & (box[:, 3] > 0))):
            raise ValueError("a visible frame needs a finite box with w > 0 and h > 0")
        object.__setattr__(self, "box_xywh_px", box)
        object.__setattr__(self, "visible", vis)


@dataclass(frozen=True, eq=False)
class FrameScores:
    """Per-frame values (all (n,) unless noted), for plots and the CSV.

    Attributes:
        frame, visible, tracking: as given.
        truth_centre_xy_px: (n, 2) truth box centre; NaN where not visible.
        track_xy_px: (n, 2) track point; NaN where not tracking.
        centre_error_px: NaN when not tracking or not visible.
        iou: chosen blob box vs truth box; 0 with no blob; NaN where not visible.
        on_target, false_lock: see the module rules.
    """

    frame: NDArray[np.int64]
    visible: NDArray[np.bool_]
    tracking: NDArray[np.bool_]
    truth_centre_xy_px: NDArray[np.float64]
    track_xy_px: NDArray[np.float64]
    centre_error_px: NDArray[np.float64]
    iou: NDArray[np.float64]
    on_target: NDArray[np.bool_]
    false_lock: NDArray[np.bool_]


@dataclass(frozen=True)
class MotCounts:
    """CLEAR-MOT counts of the single target (see the module rules)."""

    objects: int
    matches: int
    misses: int
    false_positives: int
    id_switches: int
    fragmentations: int
    mota: float | None


@dataclass(frozen=True, eq=False)
class Scores:
    """Every score of one run (module docstring has the rules).

    Attributes:
        frames, visible_frames, tracking_frames, on_target_frames, false_lock_frames:
            frame counts; ``hidden_lock_frames`` counts false locks while the target is hidden.
        precision20, auc, success50, recall, false_lock_rate: shares 0..1 (None if undefined).
        centre_error_mean_px, centre_error_median_px: pixels, None if no error is defined.
        target_switches: count.
        reacquire_frames: one entry per occlusion: frames to re-acquire, or None (failure).
        reacquire_mean_frames: mean of the re-acquired ones (None if none).
        reacquire_failures: occlusions never re-acquired.
        mot: :class:`MotCounts`.
        margin_px: the on-target margin used.
        precision_thresholds_px, precision_curve: (51,) thresholds and shares.
        success_thresholds, success_curve: (21,) IoU thresholds and shares.
        per_frame: :class:`FrameScores`.
    """

    frames: int
    visible_frames: int
    tracking_frames: int
    on_target_frames: int
    false_lock_frames: int
    hidden_lock_frames: int
    precision20: float | None
    auc: float | None
    success50: float | None
    recall: float | None
    false_lock_rate: float | None
    centre_error_mean_px: float | None
    centre_error_median_px: float | None
    target_switches: int
    reacquire_frames: tuple[int | None, ...]
    reacquire_mean_frames: float | None
    reacquire_failures: int
    mot: MotCounts
    margin_px: float
    precision_thresholds_px: NDArray[np.float64]
    precision_curve: NDArray[np.float64]
    success_thresholds: NDArray[np.float64]
    success_curve: NDArray[np.float64]
    per_frame: FrameScores

    @property
    def mota(self) -> float | None:
        return self.mot.mota

    def value(self, name: str) -> float | None:
        """The score called `name` (one of :data:`METRICS`)."""
        if name not in METRICS:
            raise KeyError(name)
        v = getattr(self, name)
        return None if v is None else float(v)

    def summary(self) -> dict[str, float | None]:
        """The :data:`METRICS` values by name."""
        return {name: self.value(name) for name in METRICS}

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready scores (curves included, per-frame values not)."""
        d: dict[str, Any] = {
            "frames": self.frames, "visible_frames": self.visible_frames,
            "tracking_frames": self.tracking_frames, "on_target_frames": self.on_target_frames,
            "false_lock_frames": self.false_lock_frames,
            "hidden_lock_frames": self.hidden_lock_frames,
        }
        d.update(self.summary())
        d.update({
            "centre_error_median_px": self.centre_error_median_px,
            "reacquire_frames": list(self.reacquire_frames),
            "mot": {"objects": self.mot.objects, "matches": self.mot.matches,
                    "misses": self.mot.misses, "false_positives": self.mot.false_positives,
                    "id_switches": self.mot.id_switches,
                    "fragmentations": self.mot.fragmentations, "mota": self.mot.mota},
            "margin_px": self.margin_px,
            "precision_curve": {"thresholds_px": self.precision_thresholds_px.tolist(),
                                "share": _finite(self.precision_curve)},
            "success_curve": {"thresholds": self.success_thresholds.tolist(),
                              "share": _finite(self.success_curve)},
        })
        return d


def _finite(a: NDArray[np.float64]) -> list[float | None]:
    return [float(v) if math.isfinite(v) else None for v in a.tolist()]


def box_centre_xy(box_xywh_px: NDArray[np.floating]) -> NDArray[np.float64]:
    """(n, 2) centres ``(x + (w - 1) / 2, y + (h - 1) / 2)`` of (n, 4) boxes."""
    b = np.asarray(box_xywh_px, dtype=np.float64)
    return np.stack([b[:, 0] + (b[:, 2] - 1) / 2, b[:, 1] + (b[:, 3] - 1) / 2], axis=1)


def iou_xywh(a: NDArray[np.floating], b: NDArray[np.floating]) -> NDArray[np.float64]:
    """(n,) intersection over union of row-aligned (n, 4) boxes; 0 where either is NaN."""
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    iw = np.minimum(a[:, 0] + a[:, 2], b[:, 0] + b[:, 2]) - np.maximum(a[:, 0], b[:, 0])
    ih = np.minimum(a[:, 1] + a[:, 3], b[:, 1] + b[:, 3]) - np.maximum(a[:, 1], b[:, 1])
    inter = np.clip(iw, 0, None) * np.clip(ih, 0, None)
    union = a[:, 2] * a[:, 3] + b[:, 2] * b[:, 3] - inter
    with np.errstate(invalid="ignore", divide="ignore"):
        out = np.where(union > 0, inter / union, 0.0)
    return np.nan_to_num(out, nan=0.0)


def _share(mask: NDArray[np.bool_], n: int) -> float | None:
    return float(np.count_nonzero(mask)) / n if n else None


def score(pred: Predictions, truth: GroundTruth, *,
          margin_px: float = DEFAULT_MARGIN_PX) -> Scores:
    """Score one run.

    Args:
        pred: per-frame predictions.
        truth: the aligned truth.
        margin_px: how far outside the truth box (pixels, every side) the track point may be
            and still be on target.

    Returns:
        The :class:`Scores`.
    """
    n = pred.frame.shape[0]
    if truth.visible.shape[0] != n:
        raise ValueError(f"truth has {truth.visible.shape[0]} frames, predictions have {n}")
    if not (math.isfinite(margin_px) and margin_px >= 0):
        raise ValueError(f"margin_px must be >= 0, got {margin_px!r}")
    vis = truth.visible
    trk = pred.tracking
    box = np.where(vis[:, None], truth.box_xywh_px, np.nan)
    centre = box_centre_xy(box)
    track = np.where(trk[:, None], pred.track_xy_px, np.nan)
    both = vis & trk
    err = np.full(n, np.nan)
    err[both] = np.hypot(*(track[both] - centre[both]).T)
    iou = np.full(n, np.nan)
    blob = np.where(pred.detected[:, None], pred.blob_xywh_px, np.nan)
    iou[vis] = iou_xywh(blob[vis], box[vis])

    on = np.zeros(n, dtype=bool)
    with np.errstate(invalid="ignore"):
        tx, ty = track[:, 0], track[:, 1]
        inside = ((tx >= box[:, 0] - margin_px) & (tx <= box[:, 0] + box[:, 2] - 1 + margin_px)
                  & (ty >= box[:, 1] - margin_px)
                  & (ty <= box[:, 1] + box[:, 3] - 1 + margin_px))
    on[both] = inside[both]
    false_lock = trk & ~on

    nv = int(np.count_nonzero(vis))
    err_v = np.where(both, err, np.inf)[vis]
    prec_curve = np.array([np.count_nonzero(err_v <= t) for t in PRECISION_THRESHOLDS_PX],
                          dtype=np.float64) / (nv or 1)
    iou_v = iou[vis]
    succ_curve = np.array([np.count_nonzero(iou_v > t) for t in SUCCESS_THRESHOLDS],
                          dtype=np.float64) / (nv or 1)
    defined = err[both]

    reacq = _reacquire(pred.frame, vis, on)
    got = [r for r in reacq if r is not None]
    return Scores(
        frames=n, visible_frames=nv, tracking_frames=int(np.count_nonzero(trk)),
        on_target_frames=int(np.count_nonzero(on)),
        false_lock_frames=int(np.count_nonzero(false_lock)),
        hidden_lock_frames=int(np.count_nonzero(trk & ~vis)),
        precision20=_share(err_v <= PRECISION_PX, nv),
        auc=float(succ_curve.mean()) if nv else None,
        success50=_share(iou_v > 0.5, nv),
        recall=_share(on, nv),
        false_lock_rate=_share(false_lock, n),
        centre_error_mean_px=float(defined.mean()) if defined.size else None,
        centre_error_median_px=float(np.median(defined)) if defined.size else None,
        target_switches=_switches(trk, vis, on),
        reacquire_frames=tuple(reacq),
        reacquire_mean_frames=float(np.mean(got)) if got else None,
        reacquire_failures=sum(r is None for r in reacq),
        mot=_mot(trk, vis, on),
        margin_px=float(margin_px),
        precision_thresholds_px=PRECISION_THRESHOLDS_PX.copy(),
        precision_curve=prec_curve if nv else np.full(prec_curve.shape, np.nan),
        success_thresholds=SUCCESS_THRESHOLDS.copy(),
        success_curve=succ_curve if nv else np.full(succ_curve.shape, np.nan),
        per_frame=FrameScores(pred.frame, vis, trk, centre, track, err, iou, on, false_lock),
    )


def _switches(trk: NDArray[np.bool_], vis: NDArray[np.bool_], on: NDArray[np.bool_]) -> int:
    switches = 0
    state: bool | None = None  # on target at the last visible frame of this lock
    for t, v, o in zip(trk.tolist(), vis.tolist(), on.tolist()):
        if not t:
            state = None
            continue
        if not v:
            continue
        if state is True and not o:
            switches += 1
        state = o
    return switches


def _reacquire(frame: NDArray[np.int64], vis: NDArray[np.bool_],
               on: NDArray[np.bool_]) -> list[int | None]:
    out: list[int | None] = []
    seen_visible = False
    i, n = 0, vis.shape[0]
    while i < n:
        if vis[i]:
            seen_visible = True
            i += 1
            continue
        j = i
        while j < n and not vis[j]:
            j += 1  # j: first visible frame after the hidden run (or n)
        if seen_visible and j < n:
            k = j
            while k < n and vis[k] and not on[k]:
                k += 1
            out.append(int(frame[k] - frame[j]) if k < n and vis[k] and on[k] else None)
        i = j
    return out


def _mot(trk: NDArray[np.bool_], vis: NDArray[np.bool_], on: NDArray[np.bool_]) -> MotCounts:
    segment = np.cumsum(trk & ~np.concatenate([[False], trk[:-1]]))  # lock id per frame
    matches = switches = 0
    last: int | None = None
    for s in segment[on].tolist():
        if last is not None and s != last:
            switches += 1
        else:
            matches += 1
        last = s
    objects = int(np.count_nonzero(vis))
    misses = int(np.count_nonzero(vis & ~on))
    fp = int(np.count_nonzero(trk & ~on))
    hit = on[vis]
    frag = 0
    if hit.any():
        idx = np.flatnonzero(hit)
        span = hit[idx[0]:idx[-1] + 1]
        frag = int(np.count_nonzero(span[:-1] & ~span[1:]))
    mota = 1.0 - (misses + fp + switches) / objects if objects else None
    return MotCounts(objects, matches, misses, fp, switches, frag, mota)


@dataclass(frozen=True)
class Shortfall:
    """A score below its ``--fail-under`` limit (None: the score is undefined)."""

    metric: str
    value: float | None
    limit: float

    def __str__(self) -> str:
        shown = "undefined" if self.value is None else f"{self.value:.4g}"
        return f"{self.metric} = {shown} is below {self.limit:g}"


def check_fail_under(scores: Scores, limits: Mapping[str, float]) -> list[Shortfall]:
    """The scores below their limits, in the order given.

    Raises:
        KeyError: a name not in :data:`FAIL_UNDER_METRICS`.
    """
    out = []
    for name, limit in limits.items():
        if name not in FAIL_UNDER_METRICS:
            raise KeyError(name)
        v = scores.value(name)
        if v is None or v < limit:
            out.append(Shortfall(name, v, float(limit)))
    return out
