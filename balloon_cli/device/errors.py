"""Typed errors of the device layer, all :class:`~balloon_cli.errors.DeviceError`.

The CLI catches ``DeviceError`` (a ``BalloonError``) in one place; code that wants to react to one
case (a timeout, a traceback on the camera, a dropped link) catches the subclass.
"""

from __future__ import annotations

from balloon_cli.errors import DeviceError

__all__ = ["DeviceError", "DeviceTimeout", "RemoteError", "ConnectionLost", "ProtocolError"]


class DeviceTimeout(DeviceError):
    """The camera did not answer within the allowed time."""


class ConnectionLost(DeviceError):
    """The serial link went away (unplugged, reset, or the port was closed)."""


class ProtocolError(DeviceError):
    """The camera answered bytes that do not fit the raw-REPL protocol (noise, wrong mode)."""


class RemoteError(DeviceError):
    """Code sent to the camera raised an exception there.

    Attributes:
        exc_type: the exception's type name on the device, e.g. ``"OSError"``.
        exc_message: the text after ``"<type>: "`` on the traceback's last line (may be empty).
        traceback: the device's full traceback text (ANSI stripped, ``\\n`` line ends).
        stdout: what the code printed before it failed.
    """

    def __init__(self, traceback: str, stdout: bytes = b"") -> None:
        self.traceback = traceback
        self.stdout = stdout
        last = _last_line(traceback)
        exc_type, sep, exc_message = last.partition(":")
        if not sep or " " in exc_type.strip():
            exc_type, exc_message = "Error", last
        self.exc_type = exc_type.strip()
        self.exc_message = exc_message.strip()
        super().__init__(f"the camera raised {last}", _hint_for(self.exc_type, self.exc_message))

    @property
    def last_line(self) -> str:
        """The traceback's last line, e.g. ``"OSError: [Errno 2] ENOENT"``."""
        return _last_line(self.traceback)


def _last_line(text: str) -> str:
    lines = [line.strip() for line in text.splitlines() if line.strip()]
    return lines[-1] if lines else "an exception"


def _hint_for(exc_type: str, message: str) -> str | None:
    if exc_type == "KeyboardInterrupt":
        return "the script was interrupted (Ctrl-C)"
    if exc_type == "OSError" and "ENOENT" in message:
        return "the file or directory does not exist on the camera's /flash"
    if exc_type == "OSError" and "ENOSPC" in message:
        return "the camera's flash is full; remove files with 'balloon' or the OpenMV IDE"
    if exc_type == "MemoryError":
        return "the script needs more RAM than the camera has; use a smaller frame size"
    if exc_type == "ImportError":
        return "the camera firmware lacks this module; check the OpenMV firmware version"
    return None
