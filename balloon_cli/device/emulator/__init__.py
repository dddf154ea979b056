"""The emulated camera: an Arduino Nicla Vision with OpenMV 4.x firmware, in software.

A first-class backend, not a mock: it speaks the MicroPython REPL byte for byte and runs real
camera scripts with CPython against fake OpenMV modules fed by a video file (virtual time).

Reach it with ``serial.serial_for_url("emu://nicla?video=clip.mp4")`` (see
:mod:`balloon_cli.device.protocol_emu`) or, for external tools such as mpremote, through a
pseudo-terminal with :func:`serve_pty`. Without any link, :func:`run_headless` runs one
script on a video (what `balloon sim` does).
"""

from __future__ import annotations

from .board import USB_PID_NEW, USB_PID_OLD, USB_VID, Emulator, Link, LinkDown
from .faults import Faults
from .registry import comports, shutdown_all

__all__ = [
    "Emulator", "Link", "LinkDown", "Faults", "USB_VID", "USB_PID_OLD", "USB_PID_NEW",
    "comports", "shutdown_all", "serve_pty", "PtyServer", "run_headless", "HeadlessRun",
    "StopRun",
]


def __getattr__(name: str):
    if name in ("serve_pty", "PtyServer"):
        from . import pty

        return getattr(pty, name)
    if name in ("run_headless", "HeadlessRun", "StopRun"):
        from . import headless

        return getattr(headless, name)
    raise AttributeError(name)
