from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from balloon_cli.colour.gaussian import (
    confidence,
    ellipse_axes,
    fit_gaussian,
    mahalanobis2,
    pass_share,
    threshold_m2,
)
from balloon_cli.colour.samples import read_samples
from balloon_cli.errors import FitError


def numpy_reference(ab, eps):
    mean = np.mean(ab, axis=0)
    cov = np.cov(ab.T)
    return mean, cov, np.linalg.inv(cov + eps * np.eye(2))


def test_fit_is_numpy_arithmetic():
    ab = np.random.default_rng(1).normal([-20, 15], [5, 7], size=(5000, 2)).round()
    fit = fit_gaussian(ab, 0.2)
    mean, cov, prec = numpy_reference(ab, 0.2)
    np.testing.assert_allclose(fit.mean, mean, rtol=0, atol=1e-12)
    np.testing.assert_allclose(fit.covariance, cov, rtol=0, atol=1e-12)
    np.testing.assert_allclose(fit.precision, prec, rtol=0, atol=1e-12)
    assert fit.n_samples == 5000 and fit.n_dropped == 0 and fit.kept.all()


def test_green_center_check_figures(shared_data: Path):
    ab = read_samples(shared_data / "samples" / "green_center.txt").ab
    fit = fit_gaussian(ab, 0.2)
    assert fit.mean == pytest.approx([-23.083, 15.279], abs=5e-4)
    mean, cov, prec = numpy_reference(ab, 0.2)
    np.testing.assert_allclose(fit.covariance, cov, rtol=0, atol=1e-12)
    np.testing.assert_allclose(fit.precision, prec, rtol=0, atol=1e-12)


def test_confidence_and_threshold_contour():
    assert confidence(0.0) == 1.0
    assert confidence(2.0) == pytest.approx(1 / (1 + 1 + 0.5))
    t = 0.35 / 2.7
    m = threshold_m2(t)
    assert confidence(m) == pytest.approx(t, rel=1e-12)
    with pytest.raises(ValueError):
        threshold_m2(1.0)


@settings(max_examples=100, deadline=None)
@given(st.floats(min_value=1e-6, max_value=0.999999))
def test_property_threshold_inverts_confidence(t):
    assert confidence(threshold_m2(t)) == pytest.approx(t, rel=1e-9)


def test_mahalanobis_matches_quadratic_form():
    rng = np.random.default_rng(3)
    ab = rng.normal(size=(50, 2))
    p = np.array([[2.0, 0.3], [0.3, 1.0]])
    expected = np.einsum("ni,ij,nj->n", ab - 1, p, ab - 1)
    np.testing.assert_allclose(mahalanobis2(ab, [1, 1], p), expected, rtol=1e-12)


def test_ellipse_axes():
    major, minor, angle = ellipse_axes(np.diag([9.0, 4.0]))
    assert (major, minor, angle) == (3.0, 2.0, 0.0)
    major, minor, angle = ellipse_axes(np.diag([1.0, 16.0]))
    assert (major, minor, abs(angle)) == (4.0, 1.0, 90.0)
    major, minor, angle = ellipse_axes(np.array([[5.0, 4.0], [4.0, 5.0]]))
    assert (major, minor, angle) == pytest.approx((3.0, 1.0, 45.0))


def test_pass_share_counts_the_detector_threshold():
    ab = np.random.default_rng(0).normal(size=(20000, 2))
    fit = fit_gaussian(ab, 0.0)
    t = 0.35 / 2.7
    # For a standard 2-D Gaussian, P(m <= c) = 1 - exp(-c / 2).
    expected = 1 - math.exp(-threshold_m2(t) / 2)
    assert pass_share(ab, fit, t) == pytest.approx(expected, abs=0.01)


