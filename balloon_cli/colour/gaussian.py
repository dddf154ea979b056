"""The Gaussian colour model in the LAB A/B plane (pure numpy/scipy, no I/O).

The seed's model: mean mu and sample covariance Sigma (n - 1) of the (a, b)
samples; the camera uses P = (Sigma + epsilon*I)^-1, the squared Mahalanobis
distance m = d^T P d with d = (a, b) - mu, and

    confidence(a, b) = 1 / (1 + 0.5*m + 0.125*m^2).

:func:`fit_gaussian` is arithmetic-for-arithmetic ``np.mean``, ``np.cov``,
``+ epsilon * np.eye(2)`` and ``np.linalg.inv``, so its numbers equal numpy's.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from balloon_cli.errors import FitError

MIN_SAMPLES = 3
#: Robust fitting drops samples outside this chi-square(2) quantile.
ROBUST_QUANTILE = 0.999
_ROBUST_MAX_ITER = 50


@dataclass(frozen=True, eq=False)
class GaussianFit:
    """A fitted colour model.

    Attributes:
        mean: float64 (2,): (a, b) mean.
        covariance: float64 (2, 2): sample covariance (n - 1); with --robust, of the kept
            samples and corrected for the trimming.
        epsilon: looseness added to the diagonal.
        precision: float64 (2, 2): inv(covariance + epsilon*I).
        n_samples: how many samples the model was fitted from (after robust trimming).
        n_dropped: how many samples robust fitting dropped (0 without --robust).
        drop_reason: why they were dropped, or None.
        kept: bool (n_input,) mask of the samples used.
    """

    mean: NDArray[np.float64]
    covariance: NDArray[np.float64]
    epsilon: float
    precision: NDArray[np.float64]
    n_samples: int
    n_dropped: int
    drop_reason: str | None
    kept: NDArray[np.bool_]

    @property
    def model_covariance(self) -> NDArray[np.float64]:
        """covariance + epsilon * I."""
        return self.covariance + self.epsilon * np.eye(2)


def mahalanobis2(ab: NDArray[np.floating], mean: NDArray[np.floating],
                 precision: NDArray[np.floating]) -> NDArray[np.float64]:
    """Squared Mahalanobis distance m = d^T P d of each (a, b) row; shape (n,)."""
    d = np.asarray(ab, dtype=np.float64) - np.asarray(mean, dtype=np.float64)
    p = np.asarray(precision, dtype=np.float64)
    return p[0, 0] * d[:, 0] ** 2 + (p[0, 1] + p[1, 0]) * d[:, 0] * d[:, 1] + p[1, 1] * d[:, 1] ** 2


def confidence(m2: NDArray[np.floating] | float) -> NDArray[np.float64] | float:
    """The seed's confidence 1 / (1 + 0.5 m + 0.125 m^2) of a squared distance m."""
    m2 = np.asarray(m2, dtype=np.float64)
    return 1.0 / (1.0 + 0.5 * m2 + 0.125 * m2 * m2)


def threshold_m2(threshold: float) -> float:
    """The squared distance m where confidence(m) == threshold (0 < threshold < 1).

    Solves 0.125 m^2 + 0.5 m + 1 - 1/T = 0 for its positive root.
    """
    if not 0 < threshold < 1:
        raise ValueError(f"threshold must be in (0, 1), got {threshold}")
    c = 1.0 - 1.0 / threshold
    return (-0.5 + math.sqrt(0.25 - 0.5 * c)) / 0.25


def ellipse_axes(covariance: NDArray[np.floating]) -> tuple[float, float, float]:
    """The 1-sigma ellipse of a 2x2 covariance.

    Returns:
        (sigma_major, sigma_minor, angle_deg): axis lengths in A/B units and the major
        axis's angle from the +a axis, in degrees in (-90, 90].
    """
    values, vectors = np.linalg.eigh(np.asarray(covariance, dtype=np.float64))
    major = vectors[:, 1]
    angle = math.degrees(math.atan2(major[1], major[0]))
    if angle <= -90:
        angle += 180
    elif angle > 90:
        angle -= 180
    return math.sqrt(max(values[1], 0.0)), math.sqrt(max(values[0], 0.0)), angle


def _rank_problem(cov: NDArray[np.float64]) -> str | None:
    values = np.linalg.eigvalsh(cov)
    scale = max(float(values[1]), 0.0)
    if scale <= 1e-12:
        return "identical"
    if float(values[0]) <= 1e-9 * scale:
        return "collinear"
    return None


