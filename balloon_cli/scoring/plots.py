"""Score figures rendered to PNG bytes (matplotlib, headless Agg backend; no I/O here).

The score figures take ``runs``: label -> :class:`~balloon_cli.scoring.metrics.Scores` (one
run, or the profile and its legacy variant side by side; the labels name the profile); the
trajectory and the timeline take the runs' :class:`~balloon_cli.scoring.eval.Timeline` (no
truth needed). Every function returns PNG bytes; pixel values are the input's.
"""

from __future__ import annotations

import io
from collections.abc import Mapping
from typing import Any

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
    ax.axhline(PRECISION_PX, color="black", ls="--", lw=0.8,
               label=f"{PRECISION_PX:g} px (the precision threshold)")
    ax.set_xlabel("frame")
    ax.set_ylabel("centre error (input px)\ntrack point to truth box centre")
    ax.set_ylim(bottom=0)
    ax.set_title(f"Centre error over time — {title}" if title else "Centre error over time",
                 fontsize=10)
    ax.grid(True, alpha=0.3)
    ax.legend(loc="upper right", fontsize=8)
    return _png(fig)


def _segments(xy: np.ndarray, frame: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Line segments between consecutive tracked frames (none across a frame without a
    lock), and the frame number of each segment's end."""
    ok = np.isfinite(xy).all(axis=1)
    join = ok[:-1] & ok[1:]
    seg = np.stack([xy[:-1][join], xy[1:][join]], axis=1)
    return seg, frame[1:][join]


def trajectory_png(lines: Mapping[str, Any], size_wh: tuple[int, int], *,
                   scored: Mapping[str, Scores] | None = None, title: str = "",
                   truth_name: str | None = None) -> bytes:
    """The track in the image plane (input pixels, y down) over a frame of the clip.

    The first run's track is coloured by frame number (colour bar), the others' drawn in
    one colour each; with scores, the truth box centre (dashed) and false locks (x).

    Args:
        lines: run label (names the profile) -> its
            :class:`~balloon_cli.scoring.eval.Timeline`; the first one's
            ``background`` is drawn under the track.
        size_wh: the input's (width, height).
        scored: run label -> scores, when a truth file was given.
        truth_name: the truth file's name, for the legend.
    """
    from matplotlib.collections import LineCollection

    w, h = size_wh
    fig = _figure((7.6, 1.1 + 6.0 * h / max(w, 1)))
    ax = fig.add_subplot()
    first = next(iter(lines.values()), None)
    what = ""
    if first is not None and first.background is not None:
        rgb = first.background[..., ::-1].astype(np.float64) / 255.0
        faded = 0.35 + 0.65 * rgb  # a lighter frame, so that the track stands out
        ax.imshow(faded, extent=(-0.5, w - 0.5, h - 0.5, -0.5), interpolation="nearest")
        what = f"; background: frame {first.background_frame}"
    scored = dict(scored or {})
    if scored:
        pf = next(iter(scored.values())).per_frame
        t = pf.truth_centre_xy_px
        ax.plot(t[:, 0], t[:, 1], color="white", lw=3.2, alpha=0.9, zorder=2)
        ax.plot(t[:, 0], t[:, 1], color="black", lw=1.4, ls="--", zorder=3,
                label=f"truth box centre ({truth_name or 'truth'})")
    colorbar = None
    others = ("tab:orange", "tab:red", "tab:purple")
    for k, (label, line) in enumerate(lines.items()):
        colour = others[(k - 1) % len(others)]
        xy, frame = line.track_xy, line.frame
        if k == 0:
            seg, at = _segments(xy, frame)
            norm = None
            if frame.size:
                from matplotlib.colors import Normalize

                norm = Normalize(vmin=float(frame[0]), vmax=float(max(frame[-1], frame[0] + 1)))
            lc = LineCollection(seg, cmap="viridis", norm=norm, linewidths=2.0, zorder=4)
            lc.set_array(at.astype(np.float64))
            ax.add_collection(lc)
            ok = np.isfinite(xy).all(axis=1)
            dots = ax.scatter(xy[ok, 0], xy[ok, 1], c=frame[ok], cmap="viridis", norm=norm,
                              s=9, zorder=5, label=f"track, {label} (colour: frame)")
            colorbar = fig.colorbar(dots, ax=ax, shrink=0.85, pad=0.02)
            colorbar.set_label("frame")
            if ok.any():
                i0, i1 = np.flatnonzero(ok)[[0, -1]]
                ax.plot(*xy[i0], "o", ms=9, mfc="none", mec="black", mew=1.6, zorder=6,
                        label=f"first lock (frame {frame[i0]})")
                ax.plot(*xy[i1], "s", ms=9, mfc="none", mec="black", mew=1.6, zorder=6,
                        label=f"last lock (frame {frame[i1]})")
        else:
            ax.plot(xy[:, 0], xy[:, 1], color=colour, lw=1.1, alpha=0.9, zorder=4,
                    label=f"track, {label}")
        s = scored.get(label)
        if s is not None and s.per_frame.false_lock.any():
            bad = s.per_frame.false_lock
            ax.plot(s.per_frame.track_xy_px[bad, 0], s.per_frame.track_xy_px[bad, 1], "x",
                    color="red" if k == 0 else colour, ms=5, mew=1.3, zorder=7,
                    label=f"false lock, {label} ({int(bad.sum())} frames)")
    ax.set_xlim(-0.5, w - 0.5)
    ax.set_ylim(h - 0.5, -0.5)
    ax.set_aspect("equal")
    ax.set_xlabel(f"x (input pixels, 0 to {w})")
    ax.set_ylabel(f"y (input pixels, 0 to {h}, down)")
    head = "Track vs truth" if scored else "Track"
    ax.set_title(f"{head} in the image — {title}{what}" if title else f"{head}{what}",
                 fontsize=9)
    fig.legend(loc="outside lower center", ncol=2, fontsize=8, frameon=False)
    return _png(fig)


def _shade_hidden(ax, scored: Mapping[str, Scores]) -> None:
    if not scored:
        return
    pf = next(iter(scored.values())).per_frame
    for a, b in _hidden_spans(pf.frame, pf.visible):
        ax.axvspan(a, b, color="0.88", lw=0, zorder=0)


def timeline_png(lines: Mapping[str, Any], *, scored: Mapping[str, Scores] | None = None,
                 title: str = "", truth_name: str | None = None) -> bytes:
    """Four panels over the frame number: the track's x and y (input pixels; the truth
    centre dashed), the confidence (the grid's largest cell, the chosen blob's mean), the
    uncertainty radius, and the lock state of each run (locked, blob chosen, lock
    switches). Frames where the truth says the target is hidden are shaded grey.

    Args:
        lines: run label -> :class:`~balloon_cli.scoring.eval.Timeline`.
        scored: run label -> scores, when a truth file was given.
    """
    scored = dict(scored or {})
    fig = _figure((9.4, 8.6))
    axes = fig.subplots(4, 1, sharex=True, height_ratios=(3, 2, 1.6, 0.4 + 0.5 * len(lines)))
    pos, conf, rad, state = axes
    for ax in axes:
        _shade_hidden(ax, scored)
        ax.grid(True, alpha=0.3)
    styles = ("-", ":", "-.", "--")
    switch_label = False
    several = len(lines) > 1
    for k, (label, line) in enumerate(lines.items()):
        ls, lw = styles[k % 4], 1.4 if k == 0 else 1.0
        run = f", {label}" if several else ""
        f = line.frame
        pos.plot(f, line.track_xy[:, 0], color="tab:blue", ls=ls, lw=lw, label=f"x{run}")
        pos.plot(f, line.track_xy[:, 1], color="tab:orange", ls=ls, lw=lw, label=f"y{run}")
        conf.plot(f, line.peak_confidence, color=_COLOURS[k % 4], ls=ls, lw=lw,
                  label=f"largest cell of the grid{run}")
        conf.plot(f, line.blob_confidence, ".", color=_COLOURS[k % 4], ms=3.5,
                  label=f"chosen blob (mean of its cells){run}")
        rad.plot(f, line.radius, color=_COLOURS[k % 4], ls=ls, lw=lw, label=label)
        y = len(lines) - 1 - k
        locked = line.tracking
        state.fill_between(f, y - 0.3, y + 0.3, where=locked, step="mid",
                           color=_COLOURS[k % 4], alpha=0.45, lw=0,
                           label="locked" if k == 0 else None)
        det = line.detected
        state.plot(f[det], np.full(int(det.sum()), y), "|", color="black", ms=7, mew=0.8,
                   label="blob chosen" if k == 0 else None)
        sw = line.switch
        if sw.any():
            state.plot(f[sw], np.full(int(sw.sum()), y), "v", color="red", ms=7,
                       label=None if switch_label else "lock switch (a jump)")
            switch_label = True
    if scored:
        pf = next(iter(scored.values())).per_frame
        t = pf.truth_centre_xy_px
        pos.plot(pf.frame, t[:, 0], color="tab:blue", ls="--", lw=0.9, alpha=0.7,
                 label=f"x, truth ({truth_name or 'truth'})")
        pos.plot(pf.frame, t[:, 1], color="tab:orange", ls="--", lw=0.9, alpha=0.7,
                 label=f"y, truth ({truth_name or 'truth'})")
        pos.axvspan(0, 0, color="0.88", lw=0, label="target hidden (truth)")
    pos.set_ylabel("track position\n(input px)")
    pos.set_title(f"Track, confidence and lock over time — {title}" if title
                  else "Track, confidence and lock over time", fontsize=9)
    only = None if several else next(iter(lines), None)
    legend = dict(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=7, frameon=False,
                  title=only, title_fontsize=7, alignment="left")
    pos.legend(**legend)
    conf.set_ylabel("confidence\n(0 to 1)")
    conf.set_ylim(-0.03, 1.05)
    conf.legend(**legend)
    rad.set_ylabel("uncertainty\nradius (input px)")
    rad.set_ylim(bottom=0)
    if several:
        rad.legend(**legend)
    state.set_yticks(range(len(lines)), list(lines)[::-1], fontsize=7)
    state.set_ylim(-0.6, len(lines) - 0.4)
    state.set_ylabel("lock")
    state.set_xlabel("frame")
    state.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=7, frameon=False)
    return _png(fig)


def precision_png(runs: Mapping[str, Scores], *, title: str = "") -> bytes:
    """Precision curve: share of visible frames with centre error <= t, t = 0..50 px."""
    fig = _figure()
    ax = fig.add_subplot()
    for (label, s), colour in zip(runs.items(), _COLOURS):
        ax.plot(s.precision_thresholds_px, s.precision_curve, color=colour, lw=1.5,
                label=f"{label} (P@20 = {_fmt(s.precision20)})")
    ax.axvline(PRECISION_PX, color="black", ls="--", lw=0.8,
               label=f"{PRECISION_PX:g} px (P@20)")
    ax.set_xlim(0, 50)
    ax.set_ylim(0, 1.02)
    ax.set_xlabel("centre error threshold t (input px)")
    ax.set_ylabel("precision: share of visible frames\nwith centre error <= t")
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
    ax.set_xlabel("IoU threshold t (chosen blob box vs truth box)")
    ax.set_ylabel("success: share of visible frames\nwith IoU > t")
    ax.set_title(f"Success — {title}" if title else "Success", fontsize=10)
    ax.grid(True, alpha=0.3)
    ax.legend(loc="upper right", fontsize=8)
    return _png(fig)
