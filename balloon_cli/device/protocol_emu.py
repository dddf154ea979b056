"""pyserial URL handler ``emu://``: a serial port wired to an emulated Nicla Vision.

pyserial finds it because ``balloon_cli.device`` appends itself to
``serial.protocol_handler_packages`` on import; then
``serial.serial_for_url("emu://nicla?video=clip.mp4&fps=15")`` returns this ``Serial``.

URL options (all optional):
    video=PATH          the camera's view (video file or image-sequence pattern, looped);
                        default: a synthetic scene
    fps=N               frame rate of the video in virtual time
    raw_paste=0         firmware answers ``R\\x00`` to raw-paste (forces the fallback path)
    flash=DIR           keep /flash in a host directory instead of memory
    pid=0x055F          USB product id (default 0x045F)
    uid=HEX24           USB serial number of a new board
    serial=HEX24        attach to an already running emulated board with this serial number
    keep=1              leave the board powered when the port is closed
    realtime=1          time.sleep_ms also sleeps in wall time
    bus=usb|uart        usb (default): the board's USB CDC port (its REPL); uart: the robot's
                        end of the header UART (UART4) of the running board named by
                        serial=HEX24 (one opened with keep=1, or by ``balloon emulate``)
    drop=P corrupt=P garbage=P seed=N disconnect_after=N   fault injection (device → host;
                        with bus=uart, on the camera → robot bytes of that UART link)

With ``bus=uart`` the port is the flight controller's UART: the camera's ``uart.write()``
bytes arrive here, what is written here reaches the camera's ``uart.read()``. Pass the baud
rate the camera's script uses (``serial_for_url(url, baudrate=115200)``): pyserial's default
is 9600, and a baud rate other than the camera's reads garbage, as on a real wire (see
:mod:`balloon_cli.device.emulator.uart`). Closing it unplugs the wire; the board runs on.
"""

from __future__ import annotations

import math
import re
import time
import urllib.parse

from serial.serialutil import PortNotOpenError, SerialBase, SerialException

from .emulator import registry
from .emulator.board import Emulator, LinkDown
from .emulator.faults import Faults

_FLOAT_OPTIONS = ("fps", "drop", "corrupt", "garbage")
_INT_OPTIONS = ("seed", "disconnect_after")
_KNOWN = {"video", "raw_paste", "flash", "pid", "uid", "serial", "keep", "realtime", "bus",
          *_FLOAT_OPTIONS, *_INT_OPTIONS}
#: Options that make a new board: meaningless on the UART of a running one.
_BOARD_OPTIONS = ("video", "fps", "raw_paste", "flash", "pid", "uid", "keep", "realtime")
BUSES = ("usb", "uart")
_USAGE = 'expected "emu://nicla[?video=PATH&fps=N&raw_paste=0&serial=UID&...]"'


