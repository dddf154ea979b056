"""The check field of the camera's text lines (`F,` per-frame lines of main.py, `S,` sample
lines, `J,`/`R,` frame lines of record.py): CRC-16/CCITT-FALSE (polynomial 0x1021, initial
value 0xFFFF, no reflection) over the UTF-8 bytes of the line before ``,<check>``, written in
decimal.

A sum of the values (the sampler's old check) lets two errors of opposite sign cancel
(frame 24 -> 4 with -22 -> -2), and a byte sum (main.py's old check) misses swapped bytes;
a CRC-16 catches every error of one or two bytes and every burst of up to 16 bits. The
camera computes it with a 16-entry nibble table (``firmware_templates/_crc16.py.j2``), three
times faster than bit by bit in MicroPython (README, "On the camera"); the host uses
``binascii.crc_hqx``, the same CRC.
"""

from __future__ import annotations

import ast
import binascii
from typing import Any


def crc16(data: bytes) -> int:
    """CRC-16/CCITT-FALSE of `data` (``crc16(b"123456789") == 0x29B1``)."""
    return binascii.crc_hqx(data, 0xFFFF)


def line_crc(body: str) -> int:
    """The ``<check>`` of a line whose text before ``,<check>`` is `body`."""
    return crc16(body.encode("utf-8", "replace"))


#: The checks a camera script may announce in its header (``'check'``): ``crc32``, the
#: firmware's ``binascii.crc32`` in hex (C code: cheap even on a 13 kB record line, and at
#: 1 % byte errors a CRC-16 lets about one damaged line in 65,536 through: a few per
#: 100,000 lines), or ``crc16`` in decimal, the fallback of a firmware without crc32.
CHECKS = ("crc32", "crc16")


def check_field(body: bytes, kind: str = "crc16") -> bytes:
    """The ``<check>`` field, as the camera writes it, of a line whose bytes before
    ``,<check>`` are `body` (`kind` one of :data:`CHECKS`)."""
    if kind == "crc32":
        return b"%x" % (binascii.crc32(body) & 0xFFFFFFFF)
    return b"%d" % crc16(body)


def marked_value(line: str, marker: str) -> Any:
    """The value of a line a camera script printed as ``<marker> <repr(value)>`` (a header,
    a result); None when `line` is not one, or it was torn or garbled on the way."""
    if not line.startswith(marker + " "):
        return None
    try:
        return ast.literal_eval(line[len(marker) + 1:].strip())
    except (ValueError, TypeError, SyntaxError, MemoryError, RecursionError):
        return None


__all__ = ["CHECKS", "check_field", "crc16", "line_crc", "marked_value"]