def test_robust_drops_outliers_and_recovers_the_model():
    rng = np.random.default_rng(7)
    inliers = rng.multivariate_normal([-23, 15], [[34, -32], [-32, 55]], size=4000)
    outliers = rng.uniform(-120, 120, size=(200, 2))
    ab = np.vstack([inliers, outliers])
    plain = fit_gaussian(ab)
    robust = fit_gaussian(ab, robust=True)
    assert robust.n_dropped >= 180 and robust.n_samples == 4200 - robust.n_dropped
    assert robust.drop_reason.startswith("Mahalanobis^2 > 13.82")
    assert np.abs(robust.mean - [-23, 15]).max() < 0.5
    np.testing.assert_allclose(robust.covariance, [[34, -32], [-32, 55]], rtol=0.1)
    assert np.abs(plain.covariance - [[34, -32], [-32, 55]]).max() > 100  # what robust fixes


def _whitened(cov, reference):
    """``cov`` in the frame where ``reference`` is the identity (1 on the diagonal: equal)."""
    w = np.linalg.inv(np.linalg.cholesky(reference))
    return w @ cov @ w.T


def test_robust_fit_corrects_the_covariance_for_the_truncation():
    """Trimming at the 99.9 % contour shrinks a Gaussian's covariance by F4(c)/F2(c) ~ 0.993;
    the robust fit divides that back out. On clean data from a known Gaussian, compared with
    the untrimmed sample covariance of the same draw (so sampling noise cancels), the
    corrected covariance agrees to 0.2 % and the trimmed sample's own is 0.7 % small."""
    truth = np.array([[34.0, -32.0], [-32.0, 55.0]])
    ab = np.random.default_rng(2).multivariate_normal([-23.0, 15.0], truth, size=500_000)
    fit = fit_gaussian(ab, 0.0, robust=True)
    untrimmed = np.cov(ab.T)
    uncorrected = np.cov(ab[fit.kept].T)
    c = 2 * math.log(1000)  # the chi-square(2) 99.9 % quantile: 1 - exp(-c / 2) = 0.999
    shrink = (1 - math.exp(-c / 2) * (1 + c / 2)) / (1 - math.exp(-c / 2))  # F4(c) / F2(c)
    assert abs(fit.n_dropped - 500) < 100  # 0.1 % of the draw lies outside the contour
    np.testing.assert_allclose(_whitened(fit.covariance, truth), np.eye(2), atol=0.01)
    np.testing.assert_allclose(_whitened(fit.covariance, untrimmed), np.eye(2), atol=0.002)
    low = _whitened(uncorrected, untrimmed)
    assert np.trace(low) / 2 == pytest.approx(shrink, abs=0.002) and shrink < 0.994


def test_robust_on_clean_data_keeps_almost_everything():
    ab = np.random.default_rng(2).normal(size=(10000, 2))
    robust = fit_gaussian(ab, 0.0, robust=True)
    assert robust.n_dropped < 30
    np.testing.assert_allclose(robust.covariance, np.eye(2), atol=0.05)


@pytest.mark.parametrize(
    ("ab", "kwargs", "message"),
    [
        ([[1, 2], [3, 4]], {}, "need at least 3 samples to fit a colour model, got 2 "
                               "(sample more frames with balloon sample)"),
        ([[1, 2]] * 10, {}, "the 10 samples are identical: their covariance is singular "
                            "(pass --epsilon 0.2 (or larger) to fit an epsilon-wide model anyway)"),
        ([[0, 0], [1, 1], [2, 2], [3, 3]], {"allow_singular": True, "epsilon": 0.0},
         "the 4 samples are collinear: their covariance is singular "
         "(pass --epsilon 0.2 (or larger) to fit an epsilon-wide model anyway)"),
        ([[0, 0], [1, 1], [np.nan, 2]], {}, "sample 2 is not finite: [nan, 2.0]"),
        ([[0, 0], [1, 1], [2, 3]], {"epsilon": -1.0},
         "epsilon = -1.0 is invalid: must be a finite number >= 0"),
    ],
)
def test_fit_errors(ab, kwargs, message):
    with pytest.raises(FitError) as info:
        fit_gaussian(np.array(ab, dtype=float), **kwargs)
    assert str(info.value) == message


def test_singular_samples_fit_when_epsilon_is_explicit():
    fit = fit_gaussian(np.array([[1.0, 2.0]] * 10), 0.2, allow_singular=True)
    np.testing.assert_allclose(fit.precision, np.eye(2) / 0.2)
