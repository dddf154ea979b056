"""The emulated boards of this process that are "plugged in", keyed by USB serial number.

This is the emulator's ``list_ports``: a board leaves it while it re-enumerates after a reset
and when it is powered off, like a real CDC device leaves ``serial.tools.list_ports``.
"""

from __future__ import annotations

import threading
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from .board import Emulator

_lock = threading.Lock()
_boards: dict[str, "Emulator"] = {}


def register(board: "Emulator") -> None:
    with _lock:
        _boards[board.serial_number] = board


def unregister(board: "Emulator") -> None:
    with _lock:
        if _boards.get(board.serial_number) is board:
            del _boards[board.serial_number]


def find(serial_number: str) -> "Emulator | None":
    """The plugged-in board with this USB serial number, or None."""
    with _lock:
        return _boards.get(serial_number.upper())


def boards() -> list["Emulator"]:
    """All plugged-in emulated boards."""
    with _lock:
        return list(_boards.values())


def comports() -> list:
    """``serial.tools.list_ports.comports()`` for emulated boards (``ListPortInfo`` objects)."""
    return [board.port_info() for board in boards()]


def shutdown_all() -> None:
    """Power off every emulated board of this process (test teardown)."""
    for board in boards():
        board.power_off()
