"""The robot link: the binary track packet the camera sends to the flight controller over UART.

Each frame the camera's main.py writes one fixed-size packet (24 bytes, little-endian) to its
UART; the robot decodes it with this module (Python) or with ``firmware_templates/
balloon_link.h`` (C, for an Arduino or ESP32). The camera side is
``firmware_templates/_link.py.j2``.

Packet, version 1::

    off size type field
      0  2   -    sync 0xBA 0x11
      2  1   u8   version = 1
      3  1   u8   flags: bit0 TRACKING (lock held after this frame), bit1 BLOB (blob chosen);
                  the other bits are 0
      4  1   u8   target: id of the active colour target, 0..7
      5  1   u8   dt: ms since the previous frame's snapshot, saturating at 255; 0 on frame 0
      6  2   u16  frame counter, 0 at boot, wraps at 65536
      8  2   i16  x: track x in 1/16 px (round(x*16), clamped); 0 when not tracking
     10  2   i16  y: the same for y
     12  2   u16  r: uncertainty radius in 1/16 px (round(r*16), clamped); 0 when not tracking
     14  8   u16  bx, by, bw, bh: the chosen blob's box in px; 0 when no blob
     22  2   u16  CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF) of bytes 0..21

``round`` is Python's (half to even; MicroPython's is the same). Scaling by 16 is exact in
binary floating point, so the camera's float32 and the host's float64 quantise alike.

Command, robot to camera: the ASCII line ``T<id>\\n`` (``\\r\\n`` accepted) with one digit
0..7 selects target <id>; any other line is ignored. The target field of the packets that
follow is the acknowledgement.

Example::

    import serial                      # pyserial, or any source of bytes
    from balloon_cli.link import Decoder, select_command

    port = serial.Serial("/dev/ttyUSB0", 115200, timeout=0.1)
    port.write(select_command(1))
    dec = Decoder()
    while True:
        for pkt in dec.feed(port.read(256)):
            if pkt.tracking:
                print(pkt.frame, pkt.x, pkt.y, pkt.radius)

Pure standard library: a robot-side program may copy this file alone.
"""

from __future__ import annotations

import binascii
import math
import operator
import struct
from dataclasses import dataclass

SYNC = b"\xba\x11"
VERSION = 1
PACKET_SIZE = 24
SCALE = 16
MAX_TARGETS = 8

FLAG_TRACKING = 0x01
FLAG_BLOB = 0x02

#: The 22 bytes before the CRC (sync as two u8).
_BODY = struct.Struct("<BBBBBBHhhHHHHH")
_CRC = struct.Struct("<H")
_I16 = (-32768, 32767)
_U16 = (0, 65535)


class LinkError(ValueError):
    """Bytes that are not one valid version-1 track packet."""


def _crc(data: bytes) -> int:
    # CRC-16/CCITT-FALSE, as balloon_cli.firmware.linecheck.crc16; not imported from there
    # so that this file stands alone on a robot.
    return binascii.crc_hqx(data, 0xFFFF)


def quantise(value: float, *, unsigned: bool = False) -> int:
    """``round(value * 16)`` clamped to int16 (or uint16 with `unsigned`, for the radius).

    Infinities clamp to the range's ends; NaN quantises to 0 (as on the camera, which must
    not raise in its loop).
    """
    lo, hi = _U16 if unsigned else _I16
    v = value * SCALE
    if v >= hi:
        return hi
    if v <= lo:
        return lo
    if v != v:  # NaN
        return 0
    return round(v)


def _is_int(value: object) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _as_int(name: str, value: object) -> int:
    """An int from an integer type (numpy's too), never from a float."""
    try:
        return operator.index(value)
    except TypeError:
        raise ValueError(f"{name} = {value!r} must be an integer") from None


def _check_scaled(name: str, value: object, lo: int, hi: int) -> None:
    if not isinstance(value, (int, float)) or isinstance(value, bool):
        raise ValueError(f"{name} must be a number, not {type(value).__name__}")
    scaled = value * SCALE
    if not math.isfinite(scaled) or scaled != int(scaled):
        raise ValueError(f"{name} = {value!r} is not a multiple of 1/{SCALE}; "
                         f"use packet_from_track to quantise it")
    if not lo <= scaled <= hi:
        raise ValueError(f"{name} = {value!r} is out of range {lo / SCALE}..{hi / SCALE}")


