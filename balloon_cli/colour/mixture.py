"""Colour models beyond the seed's Gaussian: mixtures (EM) and background rejection.

Pure numpy/scikit-learn, no I/O. A ``mixture`` is up to :data:`MAX_COMPONENTS` Gaussians in
the A/B plane fitted by EM (scikit-learn's ``GaussianMixture``, K chosen by BIC when not
given); a cell's confidence is that of its closest component. A background model is a few
Gaussians fitted to samples of what must not match (white walls, curtains, floor arrows); a
cell that passes the colour model is suppressed when a background component is closer than
``weight`` times its distance to the colour (see :class:`balloon_cli.profile.Background`).

On the camera every component is stored as ``[ma, mb, u00, u01, u11]``: its mean and the
upper Cholesky factor of its precision P = inv(covariance + epsilon*I) = U^T U, so the
squared Mahalanobis distance costs 4 multiplies and 5 adds/subtracts
(:func:`balloon_cli.pipeline.portable.confidence.update_confidence_models`).

Per-cell cost, counted as arithmetic operations and comparisons on values derived from the
cell's mean (table :func:`op_counts`; checked by counting in tests/colour/test_mixture.py):

=========================  =============================================================
gaussian (seed)            18 for the decision (2 sub, 9 for d^T P d, 6 for the confidence,
                           1 compare) + 2 (pass: add, min) or 1 (fail: decay)
mixture K, background B    10 per colour component (9 + 1 compare), 1 threshold compare;
                           only a passing cell: 1 (bound) + 10 per background component
                           evaluated (early exit at the first closer one) + 6 confidence
=========================  =============================================================

With K + B <= :data:`MAX_TOTAL_COMPONENTS` (3), the worst case (every cell passes and no
background component is closer) is 10 (K + B) + 10 <= 40 operations per cell, at most twice
the gaussian's 20; a failing cell costs 10 K + 2 <= 32.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from balloon_cli import profile as profiles
from balloon_cli.colour.gaussian import MIN_SAMPLES, threshold_m2
from balloon_cli.errors import FitError, missing_extra

MAX_COMPONENTS = profiles.MAX_COMPONENTS
MAX_TOTAL_COMPONENTS = profiles.MAX_TOTAL_COMPONENTS
#: Variance of rounding a value to an integer (the camera's a/b means are integers): EM's
#: covariance floor, so a component cannot collapse onto one integer value.
QUANTISATION_VARIANCE = 1.0 / 12.0
#: EM is fitted on at most this many samples (a seeded random subset of larger sets).
MAX_EM_SAMPLES = 20000


# ------------------------------------------------------------------------- camera form

def cholesky_row(mean: Sequence[float], covariance: profiles.Matrix2,
                 epsilon: float) -> list[float]:
    """``[ma, mb, u00, u01, u11]`` of one component (P = inv(cov + eps I) = U^T U)."""
    c = covariance
    p = profiles.inverse2(((c[0][0] + epsilon, c[0][1]), (c[1][0], c[1][1] + epsilon)))
    u00 = math.sqrt(p[0][0])
    u01 = p[0][1] / u00
    u11 = math.sqrt(max(p[1][1] - u01 * u01, 0.0))
    return [float(mean[0]), float(mean[1]), u00, u01, u11]


def model_params(colour: profiles.Colour, threshold: float) -> dict[str, Any]:
    """The extra decision parameters of a non-plain colour model (plain lists and numbers).

    Args:
        colour: a ``mixture`` model, or a ``gaussian`` with a background.
        threshold: the detector's confidence threshold T.

    Returns:
        ``components`` and ``background`` (lists of :func:`cholesky_row`), ``bg_weight`` and
        ``threshold_m2`` (the distance where the confidence equals T).
    """
    eps = colour.epsilon
    if colour.model == "mixture":
        comps = [cholesky_row(k.mean, k.covariance, eps) for k in colour.components]
    else:
        comps = [cholesky_row(colour.mean, colour.covariance, eps)]
    bg = colour.background
    rows = [] if bg is None or bg.weight == 0 else [
        cholesky_row(k.mean, k.covariance, eps) for k in bg.components]
    return {"components": comps, "background": rows,
            "bg_weight": float(bg.weight) if bg is not None else 0.0,
            "threshold_m2": float(threshold_m2(threshold))}


def _m2_rows(ab: NDArray[np.float64], rows: Sequence[Sequence[float]]) -> NDArray[np.float64]:
    out = np.empty((len(rows), ab.shape[0]))
    for j, q in enumerate(rows):
        da, db = ab[:, 0] - q[0], ab[:, 1] - q[1]
        u = q[2] * da + q[3] * db
        v = q[4] * db
        out[j] = u * u + v * v
    return out


def cell_pass(ab: NDArray[np.floating], params: dict[str, Any]) -> NDArray[np.bool_]:
    """Which (a, b) rows the detector's per-cell decision passes (vectorised, for reports).

    The same rule as ``update_confidence`` for every model (up to float rounding at the
    threshold); shape (n,).
    """
    ab = np.asarray(ab, dtype=np.float64).reshape(-1, 2)
    if "components" not in params:
        (p00, p01), (p10, p11) = params["precision"]
        da, db = ab[:, 0] - params["mean"][0], ab[:, 1] - params["mean"][1]
        m = da * (p00 * da + p01 * db) + db * (p10 * da + p11 * db)
        return 1 / (1 + 0.5 * m + 0.125 * m * m) > params["threshold"]
    m = _m2_rows(ab, params["components"]).min(axis=0)
    ok = m < params["threshold_m2"]
    if params["background"]:
        ok &= ~(_m2_rows(ab, params["background"]).min(axis=0) < params["bg_weight"] * m)
    return ok


# ------------------------------------------------------------------------- op counts

@dataclass(frozen=True)
class OpCounts:
    """Per-cell arithmetic operations (+ - * / and comparisons) of one colour model.

    Attributes:
        fail: a cell that fails the colour test (incl. the decay multiply).
        pass_max: a passing cell with every background component evaluated (the worst case).
        gaussian_fail, gaussian_pass: the seed's gaussian, for reference.
    """

    n_components: int
    n_background: int
    fail: int
    pass_max: int
    gaussian_fail: int = 19
    gaussian_pass: int = 20

    @property
    def worst_ratio(self) -> float:
        """Worst case over the gaussian's worst case."""
        return max(self.fail, self.pass_max) / self.gaussian_pass

    def average(self, pass_share: float) -> float:
        """Expected operations per cell when `pass_share` of the cells pass (upper bound)."""
        return (1 - pass_share) * self.fail + pass_share * self.pass_max

    def to_dict(self) -> dict[str, Any]:
        return {"components": self.n_components, "background": self.n_background,
                "fail": self.fail, "pass_max": self.pass_max,
                "gaussian_fail": self.gaussian_fail, "gaussian_pass": self.gaussian_pass,
                "worst_ratio": self.worst_ratio}


