"""Profiles: one TOML file holding everything the camera and `balloon eval` need.

A profile has the sections ``[profile]``, ``[colour]`` (absent until `balloon fit`
has run), ``[camera]`` (with ``[camera.gains]`` once `balloon gains` has run),
``[detector]`` and ``[tracker]``. Every default is the seed algorithm's number
(see the README). Objects are frozen dataclasses validated when they are
built; :func:`load` and :func:`dump` round-trip exactly (``load(dump(p)) == p``).

Example:
    >>> p = Profile.new("green")
    >>> p.detector.sensitivity
    2.7
"""

from __future__ import annotations

import dataclasses
import math
import os
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any


from balloon_cli.errors import ProfileError
from balloon_cli.fsio import atomic_write_text

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

SCHEMA_VERSION = 1

#: Frame sizes the detector supports: name -> (width, height).
FRAMESIZES: dict[str, tuple[int, int]] = {"HQVGA": (240, 160), "QVGA": (320, 240)}
BOARDS = ("nicla-vision",)
COLOUR_MODELS = ("gaussian", "mixture")
#: Most Gaussian components of a ``mixture`` model / of a ``[colour.background]`` model: the
#: camera evaluates every component for every cell (see balloon_cli.colour.mixture.op_counts).
MAX_COMPONENTS = 3
MAX_BACKGROUND_COMPONENTS = 2
#: Colour plus background components: at most 3 keeps the camera's per-cell cost within twice
#: the gaussian's even when every cell passes.
MAX_TOTAL_COMPONENTS = 3
#: The seed's elongation limit: above OpenMV's [0, 1] range, so it never rejects a blob.
LEGACY_ELONGATION_MAX = 2.0
#: The longest profile name (a name is embedded in the camera's main.py).
MAX_NAME = 64

Matrix2 = tuple[tuple[float, float], tuple[float, float]]


def _fail(key: str, value: Any, allowed: str) -> None:
    raise ProfileError(f"{key} = {value!r} is invalid: {allowed}")


def _range_text(lo: float | None, hi: float | None, lo_open: bool) -> str:
    if lo is not None and hi is not None:
        return f"in {'(' if lo_open else '['}{lo}, {hi}]"
    if lo is not None:
        return f"{'>' if lo_open else '>='} {lo}"
    return f"<= {hi}"


def _check_number(key: str, value: Any, *, lo: float | None = None, hi: float | None = None,
                  lo_open: bool = False, integer: bool = False) -> None:
    """Validate a number against a range; name the key, the value and the allowed range."""
    kind = "an integer" if integer else "a number"
    ok_type = isinstance(value, int) if integer else isinstance(value, (int, float))
    if isinstance(value, bool) or not ok_type or not math.isfinite(value):
        _fail(key, value, f"must be {kind}")
    below = lo is not None and (value < lo or (lo_open and value == lo))
    above = hi is not None and value > hi
    if below or above:
        _fail(key, value, f"must be {kind} {_range_text(lo, hi, lo_open)}")


def _check_bool(key: str, value: Any) -> None:
    if not isinstance(value, bool):
        _fail(key, value, "must be true or false")


def _matrix2(key: str, value: Any) -> Matrix2:
    try:
        rows = tuple(tuple(float(x) for x in row) for row in value)
    except (TypeError, ValueError):
        rows = ()
    if len(rows) != 2 or any(len(r) != 2 for r in rows) or not all(
            math.isfinite(x) for r in rows for x in r):
        _fail(key, value, "must be a 2x2 array of finite numbers, e.g. [[1.0, 0.0], [0.0, 1.0]]")
    return rows  # type: ignore[return-value]


def inverse2(m: Matrix2) -> Matrix2:
    """Inverse of a 2x2 matrix (numpy's LAPACK inverse, so fits stay bit-identical to numpy)."""
    import numpy as np

    inv = np.linalg.inv(np.array(m, dtype=np.float64))
    return ((float(inv[0, 0]), float(inv[0, 1])), (float(inv[1, 0]), float(inv[1, 1])))