@dataclass(frozen=True)
class TrackPacket:
    """One decoded packet (what the camera said about one frame).

    `x`, `y`, `radius` are pixels, quantised to 1/16, and None when not tracking; `box` is
    (bx, by, bw, bh) in pixels, None when no blob was chosen.
    """

    frame: int
    tracking: bool
    x: float | None
    y: float | None
    radius: float | None
    box: tuple[int, int, int, int] | None
    target: int
    dt_ms: int

    def __post_init__(self) -> None:
        if not _is_int(self.frame) or not 0 <= self.frame <= 65535:
            raise ValueError(f"frame = {self.frame!r} must be an int in 0..65535")
        if not isinstance(self.tracking, bool):
            raise ValueError(f"tracking = {self.tracking!r} must be a bool")
        fields = (("x", self.x, _I16), ("y", self.y, _I16), ("radius", self.radius, _U16))
        if self.tracking:
            for name, value, (lo, hi) in fields:
                if value is None:
                    raise ValueError(f"{name} must be given while tracking")
                _check_scaled(name, value, lo, hi)
        else:
            for name, value, _ in fields:
                if value is not None:
                    raise ValueError(f"{name} = {value!r} must be None when not tracking")
        if self.box is not None:
            if not isinstance(self.box, tuple) or len(self.box) != 4 or not all(
                    _is_int(v) and 0 <= v <= 65535 for v in self.box):
                raise ValueError(f"box = {self.box!r} must be None or 4 ints in 0..65535")
        if not _is_int(self.target) or not 0 <= self.target < MAX_TARGETS:
            raise ValueError(f"target = {self.target!r} must be an int in 0..{MAX_TARGETS - 1}")
        if not _is_int(self.dt_ms) or not 0 <= self.dt_ms <= 255:
            raise ValueError(f"dt_ms = {self.dt_ms!r} must be an int in 0..255")

    @property
    def flags(self) -> int:
        """The flags byte: bit0 TRACKING, bit1 BLOB."""
        return (FLAG_TRACKING if self.tracking else 0) | (FLAG_BLOB if self.box is not None else 0)


def packet_from_track(frame: int, tracking: bool, x: float | None, y: float | None,
                      radius: float | None, box: tuple[int, int, int, int] | None,
                      target: int, dt_ms: int | None) -> TrackPacket:
    """The packet the camera sends for a frame, from unquantised values (as main.py has them).

    The frame is taken mod 65536, `dt_ms` clamped to 0..255 (None, frame 0's, is 0); x, y
    and radius are quantised (and ignored when not tracking).

    Raises:
        ValueError: a target out of 0..7, a box that is not 4 ints in 0..65535, a frame,
            target, dt or box value that is not an integer, or a missing x/y/radius while
            tracking.
    """
    dt = 0 if dt_ms is None else min(max(_as_int("dt_ms", dt_ms), 0), 255)
    if tracking:
        if x is None or y is None or radius is None:
            raise ValueError("x, y and radius must be given while tracking")
        qx, qy, qr = (quantise(x) / SCALE, quantise(y) / SCALE,
                      quantise(radius, unsigned=True) / SCALE)
    else:
        qx = qy = qr = None
    if box is not None:
        box = tuple(_as_int("box", v) for v in box)
    return TrackPacket(frame=_as_int("frame", frame) % 65536, tracking=bool(tracking), x=qx,
                       y=qy, radius=qr, box=box, target=_as_int("target", target), dt_ms=dt)


def encode(packet: TrackPacket) -> bytes:
    """The 24 bytes of `packet`."""
    if packet.tracking:
        x16, y16, r16 = (round(packet.x * SCALE), round(packet.y * SCALE),
                         round(packet.radius * SCALE))
    else:
        x16 = y16 = r16 = 0
    box = packet.box if packet.box is not None else (0, 0, 0, 0)
    body = _BODY.pack(SYNC[0], SYNC[1], VERSION, packet.flags, packet.target, packet.dt_ms,
                      packet.frame, x16, y16, r16, *box)
    return body + _CRC.pack(_crc(body))


def _problem(window: bytes) -> tuple[str, str] | None:
    """(counter kind, message) of what is wrong with a 24-byte window starting with SYNC."""
    if window[2] != VERSION:
        return "version", f"version {window[2]} (expected {VERSION})"
    got = _CRC.unpack_from(window, 22)[0]
    want = _crc(window[:22])
    if got != want:
        return "crc", f"CRC 0x{got:04X} != 0x{want:04X} computed"
    if window[3] & ~(FLAG_TRACKING | FLAG_BLOB):
        return "field", f"flags 0x{window[3]:02X} has reserved bits set"
    if window[4] >= MAX_TARGETS:
        return "field", f"target {window[4]} out of range 0..{MAX_TARGETS - 1}"
    return None