def op_counts(params: dict[str, Any]) -> OpCounts:
    """The per-cell operation counts of the decision `params` select (see the module doc)."""
    if "components" not in params:
        return OpCounts(1, 0, 19, 20)
    k, b = len(params["components"]), len(params["background"])
    fail = 10 * k + 1 + 1                      # components, threshold compare, decay
    pas = 10 * k + 1 + (1 + 10 * b if b else 0) + 6 + 2   # + bound, background, conf, add/min
    if params["legacy"]:
        pas += 2
    return OpCounts(k, b, fail, pas, 19, 22 if params["legacy"] else 20)


# ------------------------------------------------------------------------- fitting

@dataclass(frozen=True, eq=False)
class MixtureFit:
    """A Gaussian mixture fitted by EM.

    Attributes:
        weights: (k,) mixing weights.
        means: (k, 2) component means.
        covariances: (k, 2, 2) component covariances (before epsilon).
        bic: BIC of each K tried (K -> value); the chosen K has the smallest.
        n_samples: samples fitted.
    """

    weights: NDArray[np.float64]
    means: NDArray[np.float64]
    covariances: NDArray[np.float64]
    bic: dict[int, float]
    n_samples: int

    @property
    def k(self) -> int:
        return int(self.weights.shape[0])

    def components(self) -> tuple[profiles.Component, ...]:
        """As profile components (symmetrised covariances, weights summing to 1)."""
        out = []
        w = self.weights / self.weights.sum()
        for j in range(self.k):
            c = self.covariances[j]
            off = float(0.5 * (c[0, 1] + c[1, 0]))
            out.append(profiles.Component(
                weight=max(float(w[j]), 1e-12), mean=(float(self.means[j, 0]),
                                                      float(self.means[j, 1])),
                covariance=((float(c[0, 0]), off), (off, float(c[1, 1])))))
        return tuple(out)


def _check_samples(ab: NDArray[np.floating], what: str) -> NDArray[np.float64]:
    ab = np.asarray(ab, dtype=np.float64)
    if ab.ndim != 2 or ab.shape[1] != 2:
        raise FitError(f"{what} must have shape (n, 2), got {ab.shape}")
    if ab.shape[0] < MIN_SAMPLES:
        raise FitError(f"need at least {MIN_SAMPLES} {what} to fit a colour model, "
                       f"got {ab.shape[0]}")
    if not np.isfinite(ab).all():
        raise FitError(f"{what} contain values that are not finite")
    return ab


