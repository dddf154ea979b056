"""The names of the scores (what `--fail-under` and the baseline accept), without numpy:
the command line's help lists them before anything heavy is imported."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass


@dataclass(frozen=True)
class Metric:
    """A named score: which way is better and what kind of number it is.

    `kind` is ``rate`` (0..1), ``px``, ``frames`` or ``count``.
    """

    name: str
    higher_is_better: bool
    kind: str
    description: str


METRICS: Mapping[str, Metric] = {m.name: m for m in (
    Metric("precision20", True, "rate", "share of visible frames with centre error <= 20 px"),
    Metric("auc", True, "rate", "success AUC: mean share of visible frames with IoU > t"),
    Metric("success50", True, "rate", "share of visible frames with IoU > 0.5"),
    Metric("recall", True, "rate", "share of visible frames tracked on target"),
    Metric("mota", True, "rate", "MOTA = 1 - (misses + false positives + id switches) / "
                                 "visible frames"),
    Metric("false_lock_rate", False, "rate", "share of frames locked but not on target"),
    Metric("centre_error_mean_px", False, "px", "mean centre error while tracking a visible "
                                                "target"),
    Metric("target_switches", False, "count", "lock moved from the target to something else"),
    Metric("reacquire_mean_frames", False, "frames", "mean frames to re-acquire after an "
                                                     "occlusion"),
    Metric("reacquire_failures", False, "count", "occlusions never re-acquired"),
)}
#: Scores `--fail-under` accepts (higher is better).
FAIL_UNDER_METRICS = tuple(sorted(n for n, m in METRICS.items() if m.higher_is_better))


__all__ = ["FAIL_UNDER_METRICS", "METRICS", "Metric"]
