"""`--trace`: every byte on the serial link, as hex and text, to a sink the caller chooses.

When a sink is set (:func:`set_trace`; the CLI's ``balloon --trace FILE`` or ``--trace -``
for stderr), :func:`balloon_cli.device.ports.open_port` wraps each port it opens in a
:class:`TracedPort`, so whatever reads or writes it (the transport, the monitor, flash)
is seen. One line per 16 bytes: direction (``>`` to the camera, ``<`` from it), the byte
count so far in that direction, the hex and the printable text (``.`` for others), as
esptool's ``--trace`` or a hexdump shows them. Core code does not print: the sink does.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

_sink: Callable[[str], None] | None = None


def set_trace(sink: Callable[[str], None] | None) -> None:
    """Send every later port's traffic to `sink` (one call per line); None turns it off."""
    global _sink
    _sink = sink


def tracing() -> Callable[[str], None] | None:
    """The current sink, or None."""
    return _sink


def format_bytes(direction: str, offset: int, data: bytes) -> list[str]:
    """The trace lines of `data` sent (``>``) or received (``<``) at byte `offset`."""
    lines = []
    for k in range(0, len(data), 16):
        chunk = data[k:k + 16]
        hexes = " ".join(f"{b:02x}" for b in chunk)
        text = "".join(chr(b) if 32 <= b < 127 else "." for b in chunk)
        lines.append(f"{direction} {offset + k:08x}  {hexes:<47}  |{text}|")
    return lines


class TracedPort:
    """A pyserial port that reports its reads and writes to a sink; everything else is the
    port's own."""

    def __init__(self, port: Any, sink: Callable[[str], None]) -> None:
        object.__setattr__(self, "_port", port)
        object.__setattr__(self, "_sink", sink)
        object.__setattr__(self, "_counts", {">": 0, "<": 0})

    def _report(self, direction: str, data: bytes) -> None:
        for line in format_bytes(direction, self._counts[direction], bytes(data)):
            self._sink(line)
        self._counts[direction] += len(data)

    def read(self, size: int = 1) -> bytes:
        data = self._port.read(size)
        if data:
            self._report("<", data)
        return data

    def write(self, data: bytes) -> int | None:
        self._report(">", data)
        return self._port.write(data)

    def __getattr__(self, name: str) -> Any:
        return getattr(self._port, name)

    def __setattr__(self, name: str, value: Any) -> None:
        setattr(self._port, name, value)


__all__ = ["TracedPort", "format_bytes", "set_trace", "tracing"]
