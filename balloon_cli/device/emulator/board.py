"""The emulated Nicla Vision: power, the USB CDC link to the host, and the firmware thread.

One :class:`Emulator` is one board. It runs its firmware (``repl.Firmware``) in a daemon thread
that reads bytes the host wrote and writes bytes the host reads. The host side is a
:class:`Link` (one per USB enumeration): the pyserial ``emu://`` handler and the pty server are
thin wrappers around it. The header UART is another wire, ``board.uart``
(:class:`~balloon_cli.device.emulator.uart.UartWire`), with host ends of its own.
"""

from __future__ import annotations

import atexit
import itertools
import threading
import weakref
from contextlib import contextmanager
from typing import Iterator

from .faults import FaultInjector, Faults
from .fs import FlashFS
from .signals import HardReset, LinkDown, PowerOff
from .uart import UartWire

USB_VID = 0x2341
USB_PID_OLD = 0x045F  # OpenMV <= v4.6 and >= v5.0 (device.md §5)
USB_PID_NEW = 0x055F  # OpenMV v4.7 .. v4.8.x
USB_MANUFACTURER = "Arduino"
USB_PRODUCT = "Nicla Vision Virtual Comm Port in FS Mode"

BOOTLOADER_BAUD = 1200  # SET_LINE_CODING at 1200: jump to the DFU bootloader
IDE_BAUDS = (921_600, 12_000_000)  # SET_LINE_CODING at these: usbdbg (IDE) mode, no REPL

_TX_LIMIT = 64 * 1024  # bytes buffered towards the host before the firmware blocks
_uid_counter = itertools.count(1)