def parse_url(url: str) -> dict:
    """Split an ``emu://`` URL into its options, validated; raises SerialException."""
    parts = urllib.parse.urlsplit(url)
    if parts.scheme.lower() != "emu":
        raise SerialException(f"{_USAGE}: not starting with emu:// ({url!r})")
    if parts.netloc.lower() not in ("", "nicla"):
        raise SerialException(f"{_USAGE}: unknown board {parts.netloc!r}; the only board is 'nicla'")
    options: dict = {}
    for pair in filter(None, parts.query.split("&")):
        key, _, raw = pair.partition("=")
        key = urllib.parse.unquote(key)
        # a printf pattern such as image_%04d.jpg is kept literally; anything else is URL-decoded
        value = raw if re.search(r"%\d*d", raw) else urllib.parse.unquote_plus(raw)
        if key not in _KNOWN:
            raise SerialException(f"{_USAGE}: unknown option {key!r}; valid options: {', '.join(sorted(_KNOWN))}")
        try:
            if key in _FLOAT_OPTIONS:
                number = float(value)
                # fps a positive rate; drop/corrupt/garbage probabilities in [0, 1]
                if not math.isfinite(number) or (number <= 0 if key == "fps" else
                                                  not 0 <= number <= 1):
                    raise ValueError(value)
                options[key] = number
            elif key in _INT_OPTIONS:
                options[key] = int(value)
            elif key == "pid":
                options[key] = int(value, 0)
            elif key == "bus":
                if value.lower() not in BUSES:
                    raise ValueError(value)
                options[key] = value.lower()
            elif key in ("raw_paste", "keep", "realtime"):
                if value.lower() not in ("0", "1", "true", "false", "yes", "no"):
                    raise ValueError(value)
                options[key] = value.lower() in ("1", "true", "yes")
            else:
                options[key] = value
        except ValueError:
            hint = " (bus is usb or uart)" if key == "bus" else ""
            raise SerialException(f"{_USAGE}: bad value {value!r} for option {key!r}{hint}") \
                from None
    if options.get("bus") == "uart":
        if "serial" not in options:
            raise SerialException(
                f"{_USAGE}: bus=uart needs serial=UID of a running emulated board (one opened "
                f"with keep=1, or served by `balloon emulate`), e.g. "
                f"emu://nicla?serial=UID&bus=uart")
        extra = [key for key in _BOARD_OPTIONS if key in options]
        if extra:
            raise SerialException(
                f"{_USAGE}: option {extra[0]!r} makes a new board; it does not apply to "
                f"bus=uart (the UART of the running board serial={options['serial']})")
    return options


def emu_url(video: str | None = None, **options) -> str:
    """Build an ``emu://`` URL, quoting values (a ``%04d`` pattern is kept readable).

    Example:
        >>> emu_url("frames/image_%04d.jpg", fps=5)
        'emu://nicla?video=frames/image_%04d.jpg&fps=5'
    """
    items = ([("video", video)] if video is not None else []) + list(options.items())
    parts = []
    for key, value in items:
        if isinstance(value, bool):
            value = int(value)
        text = str(value)
        quoted = text if re.search(r"%\d*d", text) and "&" not in text else urllib.parse.quote(text, safe="/:%")
        parts.append(f"{key}={quoted}")
    return "emu://nicla" + ("?" + "&".join(parts) if parts else "")


def faults_from_options(options: dict) -> Faults:
    """The fault injection the parsed URL options ask for (none by default)."""
    return Faults(drop=options.get("drop", 0.0), corrupt=options.get("corrupt", 0.0),
                  garbage=options.get("garbage", 0.0), seed=options.get("seed", 0),
                  disconnect_after=options.get("disconnect_after"))


def board_from_options(options: dict) -> Emulator:
    """Create and power on a new emulated board from parsed URL options."""
    try:
        faults = faults_from_options(options)
        board = Emulator(video=options.get("video"), fps=options.get("fps"),
                         raw_paste=options.get("raw_paste", True), flash_dir=options.get("flash"),
                         serial_number=options.get("uid"), pid=options.get("pid", 0x045F),
                         realtime=options.get("realtime", False), faults=faults)
    except ValueError as exc:
        raise SerialException(f"{_USAGE}: {exc}") from None
    board.power_on()
    return board


