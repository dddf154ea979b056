"""`balloon monitor`: read the detector's per-frame lines from a running camera.

The camera's ``main.py`` (``firmware_templates/main.py.j2``) runs by itself after boot and
prints, on the USB serial port, one header line and then exactly one line per frame::

    BALLOON-MAIN {'format': 2, 'profile': 'green', 'width': 240, 'height': 160, 'legacy': False}
    F,<n>,<dt_ms>,<trk>,<x>,<y>,<r>,<bx>,<by>,<bw>,<bh>,<score>,<check>

========  ===================================================================================
field     meaning
========  ===================================================================================
n         frame number since boot (0, 1, ...)
dt_ms     milliseconds since the previous frame's snapshot; empty on frame 0
trk       1 while the tracker holds a lock after this frame, else 0
x, y, r   reported track position and uncertainty radius in pixels: ``str()`` of the value,
          ints under ``legacy``, floats (Python ``repr``) otherwise; empty when trk is 0
bx..bh    bounding box (x, y, w, h) of the blob chosen this frame
score     that blob's score (``str()`` of the float); bx..score are all empty with no blob
check     CRC-16/CCITT-FALSE of the bytes before ``,<check>`` (:mod:`~balloon_cli.firmware.
          linecheck`); a format-1 header (an older main.py) means their sum & 0xFFFF
========  ===================================================================================

For example ``F,7,100,1,101.70848774147935,57.29733756986666,2.8954445360088203,104,39,13,13,
94.80574363239771,33994`` (one line). A line whose check does not match is counted as
garbled and skipped. The monitor only reads: it never enters the raw REPL, so the detector
keeps running; when the port drops (a reset, a cable) it reconnects to the same camera.

Example:
    >>> parse_frame_line("F,0,,0,,,,,,,,,18071")
    FrameLine(n=0, dt_ms=None, tracking=False, x=None, y=None, radius=None, box=None, score=None)
"""

from __future__ import annotations

import re
import time
from collections.abc import Callable
from dataclasses import dataclass, field

from balloon_cli.errors import DeviceError, Interrupted
from balloon_cli.firmware.linecheck import line_crc, marked_value

#: The per-frame line, field by field (see the module docstring).
FRAME_LINE_FORMAT = "F,<n>,<dt_ms>,<trk>,<x>,<y>,<r>,<bx>,<by>,<bw>,<bh>,<score>,<check>"
HEADER_MARKER = "BALLOON-MAIN"
#: ``BALLOON-TARGET {'frame': n, 'target': id, 'name': ...}``: the robot switched the target;
#: frame n and later look for target id.
TARGET_MARKER = "BALLOON-TARGET"

_INT = re.compile(r"-?\d+\Z")
_NUM = re.compile(r"-?(\d+(\.\d*)?|\.\d+)([eE][-+]?\d+)?\Z")
_ANSI = re.compile(r"\x1b\[[0-9;?]*[ -/]*[@-~]")


#: The per-frame line format main.py writes (the header's ``format``): 2 = CRC-16 check.
LINE_FORMAT = 2


@dataclass(frozen=True)
class FrameLine:
    """One frame as the camera reported it.

    Attributes:
        n: frame number since the camera booted.
        dt_ms: milliseconds since the previous frame (None on frame 0).
        tracking: the tracker holds a lock after this frame.
        x, y, radius: track position and uncertainty radius in pixels (None unless
            tracking); ints under legacy, floats otherwise, exactly as printed.
        box: (x, y, w, h) of the blob chosen this frame, or None.
        score: the chosen blob's score, or None.
    """

    n: int
    dt_ms: int | None
    tracking: bool
    x: float | None
    y: float | None
    radius: float | None
    box: tuple[int, int, int, int] | None
    score: float | None

    def to_dict(self) -> dict:
        """JSON-ready fields."""
        return {"n": self.n, "dt_ms": self.dt_ms, "tracking": self.tracking, "x": self.x,
                "y": self.y, "radius": self.radius,
                "box": list(self.box) if self.box is not None else None, "score": self.score}


def _number(text: str) -> int | float:
    return int(text) if _INT.match(text) else float(text)


