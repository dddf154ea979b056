"""Figures rendered to PNG bytes (matplotlib, headless Agg backend; no I/O here)."""

from __future__ import annotations

import io
import math

import numpy as np
from numpy.typing import NDArray

from balloon_cli.colour.gaussian import GaussianFit, ellipse_axes, threshold_m2
from balloon_cli.errors import missing_extra

#: At most this many dropped samples are drawn as crosses.
MAX_DOTS = 20_000


def import_matplotlib():
    """matplotlib, or the MissingExtra error that names the ``[plot]`` extra."""
    try:
        import matplotlib
    except ImportError:
        raise missing_extra("--plot", "matplotlib", "plot") from None
    return matplotlib


def new_figure(size: tuple[float, float] = (6.4, 5.6)):
    """A headless (Agg) matplotlib Figure of `size` inches at 100 dpi, constrained layout.

    Raises:
        MissingExtra: matplotlib is not installed (the ``[plot]`` extra).
    """
    matplotlib = import_matplotlib()

    matplotlib.use("Agg", force=True)
    from matplotlib.figure import Figure

    return Figure(figsize=size, dpi=100, layout="constrained")


def _ellipse(ax, mean, cov, scale: float, **kwargs) -> None:
    from matplotlib.patches import Ellipse

    major, minor, angle = ellipse_axes(cov)
    ax.add_patch(Ellipse(xy=(float(mean[0]), float(mean[1])), width=2 * scale * major,
                         height=2 * scale * minor, angle=angle, fill=False, **kwargs))


def fit_png(ab: NDArray[np.floating], fit: GaussianFit, threshold: float, title: str) -> bytes:
    """The samples in the A/B plane with 1/2/3-sigma ellipses and the detection threshold.

    Args:
        ab: (n, 2) samples the fit saw (robust fitting marks the dropped ones).
        fit: the fitted model.
        threshold: the detector's confidence threshold T; its contour is drawn dashed.
        title: the figure title.

    Returns:
        PNG bytes.
    """
    fig = new_figure()
    ax = fig.add_subplot()
    ab = np.asarray(ab, dtype=np.float64)
    cov = fit.model_covariance
    major, minor, angle = ellipse_axes(cov)
    reach = 3.5 * major
    lo_a, hi_a = fit.mean[0] - reach, fit.mean[0] + reach
    lo_b, hi_b = fit.mean[1] - reach, fit.mean[1] + reach
    # Cell means are integers, so many samples coincide: show counts, not dots.
    from matplotlib.colors import LogNorm

    kept = ab[fit.kept]
    if np.array_equal(kept, np.round(kept)):  # one bin per integer value
        bins = [np.arange(math.floor(lo) - 0.5, math.ceil(hi) + 1.5) for lo, hi in
                ((lo_a, hi_a), (lo_b, hi_b))]
    else:
        bins = [np.linspace(lo_a, hi_a, 81), np.linspace(lo_b, hi_b, 81)]
    *_, image = ax.hist2d(kept[:, 0], kept[:, 1], bins=bins, cmap="Greens", norm=LogNorm(),
                          cmin=1)
    fig.colorbar(image, ax=ax, label=f"samples per bin (n = {fit.n_samples})", shrink=0.8)
    dropped = np.flatnonzero(~fit.kept)
    if dropped.size:
        if dropped.size > MAX_DOTS:
            dropped = np.sort(np.random.default_rng(0).choice(dropped, MAX_DOTS, replace=False))
        ax.scatter(ab[dropped, 0], ab[dropped, 1], s=10, marker="x", color="tab:red",
                   linewidths=0.8, label=f"dropped by --robust ({fit.n_dropped})")
    for k in (1, 2, 3):
        _ellipse(ax, fit.mean, cov, k, color="black", linewidth=1.6 - 0.4 * k,
                 label="1, 2, 3σ" if k == 1 else None)
    _ellipse(ax, fit.mean, cov, math.sqrt(threshold_m2(threshold)), color="tab:blue",
             linestyle="--", linewidth=1.4, label=f"confidence = T ({threshold:.3f})")
    ax.plot([fit.mean[0]], [fit.mean[1]], "k+", markersize=10)
    ax.set_xlim(lo_a, hi_a)
    ax.set_ylim(lo_b, hi_b)
    ax.set_aspect("equal")
    ax.set_xlabel("A (green − / red +)")
    ax.set_ylabel("B (blue − / yellow +)")
    ax.set_title(f"{title}\nμ = ({fit.mean[0]:.2f}, {fit.mean[1]:.2f}), "
                 f"σ = {major:.2f} × {minor:.2f} at {angle:.0f}°, ε = {fit.epsilon:g}",
                 fontsize=10)
    ax.grid(True, alpha=0.3)
    ax.legend(loc="upper right", fontsize=8)
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    return buf.getvalue()


def model_scatter_png(groups, mean, covariance, threshold: float | None, title: str, *,
                      size: tuple[float, float] = (4.2, 3.8)) -> bytes:
    """Points in the A/B plane over a model's 1/2/3-sigma ellipses and its threshold contour
    (the picture of :func:`fit_png` for live cells: `balloon view`).

    Args:
        groups: (label, (n, 2) array of (a, b), matplotlib colour, marker) to scatter, in
            drawing order; empty arrays are skipped.
        mean, covariance: the model's mean and the covariance it uses (covariance + epsilon*I);
            None for no model (only the points are drawn).
        threshold: the detector's confidence threshold T (its contour is drawn dashed).

    Returns:
        PNG bytes.
    """
    fig = new_figure(size)
    ax = fig.add_subplot()
    points = [np.asarray(ab, dtype=np.float64).reshape(-1, 2) for _, ab, _, _ in groups]
    for (label, _, colour, marker), ab in zip(groups, points):
        if ab.shape[0]:
            ax.scatter(ab[:, 0], ab[:, 1], s=9, color=colour, marker=marker, alpha=0.6,
                       linewidths=0.8, label=f"{label} ({ab.shape[0]})")
    lo, hi = np.array([-40.0, -40.0]), np.array([40.0, 40.0])
    if mean is not None and covariance is not None:
        cov = np.asarray(covariance, dtype=np.float64)
        for k in (1, 2, 3):
            _ellipse(ax, mean, cov, k, color="black", linewidth=1.6 - 0.4 * k,
                     label="1, 2, 3σ" if k == 1 else None)
        if threshold is not None and 0 < threshold < 1:
            _ellipse(ax, mean, cov, math.sqrt(threshold_m2(threshold)), color="tab:blue",
                     linestyle="--", linewidth=1.2, label=f"confidence = T ({threshold:.3f})")
        ax.plot([mean[0]], [mean[1]], "k+", markersize=9)
        reach = 4.0 * ellipse_axes(cov)[0]
        lo = np.minimum(lo, np.asarray(mean) - reach)
        hi = np.maximum(hi, np.asarray(mean) + reach)
    for ab in points:   # every point in view
        if ab.shape[0]:
            lo = np.minimum(lo, ab.min(axis=0) - 5.0)
            hi = np.maximum(hi, ab.max(axis=0) + 5.0)
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_aspect("equal")
    ax.set_xlabel("A (green − / red +)", fontsize=8)
    ax.set_ylabel("B (blue − / yellow +)", fontsize=8)
    ax.tick_params(labelsize=7)
    ax.set_title(title, fontsize=9)
    ax.grid(True, alpha=0.3)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(loc="upper right", fontsize=6)
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    return buf.getvalue()
