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
import logging
import math
import os
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any


from balloon_cli import boards as _boards
from balloon_cli.errors import ProfileError
from balloon_cli.fsio import atomic_write_text

log = logging.getLogger(__name__)

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

SCHEMA_VERSION = 1

#: Frame sizes the detector supports: name -> (width, height).
FRAMESIZES: dict[str, tuple[int, int]] = {"HQVGA": (240, 160), "QVGA": (320, 240)}
BOARDS = tuple(_boards.BOARDS)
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
#: The most colour targets one profile holds (the packet's target id is one byte; main.py
#: keeps every target's parameters in memory and the robot switches between them).
MAX_TARGETS = 8
#: Every UART bus of a known board (the profile checks the bus against its own board).
UART_BUSES = tuple(sorted({n for b in _boards.BOARDS.values() for n in b.uart_buses}))
UART_BAUDS = (9600, 19200, 38400, 57600, 115200, 230400, 460800, 921600)
#: ``binary``: the fixed-size packet of :mod:`balloon_cli.link`; ``line``: the USB text line.
UART_FORMATS = ("binary", "line")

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
        given_precision: a precision matrix P used as written instead of the derived
            inv(covariance + epsilon*I) (``precision_given = true`` in the file): what
            ``balloon profile import`` stores from a script that holds only P. Plain
            gaussian models only; covariance is then inv(P), for plots and checks.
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
        if self.given_precision is not None:
            given = _matrix2("colour.precision", self.given_precision)
            if given[0][1] != given[1][0] or not (
                    given[0][0] > 0 and given[0][0] * given[1][1] - given[0][1] ** 2 > 0):
                _fail("colour.precision", [list(r) for r in given],
                      "must be symmetric positive definite (an inverse covariance)")
            if not self.is_plain_gaussian:
                _fail("colour.precision_given", True,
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
        p = _matrix2("colour.precision", precision)
        cov = inverse2(p)
        cov = (cov[0], (cov[0][1], cov[1][1]))  # exactly symmetric
        return cls(mean=mean, covariance=cov, epsilon=0.0, given_precision=p, **kwargs)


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

    @property
    def board_info(self) -> _boards.Board:
        """The :class:`balloon_cli.boards.Board` that ``board`` names."""
        return _boards.get_board(self.board)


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


def _check_target_name(name: Any) -> None:
    if not (isinstance(name, str) and 1 <= len(name) <= 32 and name[0].isalnum()
            and all(c.isalnum() or c in "-_" for c in name) and name.isascii()):
        _fail("colour.targets", name, "a target name is 1-32 ASCII letters, digits, - or _, "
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
        _check_target_name(self.name)
        if not isinstance(self.colour, Colour):
            _fail(f"colour.targets.{self.name}", self.colour, "must be a colour model")


@dataclass(frozen=True)
class Uart:
    """``[output.uart]``: the wire to the robot's flight controller.

    Attributes:
        bus: the UART (the Nicla Vision's header has only UART4).
        baud: the line rate; 8N1, no flow control.
        format: ``binary`` (the 24-byte packet of :mod:`balloon_cli.link`, default) or
            ``line`` (the same checked text line as USB).
    """

    bus: int = 4
    baud: int = 115200
    format: str = "binary"

    def __post_init__(self) -> None:
        if isinstance(self.bus, bool) or self.bus not in UART_BUSES:
            _fail("output.uart.bus", self.bus,
                  "must be " + " or ".join(map(str, UART_BUSES)) + " (the Nicla Vision's UART)")
        if isinstance(self.baud, bool) or self.baud not in UART_BAUDS:
            _fail("output.uart.baud", self.baud, "must be one of " + ", ".join(map(str, UART_BAUDS)))
        if self.format not in UART_FORMATS:
            _fail("output.uart.format", self.format, "must be one of " + ", ".join(UART_FORMATS))


@dataclass(frozen=True)
class Output:
    """``[output]``: where main.py sends its per-frame result.

    Attributes:
        usb: the text line over USB (``balloon monitor``), default true.
        uart: the robot link (``[output.uart]``), or None (default: no UART).
    """

    usb: bool = True
    uart: Uart | None = None

    def __post_init__(self) -> None:
        _check_bool("output.usb", self.usb)
        if not self.usb and self.uart is None:
            _fail("output.usb", self.usb,
                  "with usb = false main.py must send somewhere: add [output.uart]")


@dataclass(frozen=True)
class Profile:
    """A whole profile. Build one with :meth:`new`, :func:`load` or :func:`from_dict`.

    Attributes:
        targets: the colour targets (none until `balloon fit` has run); see :class:`Target`.
        active: the index of the target main.py starts with and `balloon eval` scores by
            default.
    """

    profile: ProfileInfo
    targets: tuple[Target, ...] = ()
    camera: Camera = field(default_factory=Camera)
    detector: Detector = field(default_factory=Detector)
    tracker: Tracker = field(default_factory=Tracker)
    output: Output = field(default_factory=Output)
    active: int = 0

    def __post_init__(self) -> None:
        object.__setattr__(self, "targets", tuple(self.targets))
        if len(self.targets) > MAX_TARGETS:
            _fail("colour.targets", len(self.targets), f"at most {MAX_TARGETS} targets")
        names = [t.name for t in self.targets]
        if len(set(names)) != len(names):
            _fail("colour.targets", names, "target names must be unique")
        if isinstance(self.active, bool) or not isinstance(self.active, int) or not (
                0 <= self.active < max(1, len(self.targets))):
            _fail("colour.active", self.active, "must name one of the targets: "
                  + (", ".join(names) or "(none)"))
        uart = self.output.uart
        if uart is not None and uart.bus not in self.camera.board_info.uart_buses:
            _fail("output.uart.bus", uart.bus, f"the {self.camera.board_info.title} has UART "
                  + " or ".join(map(str, self.camera.board_info.uart_buses)))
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

    @property
    def colour(self) -> Colour | None:
        """The active target's colour model (None before `balloon fit`)."""
        return self.targets[self.active].colour if self.targets else None

    @property
    def target_names(self) -> tuple[str, ...]:
        return tuple(t.name for t in self.targets)

    @property
    def active_name(self) -> str | None:
        return self.targets[self.active].name if self.targets else None

    def target_index(self, name: str | int | None) -> int:
        """The id of target `name` (None: the active one); a ProfileError names the choices."""
        if name is None:
            return self.active
        if isinstance(name, int) and not isinstance(name, bool) and 0 <= name < len(self.targets):
            return name
        for i, t in enumerate(self.targets):
            if t.name == name:
                return i
        raise ProfileError(f"profile {self.name!r} has no target {name!r}",
                           hint="its targets: " + (", ".join(self.target_names) or
                                                   "none yet (run balloon fit)"))

    def with_active(self, name: str | int) -> Profile:
        """The same profile starting with (and scoring) target `name`."""
        return dataclasses.replace(self, active=self.target_index(name))

    def renamed(self, name: str) -> Profile:
        """The same profile under another name (a lone target named after it follows)."""
        targets = self.targets
        if len(targets) == 1 and targets[0].name == self.name:
            try:
                targets = (Target(name, targets[0].colour),)
            except ProfileError:
                pass  # a profile name that is not a valid target name: keep the target's
        return dataclasses.replace(self, profile=dataclasses.replace(self.profile, name=name),
                                   targets=targets)

    def with_colour(self, colour: Colour, target: str | None = None) -> Profile:
        """The same profile with one target's colour model replaced or added.

        Args:
            colour: the new model.
            target: the target's name; None replaces the active target (or, in a profile
                without targets, adds one named after the profile). A new name is appended.
        """
        targets = list(self.targets)
        if target is None:
            if targets:
                targets[self.active] = Target(targets[self.active].name, colour)
            else:
                targets.append(Target(_default_target_name(self.name), colour))
            return dataclasses.replace(self, targets=tuple(targets))
        for i, t in enumerate(targets):
            if t.name == target:
                targets[i] = Target(target, colour)
                break
        else:
            targets.append(Target(target, colour))
        return dataclasses.replace(self, targets=tuple(targets))

    def with_gains(self, gains: Gains) -> Profile:
        """The same profile with ``[camera.gains]`` replaced."""
        return dataclasses.replace(self, camera=dataclasses.replace(self.camera, gains=gains))

    def require_colour(self, target: str | int | None = None) -> Colour:
        """The colour model of `target` (None: the active one), or a ProfileError telling
        the user to run `balloon fit`."""
        if not self.targets:
            raise ProfileError(f"profile {self.name!r} has no [colour] model",
                               hint=f"run: balloon fit SAMPLES.csv -o {self.name}")
        return self.targets[self.target_index(target)].colour


def _default_target_name(profile_name: str) -> str:
    """The name a profile's first target gets: the profile's, when it is a valid one."""
    try:
        _check_target_name(profile_name)
        return profile_name
    except ProfileError:
        return "target"


# --------------------------------------------------------------------------- TOML mapping

_SECTIONS = {"profile": ProfileInfo, "colour": Colour, "camera": Camera, "detector": Detector,
             "tracker": Tracker, "output": Output}


def _build(cls: type, section: str, table: Any) -> Any:
    if not isinstance(table, dict):
        _fail(section, table, "must be a table")
    names = [f.name for f in dataclasses.fields(cls)]
    if cls is Colour:
        names = [n for n in names if n != "given_precision"] + ["precision", "precision_given"]
    unknown = sorted(set(table) - set(names))
    if unknown:
        raise ProfileError(f"unknown key {section}.{unknown[0]}",
                           hint="valid keys: " + ", ".join(names))
    kwargs = dict(table)
    if cls is Colour:
        # precision is derived (recomputed from covariance + epsilon), unless precision_given
        given = kwargs.pop("precision_given", False)
        precision = kwargs.pop("precision", None)
        _check_bool("colour.precision_given", given)
        if given:
            if precision is None:
                raise ProfileError("missing key colour.precision",
                                   hint="precision_given = true needs precision = [[..], [..]]")
            kwargs["given_precision"] = _matrix2("colour.precision", precision)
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
    if cls is Output and "uart" in kwargs:
        kwargs["uart"] = _build(Uart, "output.uart", kwargs["uart"])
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
             if name in data and name != "colour"}
    info = parts["profile"]
    if "colour" in data:
        parts["targets"], parts["active"] = _build_targets(data["colour"], info.name)
    return Profile(**parts)


def _build_targets(table: Any, profile_name: str) -> tuple[tuple[Target, ...], int]:
    """``[colour]``: one model (a target named after the profile), or ``active`` and
    ``[colour.targets.NAME]`` tables."""
    if not isinstance(table, dict):
        _fail("colour", table, "must be a table")
    if "targets" not in table:
        if "active" in table:
            raise ProfileError("colour.active needs [colour.targets.NAME] tables",
                               hint="a profile with one model keeps it in [colour] itself")
        return (Target(_default_target_name(profile_name), _build(Colour, "colour", table)),), 0
    extra = sorted(set(table) - {"targets", "active"})
    if extra:
        raise ProfileError(f"unknown key colour.{extra[0]} beside [colour.targets]",
                           hint="with several targets [colour] holds only active = \"NAME\"; "
                                "each model is a [colour.targets.NAME] table")
    named = table["targets"]
    if not isinstance(named, dict) or not named:
        _fail("colour.targets", named, "must hold one [colour.targets.NAME] table per target")
    targets = []
    for name, model in named.items():
        _check_target_name(name)
        targets.append(Target(name, _build(Colour, f"colour.targets.{name}", model)))
    active = table.get("active", targets[0].name)
    index = [t.name for t in targets].index(active) if active in named else -1
    if index < 0:
        _fail("colour.active", active, "must name one of the targets: "
              + ", ".join(t.name for t in targets))
    return tuple(targets), index


def to_dict(p: Profile) -> dict[str, Any]:
    """Plain-data form of a profile (what :func:`dump` writes and ``--json`` shows)."""
    out: dict[str, Any] = {"profile": dataclasses.asdict(p.profile)}
    if p.targets:
        if len(p.targets) == 1 and p.targets[0].name == _default_target_name(p.name):
            out["colour"] = _colour_dict(p.targets[0].colour)
        else:
            out["colour"] = {"active": p.active_name,
                             "targets": {t.name: _colour_dict(t.colour) for t in p.targets}}
    cam = {k: v for k, v in dataclasses.asdict(p.camera).items() if k != "gains"}
    if p.camera.gains is not None:
        cam["gains"] = dataclasses.asdict(p.camera.gains)
    out["camera"] = cam
    out["detector"] = dataclasses.asdict(p.detector)
    out["tracker"] = dataclasses.asdict(p.tracker)
    if p.output != Output():  # the default (USB only) is not written, so old files stay as they are
        out["output"] = {"usb": p.output.usb}
        if p.output.uart is not None:
            out["output"]["uart"] = dataclasses.asdict(p.output.uart)
    return out


def _colour_dict(c: Colour) -> dict[str, Any]:
    out: dict[str, Any] = {
        "model": c.model,
        "mean": list(c.mean),
        "covariance": [list(r) for r in c.covariance],
        "epsilon": c.epsilon,
        "precision": [list(r) for r in c.precision],
        "n_samples": c.n_samples,
    }
    if c.given_precision is not None:
        out["precision_given"] = True
    if c.sources:
        out["sources"] = [dataclasses.asdict(s) for s in c.sources]
    if c.components:
        out["components"] = [_component_dict(k) for k in c.components]
    if c.background is not None:
        bg = c.background
        out["background"] = {"weight": bg.weight, "n_samples": bg.n_samples,
                             "components": [_component_dict(k) for k in bg.components]}
        if bg.sources:
            out["background"]["sources"] = [dataclasses.asdict(s) for s in bg.sources]
    return out


_COMMENTS = {
    "profile": "legacy = true reproduces the seed's quirks exactly; false fixes them.",
    "colour": "2-D Gaussian in LAB A/B. precision = inv(covariance + epsilon*I) is derived: "
              "it is recomputed on load.",
    "colour-given": "2-D Gaussian in LAB A/B. precision_given = true: precision is used as "
                    "written (covariance = inv(precision), for plots).",
    "camera": "framesize: HQVGA (240x160) or QVGA (320x240).",
    "detector": "A cell counts when its confidence > threshold_factor / sensitivity.",
    "tracker": "Constant-velocity Kalman filter, state [x, y, vx, vy].",
    "output": "usb: the text line for balloon monitor; [output.uart]: the robot link "
              "(README, 'The robot link').",
}


def _aot(rows: list[dict[str, Any]]) -> Any:
    import tomlkit  # only to write (it keeps comments); reading uses tomllib

    aot = tomlkit.aot()
    for row in rows:
        aot.append(tomlkit.item(row))
    return aot


def _toml_table(table: dict[str, Any], comment: str | None = None) -> Any:
    """A tomlkit table: nested dicts become sub-tables, lists of dicts arrays of tables."""
    import tomlkit  # only to write (it keeps comments); reading uses tomllib

    t = tomlkit.table()
    if comment:
        t.add(tomlkit.comment(comment))
    for key, value in table.items():
        if isinstance(value, dict):
            t.add(key, _toml_table(value))
        elif isinstance(value, list) and value and all(isinstance(v, dict) for v in value):
            t.add(key, _aot(value))
        else:
            t.add(key, value)
    return t


def dumps(p: Profile) -> str:
    """Render a profile as TOML text."""
    import tomlkit  # only to write (it keeps comments); reading uses tomllib

    doc = tomlkit.document()
    doc.add(tomlkit.comment(f"balloon profile {p.name!r}; edit with care, or let balloon write it."))
    given = any(t.colour.given_precision is not None for t in p.targets)
    for section, table in to_dict(p).items():
        key = "colour-given" if section == "colour" and given else section
        doc.add(section, _toml_table(table, _COMMENTS[key]))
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
        log.info("profile %r is %s", text, local)
        return local
    from balloon_cli.resources import example_profiles

    shipped = example_profiles()
    if text in shipped:
        log.info("profile %r is the example shipped with balloon: %s (none in %s)", text,
                 shipped[text], profiles_dir())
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