class Emulator:
    """An emulated Arduino Nicla Vision running OpenMV 4.x firmware.

    Args:
        video: a video file or image-sequence pattern to use as the camera's view (looped);
            None for a synthetic scene.
        fps: frame rate of the video in virtual time (default: the file's own, or 30).
        raw_paste: False makes the firmware answer ``R\\x00`` (raw-paste unsupported).
        flash_dir: keep ``/flash`` in this host directory instead of in memory.
        serial_number: the USB serial (24 hex digits); default: a fresh unique id.
        pid: USB product id, 0x045F (default) or 0x055F.
        realtime: if True, ``time.sleep_ms`` also sleeps in wall time (for interactive use).
        faults: fault injection on the device→host direction (tests).

    Example:
        >>> board = Emulator()
        >>> board.power_on()
        >>> link = board.attach()
        >>> board.power_off()
    """

    def __init__(
        self,
        *,
        video: str | None = None,
        fps: float | None = None,
        raw_paste: bool = True,
        flash_dir: str | None = None,
        serial_number: str | None = None,
        pid: int = USB_PID_OLD,
        realtime: bool = False,
        faults: Faults | None = None,
    ) -> None:
        if pid & 0xFF != 0x5F or pid == 0x035F:
            raise ValueError(f"pid must be a Nicla application PID like 0x045F or 0x055F, got {pid:#06x}")
        if video is not None:
            from .frames import VideoFrames

            VideoFrames(video, fps).close()  # fail now (ValueError), not at the first snapshot
        self.video = video
        self.fps = fps
        self.raw_paste = raw_paste
        self.realtime = realtime
        self.faults = faults or Faults()
        self.pid = pid
        self.serial_number = serial_number or f"{0x3E0031001951333032393730 + next(_uid_counter):024X}"
        if len(self.serial_number) != 24:
            raise ValueError(f"serial_number must be 24 hex digits, got {self.serial_number!r}")
        self.fs = FlashFS(flash_dir)
        self._cv = threading.Condition()
        self._rx = bytearray()
        self._tx = bytearray()
        self._link: Link | None = None
        self._generation = 0
        self._thread: threading.Thread | None = None
        self._stop = False
        self._reset_requested = False
        _LIVE.add(self)
        self._interrupt_armed = 0
        self._interrupt_pending = False
        self._ide_mode = False
        self._booted = threading.Event()
        self.boots = 0  # how many times the firmware started (power-on + hard resets)
        self.hardware = None  # camera, clock, LEDs: created by repl.Firmware on each hard reset
        #: The header UART's wire (UART4 ↔ the robot): a cable, so it outlives every reset.
        self.uart = UartWire(self)

    # -- power ------------------------------------------------------------------------------
    @property
    def powered(self) -> bool:
        """True while the firmware thread runs."""
        return self._thread is not None and self._thread.is_alive()

    def power_on(self) -> None:
        """Start the firmware (as if USB power was plugged in): boot.py, then main.py."""
        if self.powered:
            return
        from . import registry
        from .repl import Firmware

        self._stop = False
        self._booted.clear()
        self._thread = threading.Thread(
            target=Firmware(self).run, name=f"nicla-emu-{self.serial_number[-6:]}", daemon=True
        )
        self._thread.start()
        self._booted.wait(5.0)

    def notify_booted(self) -> None:
        """The firmware reached main.py or the REPL: USB is up, the port appears."""
        if not self._booted.is_set():
            from . import registry

            registry.register(self)
            self._booted.set()

    def power_off(self, timeout: float = 5.0) -> None:
        """Stop the firmware thread and drop the link."""
        from . import registry

        with self._cv:
            self._stop = True
            self._drop_link()
            self._cv.notify_all()
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join(timeout)
        registry.unregister(self)

    def request_hard_reset(self) -> None:
        """Ask the firmware to reset, as pressing the reset button would (any thread)."""
        with self._cv:
            self._reset_requested = True
            self._cv.notify_all()

    # -- host side ---------------------------------------------------------------------------
    def attach(self) -> "Link":
        """Plug in the USB cable: return the host end of a new link.

        Raises:
            LinkDown: the board is not powered.
        """
        self._booted.wait(5.0)
        with self._cv:
            if not self.powered or self._stop or not self._booted.is_set():
                raise LinkDown(f"emulated camera {self.serial_number} is not powered")
            self._drop_link()
            self._link = Link(self, self._generation, FaultInjector(self.faults))
            self._ide_mode = False
            return self._link

    def _drop_link(self) -> None:
        if self._link is not None:
            self._link._dead = True
        self._link = None
        self._generation += 1
        self._tx.clear()
        self._cv.notify_all()

    # -- firmware side (called from the firmware thread) -------------------------------------
    def check(self) -> None:
        """Raise what the host or the power switch asked for: PowerOff, HardReset, Ctrl-C."""
        if self._stop:
            raise PowerOff()
        if self._reset_requested:
            raise HardReset()
        if self._interrupt_pending:
            self._interrupt_pending = False
            raise KeyboardInterrupt()

    def getc(self) -> int:
        """Block until the host sent a byte and return it."""
        self.notify_booted()
        with self._cv:
            while not self._rx:
                if self._stop:
                    raise PowerOff()
                if self._reset_requested:
                    raise HardReset()
                self._cv.wait(1.0)
            byte = self._rx[0]
            del self._rx[0]
            return byte

    def write(self, data: bytes) -> None:
        """Send bytes to the host; dropped if no host is attached (like CDC without DTR)."""
        if not data:
            return
        with self._cv:
            while True:
                if self._stop:
                    raise PowerOff()
                if self._reset_requested:
                    raise HardReset()
                if self._link is None or self._ide_mode:
                    return
                if len(self._tx) < _TX_LIMIT:
                    break
                if self._interrupt_armed and self._interrupt_pending:
                    self._interrupt_pending = False
                    raise KeyboardInterrupt()
                self._cv.wait(1.0)
            self._tx += data
            self._cv.notify_all()

    @contextmanager
    def interrupt_armed(self) -> Iterator[None]:
        """While active, a Ctrl-C from the host raises KeyboardInterrupt instead of being read."""
        with self._cv:
            self._interrupt_armed += 1
        self.notify_booted()
        try:
            yield
        finally:
            with self._cv:
                self._interrupt_armed -= 1
                self._interrupt_pending = False

    def usb_reenumerate(self) -> None:
        """The board reset: the host's link dies, buffers are lost, the port appears anew."""
        from . import registry

        with self._cv:
            self._drop_link()
            self._rx.clear()
            self._reset_requested = False
            self._interrupt_pending = False
            self._interrupt_armed = 0
            self._booted.clear()
        self.fs.reload()  # the USB drive's host-side writes become visible to the camera
        registry.unregister(self)  # re-registered by notify_booted() once it has rebooted

    def port_info(self):
        """A pyserial ``ListPortInfo`` describing this board, for port selection and reconnect."""
        from serial.tools.list_ports_common import ListPortInfo

        info = ListPortInfo(f"emu://nicla?serial={self.serial_number}", skip_link_detection=True)
        info.vid, info.pid = USB_VID, self.pid
        info.serial_number = self.serial_number
        info.manufacturer, info.product = USB_MANUFACTURER, USB_PRODUCT
        info.description = USB_PRODUCT
        info.hwid = info.usb_info()
        return info