def frame_line_body(n: int, dt_ms: int | None, tracking: bool, x, y, radius,
                    box: tuple[int, int, int, int] | None, score: float | None) -> str:
    """The line the camera prints for these values, without ``,<check>`` (``str()`` of each).

    Used to compare host results with the camera's lines character for character.
    """
    parts = ["F", str(n), "" if dt_ms is None else str(dt_ms)]
    if tracking:
        parts += ["1", str(x), str(y), str(radius)]
    else:
        parts += ["0", "", "", ""]
    if box is not None:
        parts += [str(v) for v in box] + [str(score)]
    else:
        parts += [""] * 5
    return ",".join(parts)


def line_check(body: str, line_format: int = LINE_FORMAT) -> int:
    """The ``<check>`` field of a line body: its CRC-16 (:mod:`balloon_cli.firmware.
    linecheck`); format 1 (main.py of balloon before the CRC) used the byte sum & 0xFFFF."""
    if line_format == 1:
        return sum(body.encode("utf-8", "replace")) & 0xFFFF
    return line_crc(body)


def parse_frame_line(line: str, line_format: int = LINE_FORMAT) -> FrameLine | None:
    """Parse one per-frame line; None if it is not one or it was garbled on the way.

    Args:
        line_format: the header's ``format`` (2: CRC-16 check; 1: the older byte sum).
    """
    try:
        return _parse_frame_line(line.strip(), line_format)
    except ValueError:  # a number too long to convert (more than 4300 digits)
        return None


def _parse_frame_line(text: str, line_format: int) -> FrameLine | None:
    body, sep, check = text.rpartition(",")
    if not sep or not body.startswith("F,") or not _INT.match(check):
        return None
    if line_check(body, line_format) != int(check):
        return None
    f = body.split(",")
    if len(f) != 12:
        return None
    if not (_INT.match(f[1]) and (f[2] == "" or _INT.match(f[2])) and f[3] in ("0", "1")):
        return None
    tracking = f[3] == "1"
    track = f[4:7]
    if tracking and not all(_NUM.match(v) for v in track):
        return None
    if not tracking and any(track):
        return None
    blob = f[7:12]
    if any(blob):
        if not (all(_INT.match(v) for v in blob[:4]) and _NUM.match(blob[4])):
            return None
        box = tuple(int(v) for v in blob[:4])
        score = float(blob[4])
    else:
        box, score = None, None
    x, y, r = (_number(v) for v in track) if tracking else (None, None, None)
    return FrameLine(n=int(f[1]), dt_ms=int(f[2]) if f[2] else None, tracking=tracking,
                     x=x, y=y, radius=r, box=box, score=score)  # type: ignore[arg-type]


def parse_header(line: str, marker: str = HEADER_MARKER) -> dict | None:
    """The ``BALLOON-MAIN {...}`` header's dict (or another `marker`'s), or None."""
    value = marked_value(line.strip(), marker)
    return value if isinstance(value, dict) else None


# -- reading a port without entering the raw REPL --------------------------------------------
class LineReader:
    """Complete text lines from a camera's serial port, as the running script prints them.

    It only reads (no Ctrl-C, no raw REPL). ANSI colour codes and ``\\r`` are removed.

    Args:
        transport: an open :class:`balloon_cli.device.Transport` (opened with
            ``enter_raw=False``); its port is read directly, and its
            :meth:`~balloon_cli.device.Transport.reconnect` finds the camera again.
    """

    def __init__(self, transport) -> None:
        self.transport = transport
        self._buffer = b""

    def read_lines(self, timeout: float = 0.2) -> list[str]:
        """Lines that completed within `timeout` seconds (may be empty).

        Raises:
            ConnectionLost: the port dropped (reset, unplugged); call :meth:`reconnect`.
        """
        import serial

        from balloon_cli.device import ConnectionLost

        deadline = time.monotonic() + timeout
        port = self.transport.port
        while True:
            try:
                waiting = port.in_waiting
                data = port.read(waiting if waiting else 1)
            except (serial.SerialException, OSError) as exc:
                raise ConnectionLost(f"lost the connection to the camera: {exc}",
                                     "check the USB cable") from None
            if data:
                self._buffer += data
                if b"\n" in data:
                    break
            if time.monotonic() >= deadline:
                break
        *lines, self._buffer = self._buffer.split(b"\n")
        return [_ANSI.sub("", raw.decode("utf-8", "replace")).strip("\r") for raw in lines]

    @property
    def partial(self) -> str:
        """The text after the last complete line (e.g. a REPL prompt ``>>> ``)."""
        return _ANSI.sub("", self._buffer.decode("utf-8", "replace"))

    def reconnect(self, timeout: float) -> None:
        """Reopen the camera's port after it dropped (without interrupting main.py)."""
        self._buffer = b""
        self.transport.reconnect(timeout=timeout, enter_raw=False)


