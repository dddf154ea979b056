"""What every part of the emulated board shares and nothing else: the firmware's version,
the two signals that unwind the firmware thread, and the error of a dead host-side link.

A leaf module (it imports nothing of the emulator), so the board, the REPL, the runtime and
the fake modules can all use it without importing each other.
"""

from __future__ import annotations

#: The OpenMV firmware the emulated board reports (banner, ``omv.version()``).
OPENMV_VERSION = (4, 8, 1)
MICROPYTHON_VERSION = "1.25.0"


class PowerOff(BaseException):
    """Unwinds the firmware thread when the board is switched off."""


class HardReset(BaseException):
    """Unwinds the firmware thread for ``machine.reset()``; the board then reboots."""


class LinkDown(OSError):
    """A host end of the emulated board is gone: the USB link (hard reset, bootloader, fault
    injection or power off) or the UART wire's host end (unplugged or cut by a fault)."""
