"""Checks on a colour fit that warn before a profile misleads: `balloon fit`'s warnings.

Each check looks at the samples and the fitted model the way the detector will use them
and returns a :class:`FitWarning` whose message says what is wrong and what to do. They
are warnings, not errors (``balloon fit`` exits 0 and still writes the profile), unless
``--strict`` is given.

- ``grey``: the detector's per-cell rule passes neutral grey (a = b = 0), or the model is
  centred near it (within :data:`NEUTRAL_RADIUS`): white walls, curtains and grey floors
  would light up the grid. Usually the sampled block did not hold the balloon.
- ``modes``: the samples form two clearly separated clusters (two balloon colours, or the
  balloon and the wall behind it): one Gaussian stretches over both and everything between.
  Test: 2-means in the A/B plane; warn when the centres are at least :data:`MODES_MIN_GAP`
  apart, the middle between them is nearly empty (:attr:`Modes.valley` <
  :data:`MODES_VALLEY`) and each cluster holds at least :data:`MODES_MIN_SHARE` of the
  samples.
- ``few``: fewer than :data:`MIN_SAMPLES` samples, or fewer than :data:`MIN_FRAMES` frames
  when the frame count is known: the covariance of a few frames reflects one pose and one
  light.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

MODES_VALLEY = 0.25
MODES_MIN_SHARE = 0.05
#: A/B units: two balloon colours differ by tens of units; lit and shaded foil of one
#: balloon, and the integer steps of the camera's means, by a few.
MODES_MIN_GAP = 8.0
#: Below this many samples the cluster test is not run (a few frames' cells say too little
#: about their spread; the ``few`` warning speaks for them).
MODES_MIN_SAMPLES = 50
MODES_MAX_SAMPLES = 20_000
#: The same radius as ``balloon sample``'s live check (firmware.sample.NEUTRAL_RADIUS).
NEUTRAL_RADIUS = 8.0
MIN_SAMPLES = 200
MIN_FRAMES = 20


@dataclass(frozen=True)
class FitWarning:
    """One warning: a short code (``grey``, ``modes``, ``few``) and a one-line message
    that names the fix."""

    code: str
    message: str


def passes_grey(params: dict[str, Any]) -> bool:
    """True when the detector's per-cell colour rule passes a = b = 0, or a component of
    the model is centred within :data:`NEUTRAL_RADIUS` of it."""
    from balloon_cli.colour.mixture import cell_pass

    if bool(cell_pass(np.zeros((1, 2)), params)[0]):
        return True
    centres = [params["mean"]] + [c[:2] for c in params.get("components", ())]
    return any(math.hypot(c[0], c[1]) < NEUTRAL_RADIUS for c in centres)


@dataclass(frozen=True)
class Modes:
    """The 2-means split of some samples: centres, shares and the valley between them.

    ``valley``: samples within r of the midpoint of the two centres over the fewer of the
    samples within r of either centre, r = a sixth of the distance between the centres
    (at least 1.5: the camera's means are integers).
    One cluster, however stretched, is densest near its middle (valley >= about 1); two
    separate ones leave the middle nearly empty.
    """

    centres: tuple[tuple[float, float], tuple[float, float]]
    shares: tuple[float, float]
    valley: float

    @property
    def gap(self) -> float:
        (a0, b0), (a1, b1) = self.centres
        return math.hypot(a1 - a0, b1 - b0)

    @property
    def separated(self) -> bool:
        return (self.gap >= MODES_MIN_GAP and self.valley < MODES_VALLEY
                and min(self.shares) >= MODES_MIN_SHARE)


def _lloyd(ab: NDArray[np.float64], side: NDArray[np.bool_], iterations: int
           ) -> NDArray[np.bool_]:
    for _ in range(iterations):
        c0, c1 = ab[~side].mean(axis=0), ab[side].mean(axis=0)
        new = ((ab - c1) ** 2).sum(axis=1) < ((ab - c0) ** 2).sum(axis=1)
        if new.all() or not new.any() or np.array_equal(new, side):
            break
        side = new
    return side


def _inertia(ab: NDArray[np.float64], side: NDArray[np.bool_]) -> float:
    return float(((ab[~side] - ab[~side].mean(axis=0)) ** 2).sum()
                 + ((ab[side] - ab[side].mean(axis=0)) ** 2).sum())


def _near(ab: NDArray[np.float64], point: NDArray[np.float64], radius: float) -> int:
    return int((((ab - point) ** 2).sum(axis=1) < radius * radius).sum())


def two_modes(ab: NDArray[np.floating], iterations: int = 50) -> Modes | None:
    """Split `ab` (n, 2) in two (Lloyd's 2-means, deterministic: started from splits of
    the first principal axis at its 10 %, 20 %, ..., 90 % quantiles, the split of least
    inertia kept) and measure the valley between the two clusters.

    Returns:
        The :class:`Modes`, or None for fewer than 4 samples or samples with no spread.
    """
    ab = np.asarray(ab, dtype=np.float64).reshape(-1, 2)
    if ab.shape[0] < 4:
        return None
    cov = np.cov(ab, rowvar=False)
    if not np.all(np.isfinite(cov)) or np.trace(cov) <= 0:
        return None
    x = (ab - ab.mean(axis=0)) @ np.linalg.eigh(cov)[1][:, -1]
    best = None
    for q in np.quantile(x, np.linspace(0.1, 0.9, 9)):
        side = x > q
        if side.all() or not side.any():
            continue
        side = _lloyd(ab, side, iterations)
        if side.all() or not side.any():
            continue
        cost = _inertia(ab, side)
        if best is None or cost < best[0]:
            best = (cost, side)
    if best is None:
        return None
    side = best[1]
    c0, c1 = ab[~side].mean(axis=0), ab[side].mean(axis=0)
    radius = max(float(np.hypot(*(c1 - c0))) / 6, 1.5)  # >= 1.5: the means are integers
    peak = min(_near(ab, c0, radius), _near(ab, c1, radius))
    valley = _near(ab, (c0 + c1) / 2, radius) / peak if peak else math.inf
    share1 = float(side.mean())
    return Modes(((float(c0[0]), float(c0[1])), (float(c1[0]), float(c1[1]))),
                 (1.0 - share1, share1), valley)


def check_fit(ab: NDArray[np.floating], params: dict[str, Any], *,
              frames: int | None = None) -> tuple[FitWarning, ...]:
    """The warnings of a fit of samples `ab` whose detector parameters are `params`.

    Args:
        ab: (n, 2) the samples fitted (A, B).
        params: :func:`balloon_cli.pipeline.params_from_profile` of the fitted profile.
        frames: how many camera frames the samples came from, when known.

    Returns:
        The warnings, in the order grey, modes, few (empty when the fit looks sound).
    """
    out = []
    if passes_grey(params):
        out.append(FitWarning(
            "grey", "the model passes or sits near neutral grey (a = b = 0): white walls and "
            "grey floors would be detected as the balloon; sample again with the balloon filling the "
            "sampled block (balloon sample --side ...), or fit a background "
            "(--background wall.csv)"))
    ab = np.asarray(ab, dtype=np.float64).reshape(-1, 2)
    n = int(ab.shape[0])
    # the cluster test on at most MODES_MAX_SAMPLES, an even stride through the samples
    # (a million samples would cost seconds and say no more)
    sub = ab[:: max(1, n // MODES_MAX_SAMPLES)]
    modes = two_modes(sub) if n >= MODES_MIN_SAMPLES else None
    if modes is not None and modes.separated:
        (a0, b0), (a1, b1) = modes.centres
        out.append(FitWarning(
            "modes", f"the samples form two separate clusters ({modes.shares[0]:.0%} around "
            f"a={a0:.0f} b={b0:.0f}, {modes.shares[1]:.0%} around a={a1:.0f} b={b1:.0f}); "
            f"one Gaussian covers both and everything between: fit each colour from its "
            f"own samples, or use --model mixture"))
    if n < MIN_SAMPLES or (frames is not None and frames < MIN_FRAMES):
        seen = f"{n} samples" + (f" from {frames} frames" if frames is not None else "")
        out.append(FitWarning(
            "few", f"only {seen} (want at least {MIN_SAMPLES} samples"
            f"{f' from {MIN_FRAMES} frames' if frames is not None else ''}): the fit "
            f"reflects one pose and one light; sample for longer (balloon sample "
            f"--duration 30) while turning the balloon and moving it through the light"))
    return tuple(out)
