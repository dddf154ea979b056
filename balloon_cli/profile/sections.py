"""The plain sections of a profile: ``[profile]``, ``[camera]`` (with ``[camera.gains]``),
``[detector]``, ``[tracker]`` and ``[output]`` (with ``[output.uart]``)."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from balloon_cli import boards as _boards
from balloon_cli.profile.checks import check_bool, check_number, fail

SCHEMA_VERSION = 1

#: The longest profile name (a name is embedded in the camera's main.py).
MAX_NAME = 64
#: Frame sizes the detector supports: name -> (width, height).
FRAMESIZES: dict[str, tuple[int, int]] = {"HQVGA": (240, 160), "QVGA": (320, 240)}
BOARDS = tuple(_boards.BOARDS)
#: The seed's elongation limit: above OpenMV's [0, 1] range, so it never rejects a blob.
LEGACY_ELONGATION_MAX = 2.0
#: Every UART bus of a known board (the profile checks the bus against its own board).
UART_BUSES = tuple(sorted({n for b in _boards.BOARDS.values() for n in b.uart_buses}))
UART_BAUDS = (9600, 19200, 38400, 57600, 115200, 230400, 460800, 921600)
#: ``binary``: the fixed-size packet of :mod:`balloon_cli.link`; ``line``: the USB text line.
UART_FORMATS = ("binary", "line")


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
            fail("profile.name", self.name, "must be a non-empty string")
        if "\n" in self.name or "\r" in self.name:
            fail("profile.name", self.name, "must be one line")
        if len(self.name) > MAX_NAME:   # it is embedded in main.py and every report
            fail("profile.name", self.name[:20] + "...",
                 f"must be at most {MAX_NAME} characters (got {len(self.name)})")
        check_number("profile.schema_version", self.schema_version, lo=1, hi=SCHEMA_VERSION,
                     integer=True)
        check_bool("profile.legacy", self.legacy)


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
            check_number(f"camera.gains.{f.name}", getattr(self, f.name), lo=0, hi=hi,
                         integer=True)


@dataclass(frozen=True)
class Camera:
    """``[camera]``: the board and how its sensor is set up."""

    board: str = "nicla-vision"
    framesize: str = "HQVGA"
    fov_wide: bool = True
    gains: Gains | None = None

    def __post_init__(self) -> None:
        _boards.get_board(self.board)   # a ProfileError naming the known boards
        if self.framesize not in FRAMESIZES:
            fail("camera.framesize", self.framesize,
                 "must be one of " + ", ".join(f"{k} ({w}x{h})" for k, (w, h) in
                                               FRAMESIZES.items()))
        check_bool("camera.fov_wide", self.fov_wide)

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
        n = check_number
        n("detector.grid_rows", self.grid_rows, lo=1, hi=240, integer=True)
        n("detector.grid_cols", self.grid_cols, lo=1, hi=320, integer=True)
        n("detector.sensitivity", self.sensitivity, lo=0, lo_open=True)
        n("detector.threshold_factor", self.threshold_factor, lo=0, lo_open=True)
        if self.threshold >= 1:
            fail("detector.threshold_factor", self.threshold_factor,
                 f"threshold_factor / sensitivity must be < 1 (confidence never exceeds 1), "
                 f"got {self.threshold:.3g}")
        n("detector.decay", self.decay, lo=0, hi=1)
        n("detector.close", self.close, lo=0, hi=16, integer=True)
        n("detector.open", self.open, lo=0, hi=16, integer=True)
        n("detector.pixels_threshold", self.pixels_threshold, lo=0, integer=True)
        n("detector.area_threshold", self.area_threshold, lo=0, integer=True)
        check_bool("detector.merge", self.merge)
        n("detector.margin", self.margin, lo=0, integer=True)
        n("detector.aspect_min", self.aspect_min, lo=0)
        n("detector.aspect_max", self.aspect_max, lo=0)
        if self.aspect_min > self.aspect_max:
            fail("detector.aspect_min", self.aspect_min,
                 f"must not exceed aspect_max ({self.aspect_max})")
        n("detector.solidity_min", self.solidity_min, lo=0, hi=1)
        n("detector.elongation_max", self.elongation_max, lo=0, hi=LEGACY_ELONGATION_MAX)
        n("detector.near_radius", self.near_radius, lo=0)
        n("detector.near_boost", self.near_boost, lo=0)
        check_bool("detector.lock_boost", self.lock_boost)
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
        n = check_number
        n("tracker.dt", self.dt, lo=0, lo_open=True)
        n("tracker.q", self.q, lo=0)
        n("tracker.r", self.r, lo=0, lo_open=True)
        n("tracker.vel_alpha", self.vel_alpha, lo=0, hi=1)
        n("tracker.vel_decay", self.vel_decay, lo=0, hi=1)
        n("tracker.pos_smooth_alpha", self.pos_smooth_alpha, lo=0, hi=1)
        n("tracker.max_cov_trace", self.max_cov_trace, lo=0, lo_open=True)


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
            fail("output.uart.bus", self.bus,
                 "must be " + " or ".join(map(str, UART_BUSES)) + " (the Nicla Vision's UART)")
        if isinstance(self.baud, bool) or self.baud not in UART_BAUDS:
            fail("output.uart.baud", self.baud, "must be one of " + ", ".join(map(str, UART_BAUDS)))
        if self.format not in UART_FORMATS:
            fail("output.uart.format", self.format, "must be one of " + ", ".join(UART_FORMATS))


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
        check_bool("output.usb", self.usb)
        if not self.usb and self.uart is None:
            fail("output.usb", self.usb,
                 "with usb = false main.py must send somewhere: add [output.uart]")
