"""Serve an emulated camera on a Linux/macOS pseudo-terminal, for external tools (mpremote …).

``serve_pty()`` opens a pty pair, puts the slave in raw mode and pumps bytes between the master
and the board's USB link in two threads until stopped. Tools open the slave path like a real
``/dev/ttyACM0``. ``PtyServer(board, bus="uart")`` does the same for the robot's end of the
header UART (``board.uart``), like a USB-serial adapter on the camera's UART4 pins: there the
baud rate a tool sets on the pty (initially 115200) is the host end's, and a rate other than
the camera script's reads garbage, as on the real wire.
"""

from __future__ import annotations

import errno
import os
import re
import select
import struct
import sys
import termios
import threading
import tty

from .board import Emulator, LinkDown

BUSES = ("usb", "uart")
#: The UART pty's baud rate until a tool sets another.
UART_PTY_BAUD = 115_200
_SPEEDS = {getattr(termios, name): int(name[1:]) for name in dir(termios)
           if re.fullmatch(r"B\d+", name)}
_TCGETS2 = 0x802C542A  # Linux: struct termios2, whose c_ospeed holds a BOTHER rate


def tty_baudrate(fd: int) -> int | None:
    """The output baud rate set on the terminal `fd` (None if unknown)."""
    try:
        speed = termios.tcgetattr(fd)[5]
    except termios.error:
        return None
    if speed in _SPEEDS:
        return _SPEEDS[speed] or None
    if sys.platform.startswith("linux") and speed == getattr(termios, "BOTHER", 0o10000):
        import fcntl

        try:
            raw = fcntl.ioctl(fd, _TCGETS2, bytes(44))
        except OSError:
            return None
        return struct.unpack_from("I", raw, 40)[0] or None
    return speed if sys.platform == "darwin" and speed > 0 else None


class PtyServer:
    """A running pty bridge; use as a context manager or call :meth:`stop`.

    Args:
        board: the emulated camera (powered on).
        bus: ``usb``: its USB CDC link (the REPL; re-plugged after every hard reset);
            ``uart``: the robot's end of its header UART wire, at the baud rate set on the pty.

    Attributes:
        path: the slave device, e.g. ``/dev/pts/7``.
        board: the emulated camera behind it.
        bus: which of its links the pty carries.
    """

    def __init__(self, board: Emulator, *, bus: str = "usb") -> None:
        if bus not in BUSES:
            raise ValueError(f"bus must be one of {', '.join(BUSES)}, got {bus!r}")
        self.board = board
        self.bus = bus
        self._master, self._slave = os.openpty()
        tty.setraw(self._slave)
        self._baud = None
        if bus == "uart":
            attrs = termios.tcgetattr(self._slave)
            attrs[4] = attrs[5] = getattr(termios, f"B{UART_PTY_BAUD}")
            termios.tcsetattr(self._slave, termios.TCSANOW, attrs)
        os.set_blocking(self._master, False)
        self.path = os.ttyname(self._slave)
        self._stop = threading.Event()
        self._link = self._attach()
        self._threads = [
            threading.Thread(target=self._host_to_board, name="pty-in", daemon=True),
            threading.Thread(target=self._board_to_host, name="pty-out", daemon=True),
        ]
        for thread in self._threads:
            thread.start()

    def __enter__(self) -> "PtyServer":
        return self

    def __exit__(self, *exc) -> None:
        self.stop()

    def _attach(self):
        if self.bus == "usb":
            return self.board.attach()
        self._baud = tty_baudrate(self._slave)
        return self.board.uart.attach(baudrate=self._baud)

    def _follow_baud(self) -> None:
        """UART: a tool changed the pty's baud rate; the host end of the wire follows."""
        if self.bus == "uart":
            baud = tty_baudrate(self._slave)
            if baud != self._baud:
                self._baud = baud
                self._link.set_baudrate(baud)

    def _relink(self):
        """After a hard reset the board re-enumerates; plug the pty back in. (The UART wire
        survives resets: its link only dies if another host end took the wire.)"""
        if self.bus == "uart":
            return None
        while not self._stop.is_set():
            try:
                self._link = self.board.attach()
                return self._link
            except LinkDown:
                if not self.board.powered:
                    self._stop.wait(0.05)
                    if not self.board.powered:
                        return None
        return None

    def _host_to_board(self) -> None:
        while not self._stop.is_set():
            try:
                ready, _, _ = select.select([self._master], [], [], 0.05)
                if not ready:
                    continue
                data = os.read(self._master, 4096)
            except BlockingIOError:
                continue
            except OSError:
                self._stop.wait(0.05)  # EIO while no client holds the slave open
                continue
            if not data:
                continue
            try:
                self._follow_baud()
                self._link.write(data)
            except LinkDown:
                if self._relink() is None:
                    return
                self._link.write(data)

    def _board_to_host(self) -> None:
        while not self._stop.is_set():
            try:
                self._follow_baud()
                data = self._link.read(4096, 0.05)
            except LinkDown:
                if self._relink() is None:
                    return
                continue
            view = memoryview(data)
            while view and not self._stop.is_set():
                try:
                    written = os.write(self._master, view)
                    view = view[written:]
                except BlockingIOError:
                    self._stop.wait(0.005)  # the client is not reading: wait for room
                except OSError as exc:
                    if exc.errno in (errno.EIO, errno.EAGAIN):
                        break
                    raise

    def stop(self, power_off: bool | None = None) -> None:
        """Stop pumping, close the pty, and power the board off (default: if this pty
        carries its USB link; a UART pty just unplugs the wire)."""
        self._stop.set()
        for thread in self._threads:
            thread.join(2.0)
        for fd in (self._master, self._slave):
            try:
                os.close(fd)
            except OSError:
                pass
        if self.bus == "uart":
            self._link.close()
        if power_off is None:
            power_off = self.bus == "usb"
        if power_off:
            self.board.power_off()


def serve_pty(video: str | None = None, *, fps: float | None = None, board: Emulator | None = None,
              **options) -> PtyServer:
    """Power on an emulated camera and serve it on a new pseudo-terminal.

    Args:
        video: what the camera sees (video file or image-sequence pattern); None: synthetic.
        fps: frame rate of the video in virtual time.
        board: serve this board instead of creating one (then ``video``/``options`` are unused).
        **options: more :class:`Emulator` arguments (``raw_paste``, ``flash_dir``, ``realtime``…).

    Returns:
        The running :class:`PtyServer`; connect to ``server.path``.

    Example:
        >>> with serve_pty() as server:  # doctest: +SKIP
        ...     subprocess.run(["mpremote", "connect", server.path, "exec", "print(1)"])
    """
    if board is None:
        board = Emulator(video=video, fps=fps, **options)
    board.power_on()
    return PtyServer(board)