@dataclass(frozen=True)
class ProfileInfo:
    """``[profile]``: identity and behaviour switches.

    Attributes:
        name: a short name, e.g. ``green``.
        schema_version: the file format version (this balloon writes 1).
        legacy: true reproduces the seed's quirks exactly; false (default) fixes them.
    """

    name: str
    schema_version: int = SCHEMA_VERSION
    legacy: bool = False

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name.strip():
            _fail("profile.name", self.name, "must be a non-empty string")
        if "\n" in self.name or "\r" in self.name:
            _fail("profile.name", self.name, "must be one line")
        if len(self.name) > MAX_NAME:   # it is embedded in main.py and every report
            _fail("profile.name", self.name[:20] + "...",
                  f"must be at most {MAX_NAME} characters (got {len(self.name)})")
        _check_number("profile.schema_version", self.schema_version, lo=1, hi=SCHEMA_VERSION,
                      integer=True)
        _check_bool("profile.legacy", self.legacy)


@dataclass(frozen=True)
class Source:
    """A sample file a colour model was fitted from."""

    file: str
    sha256: str

    def __post_init__(self) -> None:
        if not isinstance(self.file, str) or not self.file:
            _fail("colour.sources.file", self.file, "must be a file name")
        if not (isinstance(self.sha256, str) and len(self.sha256) == 64
                and all(c in "0123456789abcdef" for c in self.sha256)):
            _fail("colour.sources.sha256", self.sha256, "must be 64 lowercase hex digits")