# -- the monitor ----------------------------------------------------------------------------
#: The camera's frame rate is the mean over this many of its last frame times.
FPS_WINDOW = 30


def rolling_fps(dts: list[int], dt_ms: int) -> float | None:
    """Add a frame time to `dts` (kept to the last :data:`FPS_WINDOW`); the mean rate, or
    None while they sum to 0."""
    dts.append(dt_ms)
    del dts[:-FPS_WINDOW]
    total = sum(dts)
    return 1000.0 * len(dts) / total if total > 0 else None


@dataclass
class MonitorStats:
    """Running counts of a monitor session.

    Attributes:
        frames: per-frame lines received intact.
        garbled: lines that looked like frame lines (or were unreadable) and failed
            their check.
        other: other text lines (tracebacks, the REPL banner, the script's own prints).
        reconnects: times the port dropped and the camera was found again.
        restarts: times the frame numbers started again from a lower value (a reset).
        header: the last ``BALLOON-MAIN`` header seen, or None.
        target: the active target's id: the header's, then each ``BALLOON-TARGET``'s.
        last: the last frame received, or None.
        fps: camera frame rate, from the mean dt_ms of the last frames (None before two).
    """

    frames: int = 0
    garbled: int = 0
    other: int = 0
    reconnects: int = 0
    restarts: int = 0
    header: dict | None = None
    target: int | None = None
    last: FrameLine | None = None
    fps: float | None = None
    _dts: list[int] = field(default_factory=list, repr=False)

    def add(self, frame: FrameLine) -> None:
        if self.last is not None and frame.n < self.last.n:
            self.restarts += 1
            self._dts.clear()
        self.frames += 1
        self.last = frame
        if frame.dt_ms is not None:
            self.fps = rolling_fps(self._dts, frame.dt_ms)

    def to_dict(self) -> dict:
        """JSON-ready summary."""
        return {"frames": self.frames, "garbled": self.garbled, "other": self.other,
                "reconnects": self.reconnects, "restarts": self.restarts, "fps": self.fps,
                "header": self.header, "target": self.target,
                "last": self.last.to_dict() if self.last is not None else None}


@dataclass(frozen=True)
class MonitorResult:
    """How a monitor session ended.

    Attributes:
        stats: the counts.
        stopped: ``duration``, ``frames``, ``interrupted`` or ``disconnected``.
        error: the device error that ended it (``disconnected``), else None.
    """

    stats: MonitorStats
    stopped: str
    error: DeviceError | None = None


FrameCallback = Callable[[FrameLine, MonitorStats], None]
TextCallback = Callable[[str, MonitorStats], None]


#: Give up after this many reconnects in a row with no intact frame line between them.
MAX_RECONNECTS = 5
#: Warn (once) when the port has been open this long without an intact frame line (the
#: robot link's monitor, :func:`balloon_cli.firmware.uart.follow`, uses it too).
SILENT_S = 3.0


