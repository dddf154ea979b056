"""Score figures rendered to PNG bytes (matplotlib, headless Agg backend; no I/O here).

Each function takes ``runs``: label -> :class:`~balloon_cli.scoring.metrics.Scores` (one run, or
``default`` and ``legacy`` side by side) and returns PNG bytes.
"""

from __future__ import annotations

import io
from collections.abc import Mapping

import numpy as np

from balloon_cli.colour.plot import new_figure
from balloon_cli.scoring.metrics import PRECISION_PX, Scores

_COLOURS = ("tab:blue", "tab:orange", "tab:green", "tab:red")


def _figure(size=(7.2, 4.2)):
    return new_figure(size)


def _png(fig) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    return buf.getvalue()


def _hidden_spans(frame: np.ndarray, visible: np.ndarray) -> list[tuple[float, float]]:
    spans = []
    i, n = 0, frame.size
    while i < n:
        if visible[i]:
            i += 1
            continue
        j = i
        while j < n and not visible[j]:
            j += 1
        spans.append((frame[i] - 0.5, frame[j - 1] + 0.5))
        i = j
    return spans


def _fmt(v: float | None, unit: str = "") -> str:
    return "–" if v is None else f"{v:.3f}{unit}"


def error_png(runs: Mapping[str, Scores], *, title: str = "") -> bytes:
    """Centre error (px) per frame; hidden-target frames shaded, the 20 px line dashed."""
    fig = _figure()
    ax = fig.add_subplot()
    first = next(iter(runs.values())).per_frame
    for a, b in _hidden_spans(first.frame, first.visible):
        ax.axvspan(a, b, color="0.85", lw=0)
    ax.axvspan(0, 0, color="0.85", lw=0, label="target hidden")
    for (label, s), colour in zip(runs.items(), _COLOURS):
        pf = s.per_frame
        ax.plot(pf.frame, pf.centre_error_px, color=colour, lw=1.2,
                label=f"{label} (mean {_fmt(s.centre_error_mean_px, ' px')})")
        lost = pf.visible & ~pf.tracking
        if lost.any():
            ax.plot(pf.frame[lost], np.zeros(int(lost.sum())), "|", color=colour, ms=8,
                    label=f"{label}: no lock")
    ax.axhline(PRECISION_PX, color="black", ls="--", lw=0.8, label=f"{PRECISION_PX:g} px")
    ax.set_xlabel("frame")
    ax.set_ylabel("centre error (px)")
    ax.set_ylim(bottom=0)
    ax.set_title(f"Centre error over time — {title}" if title else "Centre error over time",
                 fontsize=10)
    ax.grid(True, alpha=0.3)
    ax.legend(loc="upper right", fontsize=8)
    return _png(fig)


def trajectory_png(runs: Mapping[str, Scores], size_wh: tuple[int, int], *,
                   title: str = "") -> bytes:
    """Track points and the truth box centre in the image plane (y down)."""
    w, h = size_wh
    fig = _figure((6.4, 0.3 + 6.4 * h / max(w, 1)))
    ax = fig.add_subplot()
    first = next(iter(runs.values())).per_frame
    truth = first.truth_centre_xy_px
    ax.plot(truth[:, 0], truth[:, 1], color="black", lw=2.0, alpha=0.6, label="truth centre")
    for (label, s), colour in zip(runs.items(), _COLOURS):
        pf = s.per_frame
        ax.plot(pf.track_xy_px[:, 0], pf.track_xy_px[:, 1], color=colour, lw=1.0,
                label=f"{label} track")
        bad = pf.false_lock
        if bad.any():
            ax.plot(pf.track_xy_px[bad, 0], pf.track_xy_px[bad, 1], "x", color=colour, ms=4,
                    label=f"{label} false lock ({int(bad.sum())})")
    ax.set_xlim(0, w)
    ax.set_ylim(h, 0)
    ax.set_aspect("equal")
    ax.set_xlabel("x (px)")
    ax.set_ylabel("y (px)")
    ax.set_title(f"Trajectory vs truth — {title}" if title else "Trajectory vs truth",
                 fontsize=10)
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    return _png(fig)


def precision_png(runs: Mapping[str, Scores], *, title: str = "") -> bytes:
    """Precision curve: share of visible frames with centre error <= t, t = 0..50 px."""
    fig = _figure()
    ax = fig.add_subplot()
    for (label, s), colour in zip(runs.items(), _COLOURS):
        ax.plot(s.precision_thresholds_px, s.precision_curve, color=colour, lw=1.5,
                label=f"{label} (P@20 = {_fmt(s.precision20)})")
    ax.axvline(PRECISION_PX, color="black", ls="--", lw=0.8)
    ax.set_xlim(0, 50)
    ax.set_ylim(0, 1.02)
    ax.set_xlabel("centre error threshold (px)")
    ax.set_ylabel("precision")
    ax.set_title(f"Precision — {title}" if title else "Precision", fontsize=10)
    ax.grid(True, alpha=0.3)
    ax.legend(loc="lower right", fontsize=8)
    return _png(fig)


def success_png(runs: Mapping[str, Scores], *, title: str = "") -> bytes:
    """Success curve: share of visible frames with IoU > t, t = 0..1 in 21 steps."""
    fig = _figure()
    ax = fig.add_subplot()
    for (label, s), colour in zip(runs.items(), _COLOURS):
        ax.plot(s.success_thresholds, s.success_curve, color=colour, lw=1.5,
                label=f"{label} (AUC = {_fmt(s.auc)})")
    ax.set_xlim(0, 1)
    ax.set_ylim(0, 1.02)
    ax.set_xlabel("IoU threshold")
    ax.set_ylabel("success rate")
    ax.set_title(f"Success — {title}" if title else "Success", fontsize=10)
    ax.grid(True, alpha=0.3)
    ax.legend(loc="upper right", fontsize=8)
    return _png(fig)