def fit_mixture(ab: NDArray[np.floating], k: int | None = None, *,
                max_k: int = MAX_COMPONENTS, seed: int = 0,
                what: str = "samples") -> MixtureFit:
    """Fit a K-component Gaussian mixture by EM (scikit-learn ``GaussianMixture``).

    Args:
        ab: (n, 2) A/B samples.
        k: components; None chooses K in 1..max_k by the smallest BIC.
        max_k: largest K tried when `k` is None.
        seed: EM initialisation seed (the fit is deterministic for a seed).

    Raises:
        FitError: a bad K, too few samples or samples that are not finite.
    """
    ab = _check_samples(ab, what)
    if k is not None and not 1 <= k <= MAX_COMPONENTS:
        raise FitError(f"--components = {k} is invalid: must be 1 to {MAX_COMPONENTS} "
                       f"(the camera evaluates every component for every cell)")
    if ab.shape[0] > MAX_EM_SAMPLES:
        pick = np.random.default_rng(seed).choice(ab.shape[0], MAX_EM_SAMPLES, replace=False)
        data = ab[np.sort(pick)]
    else:
        data = ab
    tries = [k] if k is not None else list(range(1, max(1, min(max_k, MAX_COMPONENTS)) + 1))
    best = None
    bic: dict[int, float] = {}
    for kk in tries:
        if kk > data.shape[0]:
            continue
        fit = _one_gaussian(data) if kk == 1 else _em(data, kk, seed)
        bic[kk] = fit[3]
        if best is None or bic[kk] < bic[best[0]]:
            best = (kk, fit)
    if best is None:
        raise FitError(f"too few {what} for {k} components")
    weights, means, covariances, _ = best[1]
    return MixtureFit(weights, means, covariances, bic, int(ab.shape[0]))


def _one_gaussian(data: NDArray[np.float64]) -> tuple[NDArray, NDArray, NDArray, float]:
    """K = 1 in closed form: what EM converges to in one step (the sample mean, the
    maximum-likelihood covariance plus the quantisation variance on its diagonal, as
    ``GaussianMixture(reg_covar=...)``), and its BIC (5 parameters). No scikit-learn."""
    n = data.shape[0]
    mean = data.mean(axis=0)
    d = data - mean
    cov = (d.T @ d) / n + QUANTISATION_VARIANCE * np.eye(2)
    inv = np.linalg.inv(cov)
    m2 = np.einsum("ni,ij,nj->n", d, inv, d)
    log_l = float(-0.5 * (m2.sum() + n * (2 * math.log(2 * math.pi)
                                          + math.log(np.linalg.det(cov)))))
    return np.ones(1), mean[None, :], cov[None, :, :], -2 * log_l + 5 * math.log(n)


def _em(data: NDArray[np.float64], k: int, seed: int) -> tuple[NDArray, NDArray, NDArray, float]:
    """K >= 2 by EM (scikit-learn's ``GaussianMixture``, the ``[mixture]`` extra)."""
    try:
        from sklearn.mixture import GaussianMixture  # imported here: slow to import
    except ImportError:
        raise missing_extra(f"a {k}-component mixture (--model mixture)", "scikit-learn",
                            "mixture") from None
    gm = GaussianMixture(k, covariance_type="full", reg_covar=QUANTISATION_VARIANCE,
                         n_init=2, random_state=seed, max_iter=200).fit(data)
    return (np.asarray(gm.weights_, dtype=np.float64), np.asarray(gm.means_, dtype=np.float64),
            np.asarray(gm.covariances_, dtype=np.float64), float(gm.bic(data)))


def mixture_colour(ab: NDArray[np.floating], fit: MixtureFit, *, epsilon: float,
                   sources: Sequence[profiles.Source] = (),
                   background: profiles.Background | None = None) -> profiles.Colour:
    """A ``mixture`` (or, for K = 1, ``gaussian``) ``[colour]`` from a fit.

    mean and covariance are those of all samples (plain sample mean and n - 1 covariance);
    for K = 1 the model is the seed's gaussian of exactly those.
    """
    ab = np.asarray(ab, dtype=np.float64)
    mean = ab.mean(axis=0)
    cov = np.cov(ab.T)
    off = float(0.5 * (cov[0, 1] + cov[1, 0]))
    covariance = ((float(cov[0, 0]), off), (off, float(cov[1, 1])))
    if fit.k == 1:
        return profiles.Colour(mean=(float(mean[0]), float(mean[1])), covariance=covariance,
                               epsilon=epsilon, n_samples=int(ab.shape[0]),
                               sources=tuple(sources), background=background)
    return profiles.Colour(mean=(float(mean[0]), float(mean[1])), covariance=covariance,
                           epsilon=epsilon, n_samples=int(ab.shape[0]), sources=tuple(sources),
                           model="mixture", components=fit.components(), background=background)


def fit_background(ab: NDArray[np.floating], *, weight: float = 1.0, k: int | None = 1,
                   max_k: int = 2, seed: int = 0,
                   sources: Sequence[profiles.Source] = ()) -> profiles.Background:
    """A ``[colour.background]`` model: a mixture fitted to negative samples.

    Args:
        ab: (n, 2) background samples.
        weight: the suppression strength (see :class:`balloon_cli.profile.Background`).
        k: components (None: by BIC up to max_k).
    """
    fit = fit_mixture(ab, k, max_k=max_k, seed=seed, what="background samples")
    return profiles.Background(weight=float(weight), components=fit.components(),
                               n_samples=fit.n_samples, sources=tuple(sources))


def with_background_weight(colour: profiles.Colour, weight: float) -> profiles.Colour:
    """`colour` with its background's weight replaced (no background: unchanged)."""
    import dataclasses

    if colour.background is None:
        return colour
    return dataclasses.replace(colour, background=dataclasses.replace(colour.background,
                                                                      weight=float(weight)))
