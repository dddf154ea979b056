"""``[colour]``: the colour models of a profile's targets (the Gaussian, the mixture and the
background model) and the targets that name them."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from balloon_cli.errors import ProfileError
from balloon_cli.profile.checks import Matrix2, check_number, fail, matrix2

COLOUR_MODELS = ("gaussian", "mixture")
#: Most Gaussian components of a ``mixture`` model / of a ``[colour.background]`` model: the
#: camera evaluates every component for every cell (see balloon_cli.colour.mixture.op_counts).
MAX_COMPONENTS = 3
MAX_BACKGROUND_COMPONENTS = 2
#: Colour plus background components: at most 3 keeps the camera's per-cell cost within twice
#: the gaussian's even when every cell passes.
MAX_TOTAL_COMPONENTS = 3


def inverse2(m: Matrix2) -> Matrix2:
    """Inverse of a 2x2 matrix (numpy's LAPACK inverse, so fits stay bit-identical to numpy)."""
    import numpy as np

    inv = np.linalg.inv(np.array(m, dtype=np.float64))
    return ((float(inv[0, 0]), float(inv[0, 1])), (float(inv[1, 0]), float(inv[1, 1])))


def _pair(key: str, value: Any) -> tuple[float, float]:
    """Two finite numbers (a mean in the A/B plane)."""
    try:
        pair = tuple(float(x) for x in value)
    except (TypeError, ValueError):
        pair = ()
    if len(pair) != 2 or not all(math.isfinite(x) for x in pair):
        fail(key, value, "must be two finite numbers [a, b]")
    return pair  # type: ignore[return-value]


@dataclass(frozen=True)
class Source:
    """A sample file a colour model was fitted from."""

    file: str
    sha256: str

    def __post_init__(self) -> None:
        if not isinstance(self.file, str) or not self.file:
            fail("colour.sources.file", self.file, "must be a file name")
        if not (isinstance(self.sha256, str) and len(self.sha256) == 64
                and all(c in "0123456789abcdef" for c in self.sha256)):
            fail("colour.sources.sha256", self.sha256, "must be 64 lowercase hex digits")


def _check_covariance(key: str, value: Any, epsilon: float | None) -> Matrix2:
    """A symmetric PSD 2x2 matrix; with `epsilon`, also PD once epsilon*I is added."""
    cov = matrix2(key, value)
    if cov[0][1] != cov[1][0]:
        fail(key, [list(r) for r in cov], "must be symmetric")
    if cov[0][0] < 0 or cov[1][1] < 0 or cov[0][0] * cov[1][1] - cov[0][1] ** 2 < 0:
        fail(key, [list(r) for r in cov], "must be positive semi-definite (a sample covariance)")
    if epsilon is None:
        return cov
    m00, m11 = cov[0][0] + epsilon, cov[1][1] + epsilon
    if not (m00 > 0 and m00 * m11 - cov[0][1] ** 2 > 0):
        fail(key, [list(r) for r in cov],
             f"covariance + epsilon*I must be positive definite (epsilon = {epsilon})")
    return cov


@dataclass(frozen=True)
class Component:
    """One Gaussian of a ``mixture`` or ``background`` model (``[[colour.components]]``).

    Attributes:
        weight: its mixing weight in (0, 1] (informational: the detector uses the closest
            component, so the weights do not enter the camera's decision).
        mean: (a, b) mean.
        covariance: 2x2 covariance, before the colour's epsilon is added.
    """

    weight: float
    mean: tuple[float, float]
    covariance: Matrix2

    def __post_init__(self) -> None:
        check_number("colour.components.weight", self.weight, lo=0, hi=1, lo_open=True)
        object.__setattr__(self, "weight", float(self.weight))
        object.__setattr__(self, "mean", _pair("colour.components.mean", self.mean))
        object.__setattr__(self, "covariance",
                           _check_covariance("colour.components.covariance", self.covariance,
                                             None))


@dataclass(frozen=True)
class Background:
    """``[colour.background]``: what must not match ("neighbour cancelling").

    A cell that passes the colour model is suppressed (treated as failing) when its squared
    Mahalanobis distance to the closest background component is below ``weight`` times its
    distance to the closest colour component: weight 0 never suppresses, 1 suppresses
    whatever the background explains better, larger values suppress more.

    Attributes:
        weight: the suppression strength, >= 0.
        components: 1..MAX_BACKGROUND_COMPONENTS Gaussians fitted to background samples
            (``[[colour.background.components]]``); the colour's epsilon is added to them too.
        n_samples: how many background samples they were fitted from.
        sources: the background sample files.
    """

    weight: float
    components: tuple[Component, ...]
    n_samples: int = 0
    sources: tuple[Source, ...] = ()

    def __post_init__(self) -> None:
        check_number("colour.background.weight", self.weight, lo=0)
        object.__setattr__(self, "weight", float(self.weight))
        object.__setattr__(self, "components", tuple(self.components))
        if not 1 <= len(self.components) <= MAX_BACKGROUND_COMPONENTS:
            fail("colour.background.components", len(self.components),
                 f"must hold 1 to {MAX_BACKGROUND_COMPONENTS} components")
        check_number("colour.background.n_samples", self.n_samples, lo=0, integer=True)
        object.__setattr__(self, "sources", tuple(self.sources))


@dataclass(frozen=True)
class Colour:
    """``[colour]``: the 2-D Gaussian model of the balloon's colour in the A/B plane.

    Attributes:
        mean: (a, b) sample mean.
        covariance: 2x2 sample covariance (n - 1), before looseness is added.
        epsilon: looseness added to the diagonal: the model uses covariance + epsilon*I.
        n_samples: how many (a, b) pairs the model was fitted from.
        sources: the sample files, with their sha256.
        model: ``gaussian`` (the seed's single Gaussian, default) or ``mixture`` (the closest
            of ``components``; mean and covariance then describe all samples together).
        components: the mixture's 1..MAX_COMPONENTS Gaussians (``mixture`` only).
        background: an optional background model that suppresses cells it explains better.
        given_precision: a precision matrix P used as written instead of the derived
            inv(covariance + epsilon*I) (``precision_given = true`` in the file): what
            ``balloon profile import`` stores from a script that holds only P. Plain
            gaussian models only; covariance is then inv(P), for plots and checks.
        l_mean_max: the second stage's L ceiling for this target (0 = off): the chosen
            blob's box must have a mean L (``get_statistics(roi=box).l_mean()``) of at
            most this. Foil mirrors its darker surroundings over most of its surface; the
            bright windows, ceilings and curtains whose washed-out colour can pass the
            model are bright all over. ``balloon fit --frames --boxes --l-ceiling`` sets it
            from the labelled boxes (:func:`balloon_cli.colour.frames.l_mean_ceiling`): how
            dark foil looks depends on the venue's light. Ignored under legacy = true.
    """

    mean: tuple[float, float]
    covariance: Matrix2
    epsilon: float = 0.2
    n_samples: int = 0
    sources: tuple[Source, ...] = ()
    model: str = "gaussian"
    components: tuple[Component, ...] = ()
    background: Background | None = None
    given_precision: Matrix2 | None = None
    l_mean_max: int = 0

    def __post_init__(self) -> None:
        object.__setattr__(self, "mean", _pair("colour.mean", self.mean))
        check_number("colour.l_mean_max", self.l_mean_max, lo=0, hi=100, integer=True)
        cov = _check_covariance("colour.covariance", self.covariance, None)
        object.__setattr__(self, "covariance", cov)
        check_number("colour.epsilon", self.epsilon, lo=0)
        object.__setattr__(self, "epsilon", float(self.epsilon))
        _check_covariance("colour.covariance", cov, self.epsilon)  # + epsilon*I is PD
        check_number("colour.n_samples", self.n_samples, lo=0, integer=True)
        object.__setattr__(self, "sources", tuple(self.sources))
        if self.model not in COLOUR_MODELS:
            fail("colour.model", self.model, f"must be one of {', '.join(COLOUR_MODELS)}")
        object.__setattr__(self, "components", tuple(self.components))
        if self.model == "gaussian" and self.components:
            fail("colour.components", len(self.components),
                 'only a model = "mixture" has components (the gaussian is mean/covariance)')
        if self.model == "mixture" and not 1 <= len(self.components) <= MAX_COMPONENTS:
            fail("colour.components", len(self.components),
                 f'model = "mixture" needs 1 to {MAX_COMPONENTS} [[colour.components]]')
        n_bg = len(self.background.components) if self.background is not None else 0
        if max(1, len(self.components)) + n_bg > MAX_TOTAL_COMPONENTS:
            fail("colour.background.components", n_bg,
                 f"colour and background components together must be at most "
                 f"{MAX_TOTAL_COMPONENTS} (the camera's per-cell cost); this model has "
                 f"{max(1, len(self.components))} colour components")
        for comp in self.components + (self.background.components if self.background else ()):
            _check_covariance("colour.components.covariance", comp.covariance, self.epsilon)
        if self.given_precision is not None:
            given = matrix2("colour.precision", self.given_precision)
            if given[0][1] != given[1][0] or not (
                    given[0][0] > 0 and given[0][0] * given[1][1] - given[0][1] ** 2 > 0):
                fail("colour.precision", [list(r) for r in given],
                     "must be symmetric positive definite (an inverse covariance)")
            if not self.is_plain_gaussian:
                fail("colour.precision_given", True,
                     'a given precision needs model = "gaussian" without a [colour.background]')
            object.__setattr__(self, "given_precision", given)

    @property
    def is_plain_gaussian(self) -> bool:
        """True for the seed's model: one Gaussian and no background (the default path)."""
        return self.model == "gaussian" and self.background is None

    @property
    def model_covariance(self) -> Matrix2:
        """covariance + epsilon * I: the covariance the detector uses."""
        c, e = self.covariance, self.epsilon
        return ((c[0][0] + e, c[0][1]), (c[1][0], c[1][1] + e))

    @property
    def precision(self) -> Matrix2:
        """P = (covariance + epsilon * I)^-1, the matrix the camera script stores (or the
        given precision, when the profile holds one)."""
        if self.given_precision is not None:
            return self.given_precision
        return inverse2(self.model_covariance)

    @classmethod
    def from_precision(cls, mean: tuple[float, float], precision: Matrix2,
                       **kwargs: Any) -> Colour:
        """A plain gaussian that uses `precision` exactly; covariance = inv(precision),
        epsilon = 0 (a script such as the seed's stores P and not the samples)."""
        p = matrix2("colour.precision", precision)
        cov = inverse2(p)
        cov = (cov[0], (cov[0][1], cov[1][1]))  # exactly symmetric
        return cls(mean=mean, covariance=cov, epsilon=0.0, given_precision=p, **kwargs)


def check_target_name(name: Any) -> None:
    """A target name: 1-32 ASCII letters, digits, - or _, starting with a letter or digit."""
    if not (isinstance(name, str) and 1 <= len(name) <= 32 and name[0].isalnum()
            and all(c.isalnum() or c in "-_" for c in name) and name.isascii()):
        fail("colour.targets", name, "a target name is 1-32 ASCII letters, digits, - or _, "
             "starting with a letter or digit (e.g. green)")


@dataclass(frozen=True)
class Target:
    """One balloon colour the detector can look for: a name and its colour model.

    A profile with one target keeps it in a plain ``[colour]`` table, named after the
    profile; with several, each is ``[colour.targets.NAME]`` and ``[colour] active`` names
    the one main.py starts with. The target's id (in the UART packet, and in the robot's
    ``T<id>`` command) is its position in the file, from 0.
    """

    name: str
    colour: Colour

    def __post_init__(self) -> None:
        check_target_name(self.name)
        if not isinstance(self.colour, Colour):
            fail(f"colour.targets.{self.name}", self.colour, "must be a colour model")


def default_target_name(profile_name: str) -> str:
    """The name a profile's first target gets: the profile's, when it is a valid one."""
    try:
        check_target_name(profile_name)
        return profile_name
    except ProfileError:
        return "target"