class Link:
    """The host end of one USB enumeration of an :class:`Emulator` (thread-safe)."""

    def __init__(self, board: Emulator, generation: int, faults: FaultInjector) -> None:
        self._board = board
        self._generation = generation
        self._faults = faults
        self._dead = False

    @property
    def alive(self) -> bool:
        return not self._dead and self._board._generation == self._generation

    def _check_alive(self) -> None:
        if not self.alive:
            raise LinkDown("the emulated camera disconnected (reset, bootloader or unplugged)")

    @property
    def in_waiting(self) -> int:
        with self._board._cv:
            self._check_alive()
            return len(self._board._tx)

    def read(self, size: int, timeout: float | None) -> bytes:
        """Read up to ``size`` bytes, waiting at most ``timeout`` seconds (None: forever)."""
        board = self._board
        with board._cv:
            if not board._cv.wait_for(lambda: board._tx or not self.alive, timeout):
                return b""
            self._check_alive()
            budget = self._faults.budget()
            n = min(size, len(board._tx)) if budget is None else min(size, len(board._tx), budget)
            chunk = bytes(board._tx[:n])
            del board._tx[:n]
            board._cv.notify_all()
            if budget is not None and self._faults.budget() == 0 and n == budget:
                data = self._faults.apply(chunk)
                board._drop_link()
                return data
            return self._faults.apply(chunk)

    def write(self, data: bytes) -> int:
        """Deliver bytes to the firmware; a Ctrl-C while code runs becomes KeyboardInterrupt."""
        board = self._board
        with board._cv:
            self._check_alive()
            if board._ide_mode:
                return len(data)
            for byte in data:
                if byte == 0x03 and board._interrupt_armed:
                    board._interrupt_pending = True  # ctrl-C: interrupt the running code
                else:
                    board._rx.append(byte)
            board._cv.notify_all()
        return len(data)

    def reset_input_buffer(self) -> None:
        with self._board._cv:
            if self.alive:
                self._board._tx.clear()
                self._board._cv.notify_all()

    def set_baudrate(self, baudrate: int) -> None:
        """SET_LINE_CODING: flushes both buffers; 1200 → bootloader, 921600/12M → IDE mode."""
        board = self._board
        with board._cv:
            self._check_alive()
            board._rx.clear()
            board._tx.clear()
            board._ide_mode = baudrate in IDE_BAUDS
            board._cv.notify_all()
        if baudrate == BOOTLOADER_BAUD:
            board.power_off()  # the board jumps to DFU: the CDC port vanishes

    def close(self) -> None:
        """Unplug: the firmware keeps running, its output is dropped."""
        with self._board._cv:
            if self.alive:
                self._board._drop_link()
            self._dead = True


#: Every board of this process. A firmware thread left running at interpreter exit would be
#: killed inside OpenCV's C++ code, which aborts the process ("FATAL: exception not
#: rethrown"); so every board is powered off, and its thread joined, before that.
_LIVE: "weakref.WeakSet[Emulator]" = weakref.WeakSet()


@atexit.register
def _power_off_all() -> None:
    for board in list(_LIVE):
        board.power_off(timeout=2.0)
