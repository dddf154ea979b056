"""`balloon monitor --uart DEVICE`: read what main.py sends the robot over its UART.

With ``[output.uart]`` in the profile, the camera's main.py writes one frame per loop to
UART4: the 24-byte packet of :mod:`balloon_cli.link` (``format = "binary"``) or the checked
text line of :mod:`balloon_cli.firmware.monitor` (``format = "line"``). This reads that
wire from the robot's side — a USB-UART adapter on the camera's header, or the emulator's
``emu://nicla?serial=UID&bus=uart`` — so a team can check the link before the flight
controller listens. It can also send the robot's target command (``T<id>``).

Example:
    >>> port = open_uart("emu://nicla?serial=...&bus=uart", 115200)   # doctest: +SKIP
    >>> follow(port, max_frames=10).stats.frames                       # doctest: +SKIP
    10
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

from balloon_cli import link
from balloon_cli.errors import DeviceError, Interrupted
# SILENT_S: warn when the wire has been silent (or sent no valid frame) this long; the USB
# monitor's constant (balloon_cli.firmware.monitor), re-exported here.
from balloon_cli.firmware.monitor import SILENT_S, parse_frame_line, rolling_fps
from balloon_cli.profile.sections import UART_FORMATS

FORMATS = UART_FORMATS   # the [output.uart] formats: what main.py can send


@dataclass(frozen=True)
class UartFrame:
    """One frame as it arrived on the UART (either format).

    Attributes:
        n: frame number (the packet's wraps at 65536).
        tracking: the tracker holds a lock after this frame.
        x, y, radius: track position and uncertainty radius in pixels (None unless
            tracking; 1/16-pixel steps in the binary packet).
        box: the chosen blob's (x, y, w, h), or None.
        target: the active target's id (the binary packet; None for the text line).
        dt_ms: milliseconds since the previous frame (None when unknown).
    """

    n: int
    tracking: bool
    x: float | None
    y: float | None
    radius: float | None
    box: tuple[int, int, int, int] | None
    target: int | None
    dt_ms: int | None

    def to_dict(self) -> dict:
        return {"n": self.n, "tracking": self.tracking, "x": self.x, "y": self.y,
                "radius": self.radius, "box": list(self.box) if self.box else None,
                "target": self.target, "dt_ms": self.dt_ms}


@dataclass
class UartStats:
    """Running counts: ``frames`` intact, ``garbled`` (packets or lines that failed their
    check), ``skipped_bytes`` (noise between binary packets), ``bytes`` read, target
    ``switches`` seen in the packets, the ``last`` frame and the camera's ``fps``."""

    frames: int = 0
    garbled: int = 0
    skipped_bytes: int = 0
    bytes: int = 0
    switches: int = 0
    last: UartFrame | None = None
    fps: float | None = None
    _dts: list[int] = field(default_factory=list, repr=False)

    def add(self, frame: UartFrame) -> None:
        if self.last is not None and frame.target is not None and \
                self.last.target is not None and frame.target != self.last.target:
            self.switches += 1
        self.frames += 1
        self.last = frame
        if frame.dt_ms:   # 0: the packet's first frame, no time yet
            self.fps = rolling_fps(self._dts, frame.dt_ms)

    def to_dict(self) -> dict:
        return {"frames": self.frames, "garbled": self.garbled,
                "skipped_bytes": self.skipped_bytes, "bytes": self.bytes,
                "switches": self.switches, "fps": self.fps,
                "last": self.last.to_dict() if self.last is not None else None}


@dataclass(frozen=True)
class UartResult:
    """How it ended: ``stopped`` is ``duration``, ``frames``, ``interrupted`` or
    ``disconnected`` (then ``error`` says why)."""

    stats: UartStats
    stopped: str
    error: DeviceError | None = None


def from_packet(p: link.TrackPacket) -> UartFrame:
    return UartFrame(n=p.frame, tracking=p.tracking, x=p.x, y=p.y, radius=p.radius,
                     box=p.box, target=p.target, dt_ms=p.dt_ms)


class _Lines:
    """The text-line format: complete lines, parsed and checked like USB's."""

    def __init__(self) -> None:
        self._buffer = b""

    def feed(self, data: bytes, stats: UartStats) -> list[UartFrame]:
        *lines, self._buffer = (self._buffer + data).split(b"\n")
        self._buffer = self._buffer[-4096:]
        out = []
        for raw in lines:
            text = raw.decode("utf-8", "replace").strip()
            if not text:
                continue
            f = parse_frame_line(text)
            if f is None:
                stats.garbled += 1
                continue
            out.append(UartFrame(n=f.n, tracking=f.tracking, x=f.x, y=f.y, radius=f.radius,
                                 box=f.box, target=None, dt_ms=f.dt_ms))
        return out


class _Packets:
    def __init__(self) -> None:
        self.decoder = link.Decoder()

    def feed(self, data: bytes, stats: UartStats) -> list[UartFrame]:
        d = self.decoder
        frames = [from_packet(p) for p in d.feed(data)]
        stats.garbled = d.bad_crc + d.bad_version + d.bad_field
        stats.skipped_bytes = d.skipped_bytes
        return frames


def open_uart(device: str, baud: int, *, timeout: float = 0.05):
    """Open the robot's end of the wire (a serial device or a pyserial URL) at `baud`.

    Raises:
        DeviceError: no such port, permission denied, busy (with the fix).
    """
    from balloon_cli.device.ports import open_port

    return open_port(device, baud, timeout=timeout, check=False)


FrameCallback = Callable[[UartFrame, UartStats], None]


def follow(port, *, fmt: str = "binary", duration_s: float | None = None,
           max_frames: int | None = None, select: int | None = None,
           on_frame: FrameCallback | None = None,
           on_silent: Callable[[str], None] | None = None) -> UartResult:
    """Read frames off the UART until a limit, Ctrl-C, or the port is gone.

    Args:
        port: an open pyserial port (:func:`open_uart`).
        fmt: ``binary`` (the packet) or ``line`` (the text line), as ``[output.uart]``
            says.
        duration_s, max_frames: stop after this long (wall time) or this many frames.
        select: send the robot's ``T<id>`` command for this target first (None: don't).
        on_frame: called for every intact frame.
        on_silent: called once with a hint when :data:`SILENT_S` pass without a valid frame
            (nothing at all on the wire, or only noise).

    Raises:
        KeyboardInterrupt: Ctrl-C, as :class:`balloon_cli.errors.Interrupted` holding the
            :class:`UartResult`.
        ValueError: an unknown `fmt` or target id.
    """
    import serial

    if fmt not in FORMATS:
        raise ValueError(f"fmt must be one of {', '.join(FORMATS)}, got {fmt!r}")
    stats = UartStats()
    reader = _Packets() if fmt == "binary" else _Lines()
    t0 = time.monotonic()
    deadline = None if duration_s is None else t0 + duration_s
    last_frame_at = t0
    warned = False
    try:
        if select is not None:
            port.write(link.select_command(select))
        while True:
            if max_frames is not None and stats.frames >= max_frames:
                return UartResult(stats, "frames")
            now = time.monotonic()
            if deadline is not None and now >= deadline:
                return UartResult(stats, "duration")
            try:
                waiting = port.in_waiting
                data = port.read(waiting if waiting else 1)
            except (serial.SerialException, OSError) as exc:
                return UartResult(stats, "disconnected", DeviceError(
                    f"lost the UART: {exc}", "check the USB-UART adapter and its cable"))
            if data:
                stats.bytes += len(data)
                for frame in reader.feed(data, stats):
                    stats.add(frame)
                    last_frame_at = time.monotonic()
                    if on_frame is not None:
                        on_frame(frame, stats)
                    if max_frames is not None and stats.frames >= max_frames:
                        break
            if not warned and on_silent is not None and \
                    time.monotonic() - last_frame_at >= SILENT_S:
                warned = True
                on_silent(_silence_hint(stats, fmt))
    except KeyboardInterrupt:
        raise Interrupted(UartResult(stats, "interrupted")) from None


def _silence_hint(stats: UartStats, fmt: str) -> str:
    if stats.bytes == 0:
        return (f"nothing on the UART for {SILENT_S:g} s: check the wiring (camera TX to "
                f"adapter RX, common ground), and that the flashed profile has [output.uart]")
    return (f"{stats.bytes} bytes but no valid {fmt} frame for {SILENT_S:g} s: check --baud "
            f"and --format against the profile's [output.uart]")
