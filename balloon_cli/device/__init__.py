"""Talking to the camera: raw-REPL transport, port auto-detect, and the emulated camera.

Importing this package registers the ``emu://`` URL scheme with pyserial, so every function that
takes a port also takes ``emu://nicla?video=clip.mp4``.
"""

from __future__ import annotations

import serial as _serial

if "balloon_cli.device" not in _serial.protocol_handler_packages:
    _serial.protocol_handler_packages.append("balloon_cli.device")

from .errors import ConnectionLost, DeviceError, DeviceTimeout, ProtocolError, RemoteError  # noqa: E402

__all__ = [
    "DeviceError", "DeviceTimeout", "RemoteError", "ConnectionLost", "ProtocolError",
]

from .ports import CameraPort, check_baudrate, choose_port, list_cameras, open_port  # noqa: E402
from .transport import FileEntry, Transport, open_transport, strip_ansi  # noqa: E402

__all__ += [
    "CameraPort", "check_baudrate", "choose_port", "list_cameras", "open_port",
    "FileEntry", "Transport", "open_transport", "strip_ansi", "serve_pty", "Emulator",
]


def __getattr__(name: str):
    if name in ("serve_pty", "Emulator"):
        from . import emulator

        return getattr(emulator, name)
    raise AttributeError(name)