def _check_covariance(key: str, value: Any, epsilon: float | None) -> Matrix2:
    """A symmetric PSD 2x2 matrix; with `epsilon`, also PD once epsilon*I is added."""
    cov = _matrix2(key, value)
    if cov[0][1] != cov[1][0]:
        _fail(key, [list(r) for r in cov], "must be symmetric")
    if cov[0][0] < 0 or cov[1][1] < 0 or cov[0][0] * cov[1][1] - cov[0][1] ** 2 < 0:
        _fail(key, [list(r) for r in cov], "must be positive semi-definite (a sample covariance)")
    if epsilon is None:
        return cov
    m00, m11 = cov[0][0] + epsilon, cov[1][1] + epsilon
    if not (m00 > 0 and m00 * m11 - cov[0][1] ** 2 > 0):
        _fail(key, [list(r) for r in cov],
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
        _check_number("colour.components.weight", self.weight, lo=0, hi=1, lo_open=True)
        object.__setattr__(self, "weight", float(self.weight))
        try:
            mean = tuple(float(x) for x in self.mean)
        except (TypeError, ValueError):
            mean = ()
        if len(mean) != 2 or not all(math.isfinite(x) for x in mean):
            _fail("colour.components.mean", self.mean, "must be two finite numbers [a, b]")
        object.__setattr__(self, "mean", mean)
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
        _check_number("colour.background.weight", self.weight, lo=0)
        object.__setattr__(self, "weight", float(self.weight))
        object.__setattr__(self, "components", tuple(self.components))
        if not 1 <= len(self.components) <= MAX_BACKGROUND_COMPONENTS:
            _fail("colour.background.components", len(self.components),
                  f"must hold 1 to {MAX_BACKGROUND_COMPONENTS} components")
        _check_number("colour.background.n_samples", self.n_samples, lo=0, integer=True)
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
    """

    mean: tuple[float, float]
    covariance: Matrix2
    epsilon: float = 0.2
    n_samples: int = 0
    sources: tuple[Source, ...] = ()
    model: str = "gaussian"
    components: tuple[Component, ...] = ()
    background: Background | None = None

    def __post_init__(self) -> None:
        try:
            mean = tuple(float(x) for x in self.mean)
        except (TypeError, ValueError):
            mean = ()
        if len(mean) != 2 or not all(math.isfinite(x) for x in mean):
            _fail("colour.mean", self.mean, "must be two finite numbers [a, b]")
        object.__setattr__(self, "mean", mean)
        cov = _matrix2("colour.covariance", self.covariance)
        object.__setattr__(self, "covariance", cov)
        if cov[0][1] != cov[1][0]:
            _fail("colour.covariance", [list(r) for r in cov], "must be symmetric")
        if cov[0][0] < 0 or cov[1][1] < 0 or cov[0][0] * cov[1][1] - cov[0][1] ** 2 < 0:
            _fail("colour.covariance", [list(r) for r in cov],
                  "must be positive semi-definite (a sample covariance)")
        _check_number("colour.epsilon", self.epsilon, lo=0)
        object.__setattr__(self, "epsilon", float(self.epsilon))
        m = self.model_covariance
        if not (m[0][0] > 0 and m[0][0] * m[1][1] - m[0][1] ** 2 > 0):
            _fail("colour.covariance", [list(r) for r in cov],
                  f"covariance + epsilon*I must be positive definite (epsilon = {self.epsilon})")
        _check_number("colour.n_samples", self.n_samples, lo=0, integer=True)
        object.__setattr__(self, "sources", tuple(self.sources))
        if self.model not in COLOUR_MODELS:
            _fail("colour.model", self.model, f"must be one of {', '.join(COLOUR_MODELS)}")
        object.__setattr__(self, "components", tuple(self.components))
        if self.model == "gaussian" and self.components:
            _fail("colour.components", len(self.components),
                  'only a model = "mixture" has components (the gaussian is mean/covariance)')
        if self.model == "mixture" and not 1 <= len(self.components) <= MAX_COMPONENTS:
            _fail("colour.components", len(self.components),
                  f'model = "mixture" needs 1 to {MAX_COMPONENTS} [[colour.components]]')
        n_bg = len(self.background.components) if self.background is not None else 0
        if max(1, len(self.components)) + n_bg > MAX_TOTAL_COMPONENTS:
            _fail("colour.background.components", n_bg,
                  f"colour and background components together must be at most "
                  f"{MAX_TOTAL_COMPONENTS} (the camera's per-cell cost); this model has "
                  f"{max(1, len(self.components))} colour components")
        for comp in self.components + (self.background.components if self.background else ()):
            _check_covariance("colour.components.covariance", comp.covariance, self.epsilon)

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
        """P = (covariance + epsilon * I)^-1, the matrix the camera script stores."""
        return inverse2(self.model_covariance)


@dataclass(frozen=True)
class Gains:
    """``[camera.gains]``: GC2145 register values read by `balloon gains`, to lock on the camera.

    Exposure is in lines (13 bits, page 0 registers 0x03/0x04); the rest are 8-bit
    registers: global gain 0xb0, pre/post gain 0xb1/0xb2, R/G/B gains 0xb3/0xb4/0xb5
    (page 0), saturation 0xd0, Cb/Cr saturation 0xd1/0xd2, contrast 0xd3 and luma
    offset 0xd5 (page 2).
    """

    exposure: int
    global_gain: int
    pre_gain: int
    post_gain: int
    r_gain: int
    g_gain: int
    b_gain: int
    saturation: int
    saturation_cb: int
    saturation_cr: int
    contrast: int
    luma_offset: int

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            hi = 0x1FFF if f.name == "exposure" else 0xFF
            _check_number(f"camera.gains.{f.name}", getattr(self, f.name), lo=0, hi=hi,
                          integer=True)


@dataclass(frozen=True)
class Camera:
    """``[camera]``: the board and how its sensor is set up."""

    board: str = "nicla-vision"
    framesize: str = "HQVGA"
    fov_wide: bool = True
    gains: Gains | None = None

    def __post_init__(self) -> None:
        if self.board not in BOARDS:
            _fail("camera.board", self.board, f"must be one of {', '.join(BOARDS)}")
        if self.framesize not in FRAMESIZES:
            _fail("camera.framesize", self.framesize,
                  "must be one of " + ", ".join(f"{k} ({w}x{h})" for k, (w, h) in
                                                FRAMESIZES.items()))
        _check_bool("camera.fov_wide", self.fov_wide)

    @property
    def resolution_wh(self) -> tuple[int, int]:
        """(width, height) in pixels."""
        return FRAMESIZES[self.framesize]


@dataclass(frozen=True)
class Detector:
    """``[detector]``: the per-frame detection parameters (seed defaults)."""

    grid_rows: int = 12
    grid_cols: int = 18
    sensitivity: float = 2.7
    threshold_factor: float = 0.35
    decay: float = 0.7
    close: int = 2
    open: int = 2
    pixels_threshold: int = 50
    area_threshold: int = 50
    merge: bool = True
    margin: int = 0
    aspect_min: float = 0.5
    aspect_max: float = 2.0
    solidity_min: float = 0.4
    #: OpenMV elongation is 1 - roundness, in [0, 1]. 0.8 keeps every balloon blob on the
    #: labelled Nicla frames (they reach 0.78) and rejects strips more elongated than any solid
    #: shape the aspect limits admit. The seed's 2.0 (never rejects) needs legacy = true.
    elongation_max: float = 0.8
    near_radius: float = 20.0
    near_boost: float = 1.8
    lock_boost: bool = True
    #: The second stage (0 = off, the seed's behaviour): the chosen blob's bounding box must
    #: hold a pixel of L >= highlight_min (``get_statistics(roi=box).l_max()``), the specular
    #: highlight every foil balloon shows and a wall, floor or curtain patch of the same
    #: colour lacks. Ignored under legacy = true. It pays off with a colour model that
    #: takes in the lit foil (fitted from labelled frames, with a background): profiles/
    #: green.toml uses 85. With the seed's samples of shaded foil only, the blobs it finds
    #: often hold no highlight (README, "Results on real Nicla Vision frames").
    highlight_min: int = 0

    def __post_init__(self) -> None:
        n = _check_number
        n("detector.grid_rows", self.grid_rows, lo=1, hi=240, integer=True)
        n("detector.grid_cols", self.grid_cols, lo=1, hi=320, integer=True)
        n("detector.sensitivity", self.sensitivity, lo=0, lo_open=True)
        n("detector.threshold_factor", self.threshold_factor, lo=0, lo_open=True)
        if self.threshold >= 1:
            _fail("detector.threshold_factor", self.threshold_factor,
                  f"threshold_factor / sensitivity must be < 1 (confidence never exceeds 1), "
                  f"got {self.threshold:.3g}")
        n("detector.decay", self.decay, lo=0, hi=1)
        n("detector.close", self.close, lo=0, hi=16, integer=True)
        n("detector.open", self.open, lo=0, hi=16, integer=True)
        n("detector.pixels_threshold", self.pixels_threshold, lo=0, integer=True)
        n("detector.area_threshold", self.area_threshold, lo=0, integer=True)
        _check_bool("detector.merge", self.merge)
        n("detector.margin", self.margin, lo=0, integer=True)
        n("detector.aspect_min", self.aspect_min, lo=0)
        n("detector.aspect_max", self.aspect_max, lo=0)
        if self.aspect_min > self.aspect_max:
            _fail("detector.aspect_min", self.aspect_min,
                  f"must not exceed aspect_max ({self.aspect_max})")
        n("detector.solidity_min", self.solidity_min, lo=0, hi=1)
        n("detector.elongation_max", self.elongation_max, lo=0, hi=LEGACY_ELONGATION_MAX)
        n("detector.near_radius", self.near_radius, lo=0)
        n("detector.near_boost", self.near_boost, lo=0)
        _check_bool("detector.lock_boost", self.lock_boost)
        n("detector.highlight_min", self.highlight_min, lo=0, hi=100, integer=True)

    @property
    def threshold(self) -> float:
        """T = threshold_factor / sensitivity: a cell counts when its confidence exceeds T."""
        return self.threshold_factor / self.sensitivity


@dataclass(frozen=True)
class Tracker:
    """``[tracker]``: the constant-velocity Kalman tracker (seed defaults)."""

    dt: float = 0.025
    q: float = 3.0
    r: float = 10.0
    vel_alpha: float = 0.6
    vel_decay: float = 0.98
    pos_smooth_alpha: float = 0.8
    max_cov_trace: float = 400.0

    def __post_init__(self) -> None:
        n = _check_number
        n("tracker.dt", self.dt, lo=0, lo_open=True)
        n("tracker.q", self.q, lo=0)
        n("tracker.r", self.r, lo=0, lo_open=True)
        n("tracker.vel_alpha", self.vel_alpha, lo=0, hi=1)
        n("tracker.vel_decay", self.vel_decay, lo=0, hi=1)
        n("tracker.pos_smooth_alpha", self.pos_smooth_alpha, lo=0, hi=1)
        n("tracker.max_cov_trace", self.max_cov_trace, lo=0, lo_open=True)


@dataclass(frozen=True)
class Profile:
    """A whole profile. Build one with :meth:`new`, :func:`load` or :func:`from_dict`."""

    profile: ProfileInfo
    colour: Colour | None = None
    camera: Camera = field(default_factory=Camera)
    detector: Detector = field(default_factory=Detector)
    tracker: Tracker = field(default_factory=Tracker)

    def __post_init__(self) -> None:
        w, h = self.camera.resolution_wh
        d = self.detector
        if d.elongation_max > 1 and not self.profile.legacy:
            _fail("detector.elongation_max", d.elongation_max,
                  "OpenMV elongation is in [0, 1], so a limit above 1 rejects nothing; use a "
                  "value in [0, 1] (default 0.8), or legacy = true for the seed's 2.0")
        if d.grid_cols > w or d.grid_rows > h:
            _fail("detector.grid_cols" if d.grid_cols > w else "detector.grid_rows",
                  d.grid_cols if d.grid_cols > w else d.grid_rows,
                  f"the {d.grid_rows}x{d.grid_cols} grid does not fit the "
                  f"{self.camera.framesize} frame ({w}x{h}): cells must be at least 1 pixel")

    @classmethod
    def new(cls, name: str, *, legacy: bool = False) -> Profile:
        """A profile with the seed's defaults and no colour model yet.

        With `legacy`, the detector also keeps the seed's ineffective elongation limit 2.0.
        """
        detector = Detector(elongation_max=LEGACY_ELONGATION_MAX) if legacy else Detector()
        return cls(profile=ProfileInfo(name=name, legacy=legacy), detector=detector)

    @property
    def name(self) -> str:
        return self.profile.name

    def renamed(self, name: str) -> Profile:
        """The same profile under another name."""
        return dataclasses.replace(self, profile=dataclasses.replace(self.profile, name=name))

    def with_colour(self, colour: Colour) -> Profile:
        """The same profile with ``[colour]`` replaced; every other section is kept."""
        return dataclasses.replace(self, colour=colour)

    def with_gains(self, gains: Gains) -> Profile:
        """The same profile with ``[camera.gains]`` replaced."""
        return dataclasses.replace(self, camera=dataclasses.replace(self.camera, gains=gains))

    def require_colour(self) -> Colour:
        """The colour model, or a ProfileError telling the user to run `balloon fit`."""
        if self.colour is None:
            raise ProfileError(f"profile {self.name!r} has no [colour] model",
                               hint=f"run: balloon fit SAMPLES.csv -o {self.name}")
        return self.colour


# --------------------------------------------------------------------------- TOML mapping

_SECTIONS = {"profile": ProfileInfo, "colour": Colour, "camera": Camera, "detector": Detector,
             "tracker": Tracker}


def _build(cls: type, section: str, table: Any) -> Any:
    if not isinstance(table, dict):
        _fail(section, table, "must be a table")
    names = [f.name for f in dataclasses.fields(cls)]
    unknown = sorted(set(table) - set(names) - ({"precision"} if cls is Colour else set()))
    if unknown:
        raise ProfileError(f"unknown key {section}.{unknown[0]}",
                           hint="valid keys: " + ", ".join(names))
    kwargs = dict(table)
    if cls is Colour:
        kwargs.pop("precision", None)  # derived; always recomputed from covariance + epsilon
        missing = [k for k in ("mean", "covariance") if k not in kwargs]
        if missing:
            raise ProfileError(f"missing key colour.{missing[0]}",
                               hint="refit the colour model with balloon fit")
        sources = kwargs.get("sources", [])
        if not isinstance(sources, list) or not all(isinstance(s, dict) for s in sources):
            _fail("colour.sources", sources, "must be an array of {file, sha256} tables")
        kwargs["sources"] = tuple(_build(Source, "colour.sources", s) for s in sources)
        kwargs["mean"] = tuple(kwargs["mean"]) if isinstance(kwargs["mean"], list) else \
            kwargs["mean"]
        kwargs["components"] = _build_components("colour.components",
                                                 kwargs.get("components", []))
        if "background" in kwargs:
            kwargs["background"] = _build(Background, "colour.background", kwargs["background"])
    if cls is Background:
        if "components" not in kwargs:
            raise ProfileError("missing key colour.background.components",
                               hint="refit with balloon fit ... --background FILE")
        kwargs["components"] = _build_components("colour.background.components",
                                                 kwargs["components"])
        sources = kwargs.get("sources", [])
        if not isinstance(sources, list) or not all(isinstance(s, dict) for s in sources):
            _fail("colour.background.sources", sources,
                  "must be an array of {file, sha256} tables")
        kwargs["sources"] = tuple(_build(Source, "colour.background.sources", s)
                                  for s in sources)
    if cls is Component:
        for k in ("weight", "mean", "covariance"):
            if k not in kwargs:
                raise ProfileError(f"missing key {section}.{k}",
                                   hint="each component needs weight, mean and covariance")
    if cls is Camera and "gains" in kwargs:
        kwargs["gains"] = _build(Gains, "camera.gains", kwargs["gains"])
    if cls is ProfileInfo and "name" not in kwargs:
        raise ProfileError("missing key profile.name", hint="add name = \"...\" under [profile]")
    try:
        return cls(**kwargs)
    except TypeError as exc:  # a required field is missing
        raise ProfileError(f"section [{section}] is incomplete: {exc}") from None


def _build_components(section: str, value: Any) -> tuple[Component, ...]:
    if not isinstance(value, list) or not all(isinstance(c, dict) for c in value):
        _fail(section, value, "must be an array of {weight, mean, covariance} tables")
    return tuple(_build(Component, section, c) for c in value)


def _component_dict(c: Component) -> dict[str, Any]:
    return {"weight": c.weight, "mean": list(c.mean),
            "covariance": [list(r) for r in c.covariance]}


def from_dict(data: dict[str, Any]) -> Profile:
    """Build and validate a profile from parsed TOML.

    Raises:
        ProfileError: naming the key, the bad value and what is allowed.
    """
    unknown = sorted(set(data) - set(_SECTIONS))
    if unknown:
        raise ProfileError(f"unknown section [{unknown[0]}]",
                           hint="valid sections: " + ", ".join(_SECTIONS))
    if "profile" not in data:
        raise ProfileError("missing section [profile]", hint="add [profile] with name = \"...\"")
    info = data["profile"]
    if isinstance(info, dict) and isinstance(info.get("schema_version"), int) \
            and info["schema_version"] > SCHEMA_VERSION:
        raise ProfileError(
            f"profile.schema_version = {info['schema_version']} is newer than this balloon "
            f"understands ({SCHEMA_VERSION})", hint="upgrade balloon")
    parts = {name: _build(cls, name, data[name]) for name, cls in _SECTIONS.items()
             if name in data}
    return Profile(**parts)


def to_dict(p: Profile) -> dict[str, Any]:
    """Plain-data form of a profile (what :func:`dump` writes and ``--json`` shows)."""
    out: dict[str, Any] = {"profile": dataclasses.asdict(p.profile)}
    if p.colour is not None:
        c = p.colour
        out["colour"] = {
            "model": c.model,
            "mean": list(c.mean),
            "covariance": [list(r) for r in c.covariance],
            "epsilon": c.epsilon,
            "precision": [list(r) for r in c.precision],
            "n_samples": c.n_samples,
        }
        if c.sources:
            out["colour"]["sources"] = [dataclasses.asdict(s) for s in c.sources]
        if c.components:
            out["colour"]["components"] = [_component_dict(k) for k in c.components]
        if c.background is not None:
            bg = c.background
            out["colour"]["background"] = {
                "weight": bg.weight, "n_samples": bg.n_samples,
                "components": [_component_dict(k) for k in bg.components]}
            if bg.sources:
                out["colour"]["background"]["sources"] = [dataclasses.asdict(s)
                                                          for s in bg.sources]
    cam = {k: v for k, v in dataclasses.asdict(p.camera).items() if k != "gains"}
    if p.camera.gains is not None:
        cam["gains"] = dataclasses.asdict(p.camera.gains)
    out["camera"] = cam
    out["detector"] = dataclasses.asdict(p.detector)
    out["tracker"] = dataclasses.asdict(p.tracker)
    return out


_COMMENTS = {
    "profile": "legacy = true reproduces the seed's quirks exactly; false fixes them.",
    "colour": "2-D Gaussian in LAB A/B. precision = inv(covariance + epsilon*I) is derived: "
              "it is recomputed on load.",
    "camera": "framesize: HQVGA (240x160) or QVGA (320x240).",
    "detector": "A cell counts when its confidence > threshold_factor / sensitivity.",
    "tracker": "Constant-velocity Kalman filter, state [x, y, vx, vy].",
}


def _aot(rows: list[dict[str, Any]]) -> Any:
    import tomlkit  # only to write (it keeps comments); reading uses tomllib

    aot = tomlkit.aot()
    for row in rows:
        aot.append(tomlkit.item(row))
    return aot


def dumps(p: Profile) -> str:
    """Render a profile as TOML text."""
    import tomlkit  # only to write (it keeps comments); reading uses tomllib

    doc = tomlkit.document()
    doc.add(tomlkit.comment(f"balloon profile {p.name!r}; edit with care, or let balloon write it."))
    for section, table in to_dict(p).items():
        t = tomlkit.table()
        t.add(tomlkit.comment(_COMMENTS[section]))
        for key, value in table.items():
            if key in ("sources", "components"):
                t.add(key, _aot(value))
            elif key == "background":
                b = tomlkit.table()
                for bk, bv in value.items():
                    b.add(bk, _aot(bv) if bk in ("sources", "components") else bv)
                t.add(key, b)
            elif key == "gains":
                g = tomlkit.table()
                for gk, gv in value.items():
                    g.add(gk, gv)
                t.add(key, g)
            else:
                t.add(key, value)
        doc.add(section, t)
    return tomlkit.dumps(doc)


def loads(text: str, *, origin: str = "<string>") -> Profile:
    """Parse and validate TOML text.

    Raises:
        ProfileError: on a TOML syntax error (with line and column) or a validation failure.
    """
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ProfileError(f"{origin}: not valid TOML: {exc}") from None
    try:
        return from_dict(data)
    except ProfileError as exc:
        raise ProfileError(f"{origin}: {exc.message}", hint=exc.hint) from None


def load(path: str | os.PathLike[str]) -> Profile:
    """Read and validate a profile file."""
    path = Path(path)
    try:
        raw = path.read_bytes()
    except FileNotFoundError:
        raise ProfileError(f"profile {path} not found",
                           hint="create one with: balloon fit SAMPLES.csv -o NAME") from None
    except OSError as exc:
        raise ProfileError(f"cannot read profile {path}: {exc.strerror or exc}") from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ProfileError(f"{path}: not UTF-8 text (byte {exc.start})") from None
    return loads(text, origin=str(path))


def dump(p: Profile, path: str | os.PathLike[str]) -> None:
    """Write a profile atomically: a failed write never damages an existing file."""
    atomic_write_text(path, dumps(p))


# --------------------------------------------------------------------------- names and paths

def profiles_dir() -> Path:
    """Where ``--profile NAME`` looks first: ``./profiles``."""
    return Path.cwd() / "profiles"


def resolve(name_or_path: str | os.PathLike[str], *, for_writing: bool = False) -> Path:
    """Map ``--profile`` to a file.

    ``green`` means ``./profiles/green.toml``; anything with a path separator or a
    ``.toml`` suffix is a path. When reading, a bare name missing from ``./profiles``
    falls back to the example profiles shipped with balloon.
    """
    text = os.fspath(name_or_path)
    if not text:
        raise ProfileError("empty profile name", hint="pass --profile NAME or a path to a .toml")
    if os.sep in text or (os.altsep and os.altsep in text) or text.endswith(".toml"):
        return Path(text)
    local = profiles_dir() / f"{text}.toml"
    if for_writing or local.exists():
        return local
    from balloon_cli.resources import example_profiles

    shipped = example_profiles()
    if text in shipped:
        return shipped[text]
    known = sorted({p.stem for p in profiles_dir().glob("*.toml")} | set(shipped))
    raise ProfileError(f"profile {text!r} not found in {profiles_dir()}",
                       hint="known profiles: " + (", ".join(known) if known else "none") +
                            "; create one with: balloon fit SAMPLES.csv -o " + text)


def load_named(name_or_path: str | os.PathLike[str]) -> Profile:
    """:func:`resolve` then :func:`load`."""
    return load(resolve(name_or_path))


def replace_section_text(text: str, p: Profile, section: str, *, origin: str = "<string>") -> str:
    """Replace one section of an existing profile's TOML text, keeping the rest as written.

    Comments and layout of the other sections survive (tomlkit edits the document in place).
    The result is validated before it is returned.

    Args:
        text: the existing profile's TOML.
        p: a profile holding the new value of `section`.
        section: the section to replace, e.g. ``colour``.
    """
    import tomlkit  # only to write (it keeps comments); reading uses tomllib

    if section not in _SECTIONS:
        raise ValueError(f"unknown section {section!r}")
    try:
        doc = tomlkit.parse(text)
    except Exception as exc:  # tomlkit raises its own ParseError subclasses
        raise ProfileError(f"{origin}: not valid TOML: {exc}") from None
    fresh = tomlkit.parse(dumps(p))
    if section in fresh:
        doc[section] = fresh[section]
    elif section in doc:
        del doc[section]
    out = tomlkit.dumps(doc)
    loads(out, origin=origin)
    return out
