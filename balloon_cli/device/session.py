"""Running a camera script that streams lines, for as long as the user and the link allow.

`balloon sample` and `balloon record` both run a script that prints one line per frame
until it is done, the user presses Ctrl-C, or the USB link drops. This module is that
loop, written once; the callers decide what a line means and what to save.
"""

from __future__ import annotations

from collections.abc import Callable

from .errors import DeviceError

DONE, INTERRUPTED, DISCONNECTED, STOPPED = "done", "interrupted", "disconnected", "stopped"


class LineSplitter:
    """Joins output chunks into lines (bytes, without the newline) and hands each on.

    A long line that arrives in many chunks is not re-scanned from its start each time.
    """

    def __init__(self, on_line: Callable[[bytes], None]) -> None:
        self._on_line = on_line
        self._buffer = bytearray()

    def feed(self, chunk: bytes) -> None:
        start = len(self._buffer)
        self._buffer += chunk
        cut = self._buffer.rfind(b"\n", start)
        if cut == -1:
            return
        lines = bytes(self._buffer[:cut]).split(b"\n")
        del self._buffer[:cut + 1]
        for line in lines:
            self._on_line(line)


class StopStream(Exception):
    """Raised by an ``on_line`` callback to end the stream early (a disk that filled up):
    the camera's script is interrupted and :func:`stream_script` returns ``stopped``."""


def stream_script(transport, script: str, on_line: Callable[[bytes], None], *,
                  keep_output: bool = True) -> tuple[str, DeviceError | None]:
    """Run `script` on the camera, handing each complete output line to `on_line`.

    Args:
        transport: an open :class:`~balloon_cli.device.Transport`.
        keep_output: False for scripts that print more than should be held in memory.

    Returns:
        (how it stopped: ``done``, ``interrupted`` (Ctrl-C; the camera's script is
        interrupted too), ``stopped`` (the callback raised :class:`StopStream`; likewise)
        or ``disconnected``, the DeviceError that ended it or None).
        A torn last line is never handed on.
    """
    splitter = LineSplitter(on_line)
    try:
        transport.exec(script, on_output=splitter.feed, keep_output=keep_output)
    except (KeyboardInterrupt, StopStream) as exc:
        try:
            transport.interrupt(timeout=2.0)
        except (DeviceError, OSError):
            pass  # the camera may be gone as well; what arrived is still the caller's
        return (STOPPED if isinstance(exc, StopStream) else INTERRUPTED), None
    except DeviceError as exc:
        return DISCONNECTED, exc
    return DONE, None
