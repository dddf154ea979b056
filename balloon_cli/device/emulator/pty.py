"""Serve an emulated camera on a Linux/macOS pseudo-terminal, for external tools (mpremote …).

``serve_pty()`` opens a pty pair, puts the slave in raw mode and pumps bytes between the master
and the board's USB link in two threads until stopped. Tools open the slave path like a real
``/dev/ttyACM0``.
"""

from __future__ import annotations

import errno
import os
import select
import threading
import tty

from .board import Emulator, LinkDown


class PtyServer:
    """A running pty bridge; use as a context manager or call :meth:`stop`.

    Attributes:
        path: the slave device, e.g. ``/dev/pts/7``.
        board: the emulated camera behind it.
    """

    def __init__(self, board: Emulator) -> None:
        self.board = board
        self._master, self._slave = os.openpty()
        tty.setraw(self._slave)
        os.set_blocking(self._master, False)
        self.path = os.ttyname(self._slave)
        self._stop = threading.Event()
        self._link = board.attach()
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

    def _relink(self):
        """After a hard reset the board re-enumerates; plug the pty back in."""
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
                self._link.write(data)
            except LinkDown:
                if self._relink() is None:
                    return
                self._link.write(data)

    def _board_to_host(self) -> None:
        while not self._stop.is_set():
            try:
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

    def stop(self, power_off: bool = True) -> None:
        """Stop pumping, close the pty, and (by default) power the board off."""
        self._stop.set()
        for thread in self._threads:
            thread.join(2.0)
        for fd in (self._master, self._slave):
            try:
                os.close(fd)
            except OSError:
                pass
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