class Serial(SerialBase):
    """A pyserial port whose other end is an emulated Nicla Vision (see module docstring)."""

    BAUDRATES = (1200, 9600, 19200, 38400, 57600, 115200, 230400, 460800, 921600, 12_000_000)

    def __init__(self, *args, **kwargs) -> None:
        self._board: Emulator | None = None
        self._link = None
        self._keep = False
        self._owner = False
        self._applied_baudrate = None
        super().__init__(*args, **kwargs)

    @property
    def emulator(self) -> Emulator | None:
        """The board behind this port (None before the first open)."""
        return self._board

    @property
    def port_info(self):
        """``ListPortInfo`` of the board: VID/PID, manufacturer, product and USB serial."""
        if self._board is None:
            raise PortNotOpenError()
        return self._board.port_info()

    def open(self) -> None:
        if self.is_open:
            raise SerialException("Port is already open.")
        if self._port is None:
            raise SerialException("Port must be configured before it can be used.")
        options = parse_url(self._port)
        self._keep = options.get("keep", False)
        if options.get("bus") == "uart":
            self._open_uart(options)
            return
        if self._board is None or not self._board.powered:
            if "serial" in options:
                board = registry.find(options["serial"])
                if board is None:
                    raise SerialException(
                        f"could not open port {self._port}: no emulated camera with serial number "
                        f"{options['serial']} is plugged in")
                self._board, self._owner = board, False
            else:
                self._board, self._owner = board_from_options(options), True
        try:
            self._link = self._board.attach()
        except LinkDown as exc:
            raise SerialException(f"could not open port {self._port}: {exc}") from None
        self.is_open = True
        self._applied_baudrate = None
        self._reconfigure_port()

    def _open_uart(self, options: dict) -> None:
        """Plug the robot's end of the header UART of the running board ``serial=``."""
        board = registry.find(options["serial"])
        if board is None:
            raise SerialException(
                f"could not open port {self._port}: no emulated camera with serial number "
                f"{options['serial']} is plugged in (bus=uart needs a running board: open it "
                f"with keep=1, or serve it with `balloon emulate`)")
        try:
            faults = faults_from_options(options)
        except ValueError as exc:
            raise SerialException(f"{_USAGE}: {exc}") from None
        self._board, self._owner = board, False
        self._link = board.uart.attach(faults, baudrate=self._baudrate)
        self.is_open = True
        self._applied_baudrate = self._baudrate   # attach() set it

    def close(self) -> None:
        if self.is_open:
            self.is_open = False
            link, self._link = self._link, None
            if link is not None and link.alive:
                link.close()
                if self._owner and not self._keep and self._board is not None:
                    self._board.power_off()

    def from_url(self, url: str) -> dict:
        return parse_url(url)

    def _reconfigure_port(self) -> None:
        if self._link is not None and self.is_open and self._baudrate != self._applied_baudrate:
            self._applied_baudrate = self._baudrate
            try:
                self._link.set_baudrate(self._baudrate)  # SET_LINE_CODING
            except LinkDown as exc:
                raise SerialException(str(exc)) from None

    # -- I/O -------------------------------------------------------------------------------------
    def _live_link(self):
        if not self.is_open or self._link is None:
            raise PortNotOpenError()
        return self._link

    @property
    def in_waiting(self) -> int:
        try:
            return self._live_link().in_waiting
        except LinkDown as exc:
            raise SerialException(f"device disconnected: {exc}") from None

    def read(self, size: int = 1) -> bytes:
        link = self._live_link()
        data = bytearray()
        deadline = None if self._timeout is None else time.monotonic() + self._timeout
        try:
            while len(data) < size:
                remaining = None if deadline is None else max(0.0, deadline - time.monotonic())
                chunk = link.read(size - len(data), remaining)
                if chunk:
                    data += chunk
                elif deadline is not None and time.monotonic() >= deadline:
                    break
        except LinkDown as exc:
            if data:
                return bytes(data)
            raise SerialException(f"device reports readiness to read but returned no data "
                                  f"(device disconnected?): {exc}") from None
        return bytes(data)

    def write(self, data) -> int:
        link = self._live_link()
        try:
            return link.write(bytes(data))
        except LinkDown as exc:
            raise SerialException(f"write failed: device disconnected: {exc}") from None

    def reset_input_buffer(self) -> None:
        self._live_link().reset_input_buffer()

    def reset_output_buffer(self) -> None:
        self._live_link()

    @property
    def out_waiting(self) -> int:
        return 0

    def flush(self) -> None:
        pass

    def send_break(self, duration: float = 0.25) -> None:
        pass

    def _update_break_state(self) -> None:
        pass

    def _update_rts_state(self) -> None:
        pass

    def _update_dtr_state(self) -> None:
        pass

    @property
    def cts(self) -> bool:
        return True

    @property
    def dsr(self) -> bool:
        return True

    @property
    def ri(self) -> bool:
        return False

    @property
    def cd(self) -> bool:
        return True