def _plain_fit(ab: NDArray[np.float64], epsilon: float) -> tuple[NDArray, NDArray, NDArray]:
    mean = np.mean(ab, axis=0)
    cov = np.cov(ab.T)
    precision = np.linalg.inv(cov + epsilon * np.eye(2))
    return mean, cov, precision


def fit_gaussian(ab: NDArray[np.floating], epsilon: float = 0.2, *, robust: bool = False,
                 allow_singular: bool = False) -> GaussianFit:
    """Fit the seed's Gaussian colour model to (a, b) samples.

    Args:
        ab: (n, 2) samples, columns a and b.
        epsilon: looseness added to the covariance diagonal (the seed's 0.2).
        robust: drop outliers by iterative chi-square trimming at the ROBUST_QUANTILE
            contour, with the covariance corrected for the truncation.
        allow_singular: accept identical or collinear samples (the model is then only as
            wide as epsilon allows); otherwise they are an error.

    Returns:
        The fit.

    Raises:
        FitError: fewer than 3 samples, NaN/inf values, negative epsilon, or a singular
            covariance.

    Example:
        >>> fit = fit_gaussian(np.array([[0, 0], [1, 0], [0, 1], [1, 1.5]]))
        >>> fit.mean.tolist()
        [0.5, 0.625]
    """
    ab = np.asarray(ab, dtype=np.float64)
    if ab.ndim != 2 or ab.shape[1] != 2:
        raise FitError(f"samples must have shape (n, 2), got {ab.shape}")
    if not math.isfinite(epsilon) or epsilon < 0:
        raise FitError(f"epsilon = {epsilon} is invalid: must be a finite number >= 0")
    n = ab.shape[0]
    if n < MIN_SAMPLES:
        raise FitError(f"need at least {MIN_SAMPLES} samples to fit a colour model, got {n}",
                       hint="sample more frames with balloon sample")
    if not np.isfinite(ab).all():
        bad = int(np.flatnonzero(~np.isfinite(ab).all(axis=1))[0])
        raise FitError(f"sample {bad} is not finite: {ab[bad].tolist()}")
    cov = np.cov(ab.T)
    problem = _rank_problem(cov)
    if problem is not None and (not allow_singular or epsilon == 0):
        raise FitError(f"the {n} samples are {problem}: their covariance is singular",
                       hint="pass --epsilon 0.2 (or larger) to fit an epsilon-wide model anyway")
    kept = np.ones(n, dtype=bool)
    if not robust:
        mean, cov, precision = _plain_fit(ab, epsilon)
        return GaussianFit(mean, cov, float(epsilon), precision, n, 0, None, kept)
    return _robust_fit(ab, epsilon)


def _robust_fit(ab: NDArray[np.float64], epsilon: float) -> GaussianFit:
    from scipy import stats  # imported here: it costs start-up time for every command

    cutoff = float(stats.chi2.ppf(ROBUST_QUANTILE, df=2))
    # A Gaussian truncated at m <= c has covariance Sigma * F4(c) / F2(c).
    shrink = float(stats.chi2.cdf(cutoff, df=4) / stats.chi2.cdf(cutoff, df=2))
    kept = np.ones(ab.shape[0], dtype=bool)
    mean, cov, precision = _plain_fit(ab, epsilon)
    iterations = 0
    for iterations in range(1, _ROBUST_MAX_ITER + 1):
        new_kept = mahalanobis2(ab, mean, precision) <= cutoff
        if new_kept.sum() < MIN_SAMPLES:
            raise FitError("robust fitting kept fewer than 3 samples",
                           hint="the samples are too spread out; fit without --robust")
        if iterations > 1 and np.array_equal(new_kept, kept):
            break
        kept = new_kept
        sub = ab[kept]
        mean = np.mean(sub, axis=0)
        cov = np.cov(sub.T) / shrink
        precision = np.linalg.inv(cov + epsilon * np.eye(2))
    if _rank_problem(cov) is not None and epsilon == 0:
        raise FitError("after robust trimming the kept samples have a singular covariance",
                       hint="pass --epsilon 0.2 (or larger)")
    dropped = int((~kept).sum())
    reason = (f"Mahalanobis^2 > {cutoff:.2f} (outside the chi-square(2) "
              f"{ROBUST_QUANTILE * 100:g}% contour) after {iterations} iterations")
    return GaussianFit(mean, cov, float(epsilon), precision, int(kept.sum()), dropped,
                       reason if dropped else None, kept)


def pass_share(ab: NDArray[np.floating], fit: GaussianFit, threshold: float) -> float:
    """Share of the samples whose confidence exceeds `threshold` (what the detector counts)."""
    m2 = mahalanobis2(ab, fit.mean, fit.precision)
    return float(np.mean(confidence(m2) > threshold))