def monitor(transport, *, duration_s: float | None = None, max_frames: int | None = None,
            on_frame: FrameCallback | None = None, on_text: TextCallback | None = None,
            reconnect_timeout: float = 10.0,
            on_reconnect: Callable[[int], None] | None = None,
            on_silent: Callable[[str], None] | None = None) -> MonitorResult:
    """Follow the camera's per-frame lines until a limit, Ctrl-C, or the camera is gone.

    Args:
        transport: an open :class:`balloon_cli.device.Transport`, opened with
            ``enter_raw=False`` so the running main.py is left alone.
        duration_s: stop after this many seconds (wall time; None: no limit).
        max_frames: stop after this many frames (None: no limit).
        on_frame: called for every intact frame line, with the running stats.
        on_text: called for every other non-empty line (tracebacks, the header, ...).
        reconnect_timeout: how long to wait for the camera to come back after the port
            dropped.
        on_reconnect: called with the attempt number (1, 2, ...) before each reconnect;
            after :data:`MAX_RECONNECTS` in a row without a frame between them, the monitor
            gives up (``stopped == "disconnected"``).
        on_silent: called once with a hint when the port has been open for :data:`SILENT_S`
            (since it was opened, reopened or the last frame) without an intact frame line:
            the camera runs something else, sits at the REPL, or the link garbles it all.

    Returns:
        A :class:`MonitorResult`; ``stopped == "disconnected"`` carries the error when the
        camera did not come back.

    Raises:
        KeyboardInterrupt: Ctrl-C; its ``result`` attribute holds the
            :class:`MonitorResult` (see :class:`balloon_cli.errors.Interrupted`).
    """
    from balloon_cli.device import ConnectionLost

    stats = MonitorStats()
    reader = LineReader(transport)
    deadline = None if duration_s is None else time.monotonic() + duration_s

    def done() -> str | None:
        if max_frames is not None and stats.frames >= max_frames:
            return "frames"
        if deadline is not None and time.monotonic() >= deadline:
            return "duration"
        return None

    in_a_row = 0
    frames_then = 0
    last_frame_at = time.monotonic()
    warned = False
    try:
        while True:
            reason = done()
            if reason is not None:
                return MonitorResult(stats, reason)
            wait = 0.2 if deadline is None else max(0.0, min(0.2, deadline - time.monotonic()))
            try:
                lines = reader.read_lines(wait)
            except ConnectionLost:
                in_a_row = 1 if stats.frames > frames_then else in_a_row + 1
                frames_then = stats.frames
                if in_a_row > MAX_RECONNECTS:
                    return MonitorResult(stats, "disconnected", DeviceError(
                        f"the camera dropped the link {MAX_RECONNECTS} times in a row without "
                        f"sending a frame line", "check the cable and the camera's main.py "
                        "(balloon flash --profile P), then monitor again"))
                if on_reconnect is not None:
                    on_reconnect(in_a_row)
                try:
                    reader.reconnect(reconnect_timeout)
                except DeviceError as exc:
                    return MonitorResult(stats, "disconnected", exc)
                stats.reconnects += 1
                last_frame_at = time.monotonic()  # the port is open again: count from now
                continue
            before = stats.frames
            for line in lines:
                _handle_line(line, stats, on_frame, on_text)
                if done() is not None:
                    break
            if stats.frames > before:
                last_frame_at = time.monotonic()
            elif not warned and on_silent is not None and \
                    time.monotonic() - last_frame_at >= SILENT_S:
                warned = True
                on_silent(silence_hint(stats, reader.partial))
    except KeyboardInterrupt:
        raise Interrupted(MonitorResult(stats, "interrupted")) from None


def silence_hint(stats: MonitorStats, partial: str = "") -> str:
    """What :func:`monitor` tells ``on_silent``: no frame line for :data:`SILENT_S`, and what
    came instead (`partial`: the text after the last complete line, e.g. a REPL prompt)."""
    head = f"no frame line for {SILENT_S:g} s"
    fix = "is main.py the detector? (balloon flash --profile P)"
    if partial.rstrip().endswith(">>>"):
        return f"{head}: the camera is at the REPL prompt, main.py is not running; {fix}"
    if stats.garbled and not stats.other:
        return (f"{head}, {stats.garbled} garbled lines: check the USB cable; if it is fine, "
                f"{fix}")
    if stats.other:
        return f"{head}, {stats.other} other lines: {fix}"
    return f"{head} (nothing at all from the camera): {fix}"


def _handle_line(line: str, stats: MonitorStats, on_frame: FrameCallback | None,
                 on_text: TextCallback | None) -> None:
    text = line.strip()
    if not text:
        return
    fmt = stats.header.get("format", LINE_FORMAT) if stats.header else LINE_FORMAT
    frame = parse_frame_line(text, fmt if fmt in (1, 2) else LINE_FORMAT)
    if frame is not None:
        stats.add(frame)
        if on_frame is not None:
            on_frame(frame, stats)
        return
    header = parse_header(text)
    if header is not None:
        stats.header = header
        stats.target = header.get("target")
    elif (switch := parse_header(text, TARGET_MARKER)) is not None:
        stats.target = switch.get("target")
    elif "F," in text or not text.isprintable():
        stats.garbled += 1  # a frame line hit by noise, or bytes that are not text
        return
    else:
        stats.other += 1
    if on_text is not None:
        on_text(text, stats)