def _unpack(window: bytes) -> TrackPacket:
    (_s0, _s1, _v, flags, target, dt, frame, x16, y16, r16,
     bx, by, bw, bh) = _BODY.unpack_from(window)
    tracking = bool(flags & FLAG_TRACKING)
    return TrackPacket(
        frame=frame, tracking=tracking,
        x=x16 / SCALE if tracking else None, y=y16 / SCALE if tracking else None,
        radius=r16 / SCALE if tracking else None,
        box=(bx, by, bw, bh) if flags & FLAG_BLOB else None, target=target, dt_ms=dt)


def decode(data: bytes) -> TrackPacket:
    """Exactly one packet.

    Raises:
        LinkError: naming what is wrong: length, sync, version, CRC, or a field (reserved
            flag bits, target out of range).
    """
    data = bytes(data)
    if len(data) != PACKET_SIZE:
        raise LinkError(f"a packet is {PACKET_SIZE} bytes, got {len(data)}")
    if data[:2] != SYNC:
        raise LinkError(f"bad sync {data[:2].hex()} (expected {SYNC.hex()})")
    problem = _problem(data)
    if problem is not None:
        raise LinkError("bad " + problem[1])
    return _unpack(data)


class Decoder:
    """Packets from a byte stream cut anywhere (chunks of any size).

    Hunts for SYNC, takes 24 bytes and checks version, CRC and fields; a rejected candidate
    loses only its first byte, and the hunt resumes after it (so a fake sync in garbage
    cannot swallow a real packet that starts inside its 24 bytes). At most 23 bytes are
    kept between calls.

    Counters: `packets` (valid ones), `bad_version`, `bad_crc`, `bad_field` (rejected
    candidates), `skipped_bytes` (bytes discarded while hunting, including the first byte
    of every rejected candidate). Every byte fed is in a packet, skipped, or `buffered`.
    """

    def __init__(self) -> None:
        self._buf = b""
        self.packets = 0
        self.bad_crc = 0
        self.bad_version = 0
        self.bad_field = 0
        self.skipped_bytes = 0

    @property
    def buffered(self) -> int:
        """Bytes held for a packet not yet complete."""
        return len(self._buf)

    def feed(self, data: bytes) -> list[TrackPacket]:
        """The packets completed by `data` (possibly none)."""
        buf = self._buf + bytes(data)
        out = []
        pos = 0
        n = len(buf)
        while True:
            i = buf.find(SYNC, pos)
            if i < 0:
                # keep a trailing first sync byte: its second may come next
                keep = n - 1 if n > pos and buf[n - 1] == SYNC[0] else n
                self.skipped_bytes += keep - pos
                pos = keep
                break
            self.skipped_bytes += i - pos
            pos = i
            if n - i < PACKET_SIZE:
                break
            window = buf[i:i + PACKET_SIZE]
            problem = _problem(window)
            if problem is None:
                out.append(_unpack(window))
                self.packets += 1
                pos = i + PACKET_SIZE
            else:
                kind = problem[0]
                if kind == "version":
                    self.bad_version += 1
                elif kind == "crc":
                    self.bad_crc += 1
                else:
                    self.bad_field += 1
                self.skipped_bytes += 1
                pos = i + 1
        self._buf = buf[pos:]
        return out

    def stats(self) -> dict[str, int]:
        """The counters, and the bytes buffered."""
        return {"packets": self.packets, "bad_crc": self.bad_crc,
                "bad_version": self.bad_version, "bad_field": self.bad_field,
                "skipped_bytes": self.skipped_bytes, "buffered": self.buffered}


def select_command(target: int) -> bytes:
    """The command that selects `target` (``select_command(1) == b"T1\\n"``).

    Raises:
        ValueError: a target out of 0..7.
    """
    if not _is_int(target) or not 0 <= target < MAX_TARGETS:
        raise ValueError(f"target = {target!r} must be an int in 0..{MAX_TARGETS - 1}")
    return b"T%d\n" % target


def parse_command(line: bytes) -> int | None:
    """The target a command line selects, as the camera reads it; None if it is not one.

    `line` may end with ``\\n`` or ``\\r\\n``. Exactly ``T`` and one digit 0..7.
    """
    line = bytes(line)
    if line.endswith(b"\n"):
        line = line[:-1]
    if line.endswith(b"\r"):
        line = line[:-1]
    if len(line) == 2 and line[0] == 0x54 and 0x30 <= line[1] < 0x30 + MAX_TARGETS:
        return line[1] - 0x30
    return None


__all__ = ["FLAG_BLOB", "FLAG_TRACKING", "MAX_TARGETS", "PACKET_SIZE", "SCALE", "SYNC",
           "VERSION", "Decoder", "LinkError", "TrackPacket", "decode", "encode",
           "packet_from_track", "parse_command", "quantise", "select_command"]
