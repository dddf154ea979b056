"""The robot link (balloon_cli/link.py): the 24-byte UART track packet, its stream decoder,
the target command, and the C decoder (firmware_templates/balloon_link.h) compiled with the
system compiler and fed the same streams: it must decode the same packets with the same
counters as the Python one."""

from __future__ import annotations

import random
import shutil
import struct
import subprocess
import sys
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from balloon_cli import link
from balloon_cli.firmware.linecheck import crc16
from balloon_cli.link import (
    MAX_TARGETS,
    PACKET_SIZE,
    SYNC,
    Decoder,
    LinkError,
    TrackPacket,
    decode,
    encode,
    packet_from_track,
    parse_command,
    quantise,
    select_command,
)

HEADER = Path(__file__).resolve().parents[1] / "firmware_templates" / "balloon_link.h"


def _pkt(frame=0, tracking=True, x=1.5, y=-2.25, r=3.0, box=(1, 2, 3, 4), target=0, dt=33):
    return packet_from_track(frame, tracking, x, y, r, box, target, dt)


def _sample_packets(n: int, seed: int = 1) -> list[TrackPacket]:
    rnd = random.Random(seed)
    out = []
    for i in range(n):
        tracking = rnd.random() < 0.7
        box = (rnd.randrange(240), rnd.randrange(160), rnd.randrange(1, 80),
               rnd.randrange(1, 80)) if rnd.random() < 0.6 else None
        out.append(packet_from_track(
            i * 7, tracking, rnd.uniform(-50, 290), rnd.uniform(-50, 210), rnd.uniform(0, 90),
            box, rnd.randrange(MAX_TARGETS), None if i == 0 else rnd.randrange(0, 400)))
    return out


def _with_crc(body: bytes) -> bytes:
    return body[:22] + struct.pack("<H", crc16(body[:22]))


# --- the packet ----------------------------------------------------------------------------
def test_constants_and_layout():
    assert (SYNC, link.VERSION, PACKET_SIZE, link.SCALE, MAX_TARGETS) == \
        (b"\xba\x11", 1, 24, 16, 8)
    p = packet_from_track(65537, True, -3.03, 100.5, 2.5, (10, 20, 30, 40), 5, 17)
    data = encode(p)
    assert len(data) == 24
    fields = struct.unpack("<2sBBBBHhhHHHHHH", data)
    assert fields == (SYNC, 1, 0b11, 5, 17, 1, -48, 1608, 40, 10, 20, 30, 40, crc16(data[:22]))
    # not tracking, no blob: every position field is 0
    q = packet_from_track(3, False, 12.0, 13.0, 4.0, None, 0, None)
    assert struct.unpack("<2sBBBBHhhHHHHHH", encode(q))[1:13] == (1, 0, 0, 0, 3) + (0,) * 7
    # a hand-checked packet (CRC computed independently of binascii)
    body = bytes.fromhex("ba1101" + "00" * 19)
    assert encode(packet_from_track(0, False, None, None, None, None, 0, None)) == \
        body + struct.pack("<H", _crc_bitwise(body))


def _crc_bitwise(data: bytes) -> int:
    crc = 0xFFFF
    for byte in data:
        crc ^= byte << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1021) & 0xFFFF if crc & 0x8000 else (crc << 1) & 0xFFFF
    return crc


def test_round_trip_every_field():
    cases = [
        _pkt(),
        _pkt(frame=65535, x=-2048.0, y=2047.9375, r=4095.9375, box=(65535,) * 4, target=7,
             dt=255),
        _pkt(tracking=False, box=None, dt=None),
        _pkt(tracking=False),            # a blob without a lock
        _pkt(box=None),                  # a lock coasting without a blob
        _pkt(x=0.0, y=0.0, r=0.0, box=(0, 0, 0, 0)),
    ] + _sample_packets(200)
    for p in cases:
        data = encode(p)
        assert len(data) == PACKET_SIZE and decode(data) == p
        assert data[3] == p.flags == (1 if p.tracking else 0) | (2 if p.box else 0)


def test_quantise_rounds_half_to_even_and_clamps():
    assert quantise(1.5 / 16) == 2 and quantise(2.5 / 16) == 2 and quantise(-0.5 / 16) == 0
    assert quantise(-1.5 / 16) == -2 and quantise(0.1) == 2 and quantise(-3.03) == -48
    assert quantise(2047.9375) == 32767 and quantise(32767.5 / 16) == 32767   # rounds up
    assert quantise(-2048.0) == -32768 and quantise(-2048.5) == -32768
    assert quantise(1e300) == 32767 and quantise(float("-inf")) == -32768
    assert quantise(float("nan")) == 0 and quantise(float("nan"), unsigned=True) == 0
    assert quantise(-1.0, unsigned=True) == 0 and quantise(4095.9375, unsigned=True) == 65535
    assert quantise(5000.0, unsigned=True) == 65535 and quantise(3000.0) == 32767
    assert quantise(120) == 1920          # legacy profiles report ints
    assert all(isinstance(quantise(v), int) for v in (0.3, 7, float("inf"), float("nan")))


def test_packet_from_track_is_what_the_camera_sends():
    p = packet_from_track(65536 + 9, True, 10.04, -0.01, -1.0, [1, 2, 3, 4], 2, 1000)
    assert (p.frame, p.x, p.y, p.radius, p.box, p.dt_ms) == (9, 10.0625, 0.0, 0.0,
                                                            (1, 2, 3, 4), 255)
    assert packet_from_track(0, True, 1, 2, 3, None, 0, None).dt_ms == 0
    assert packet_from_track(0, True, 1, 2, 3, None, 0, -4).dt_ms == 0
    q = packet_from_track(5, False, 1.0, 2.0, 3.0, None, 1, 12)
    assert (q.x, q.y, q.radius, q.tracking) == (None, None, None, False)
    with pytest.raises(ValueError, match="while tracking"):
        packet_from_track(0, True, None, 1.0, 1.0, None, 0, 0)
    with pytest.raises(ValueError, match="target = 8"):
        packet_from_track(0, False, None, None, None, None, 8, 0)
    with pytest.raises(ValueError, match="box"):
        packet_from_track(0, False, None, None, None, (0, 0, 70000, 1), 0, 0)
    with pytest.raises(ValueError, match="box = 2.5 must be an integer"):
        packet_from_track(0, False, None, None, None, (0, 0, 2.5, 1), 0, 0)
    with pytest.raises(ValueError, match="frame = 1.0 must be an integer"):
        packet_from_track(1.0, False, None, None, None, None, 0, 0)
    import numpy as np  # a base dependency

    assert packet_from_track(np.int64(3), True, np.float32(1.5), np.float64(2.0), 1.0,
                             tuple(np.array([1, 2, 3, 4])), np.uint8(2), np.int32(9)) == \
        packet_from_track(3, True, 1.5, 2.0, 1.0, (1, 2, 3, 4), 2, 9)


@pytest.mark.parametrize("changes, message", [
    ({"frame": 65536}, "frame = 65536 must be an int in 0..65535"),
    ({"frame": -1}, "frame"),
    ({"tracking": 1}, "tracking = 1 must be a bool"),
    ({"x": 0.01}, "x = 0.01 is not a multiple of 1/16"),
    ({"y": 2048.0}, "y = 2048.0 is out of range"),
    ({"radius": -0.0625}, "radius = -0.0625 is out of range"),
    ({"radius": None}, "radius must be given while tracking"),
    ({"x": float("nan")}, "not a multiple"),
    ({"tracking": False}, "x = 1.5 must be None when not tracking"),
    ({"box": (1, 2, 3)}, "box"),
    ({"box": [1, 2, 3, 4]}, "box"),
    ({"box": (1, 2, 3, -4)}, "box"),
    ({"target": 8}, "target = 8 must be an int in 0..7"),
    ({"target": True}, "target"),
    ({"dt_ms": 256}, "dt_ms = 256 must be an int in 0..255"),
])
def test_track_packet_refuses_what_the_wire_cannot_carry(changes, message):
    fields = dict(frame=1, tracking=True, x=1.5, y=2.0, radius=1.0, box=None, target=0,
                  dt_ms=3)
    fields.update(changes)
    with pytest.raises(ValueError, match=message.replace(".", r"\.").replace("(", r"\(")):
        TrackPacket(**fields)


def test_decode_names_what_is_wrong():
    data = encode(_pkt())
    assert isinstance(LinkError("x"), ValueError)
    with pytest.raises(LinkError, match="24 bytes, got 23"):
        decode(data[:-1])
    with pytest.raises(LinkError, match="24 bytes, got 25"):
        decode(data + b"\0")
    with pytest.raises(LinkError, match="bad sync ba12"):
        decode(b"\xba\x12" + data[2:])
    with pytest.raises(LinkError, match=r"bad version 2 \(expected 1\)"):
        decode(_with_crc(data[:2] + b"\x02" + data[3:]))
    with pytest.raises(LinkError, match="bad CRC"):
        decode(data[:-1] + bytes([data[-1] ^ 1]))
    with pytest.raises(LinkError, match="reserved bits"):
        decode(_with_crc(data[:3] + b"\x07" + data[4:]))
    with pytest.raises(LinkError, match="target 8 out of range"):
        decode(_with_crc(data[:4] + b"\x08" + data[5:]))
    assert decode(bytearray(data)) == decode(memoryview(data)) == _pkt()


def test_not_tracking_and_no_blob_ignore_the_position_bytes():
    """A receiver reads x/y/r only with TRACKING and the box only with BLOB."""
    data = encode(_pkt(tracking=False, box=None))
    noisy = _with_crc(data[:8] + bytes(range(1, 15)) + data[22:])
    p = decode(noisy)
    assert (p.x, p.y, p.radius, p.box) == (None, None, None, None)


def test_the_crc_catches_every_single_bit_flip():
    for p in (_pkt(), _pkt(tracking=False, box=None), *_sample_packets(5, seed=9)):
        data = encode(p)
        for bit in range(PACKET_SIZE * 8):
            bad = bytearray(data)
            bad[bit // 8] ^= 1 << (bit % 8)
            with pytest.raises(LinkError):
                decode(bytes(bad))
            assert Decoder().feed(bytes(bad)) == []


# --- the stream decoder --------------------------------------------------------------------
def _chunks(data: bytes, rnd: random.Random, most: int) -> list[bytes]:
    out, i = [], 0
    while i < len(data):
        n = rnd.randint(1, most)
        out.append(data[i:i + n])
        i += n
    return out


def test_decoder_over_random_chunkings():
    packets = _sample_packets(60)
    stream = b"".join(encode(p) for p in packets)
    rnd = random.Random(5)
    for most in (1, 2, 3, 23, 24, 25, 100, len(stream)):
        dec = Decoder()
        got = [p for c in _chunks(stream, rnd, most) for p in dec.feed(c)]
        assert got == packets
        assert dec.stats() == {"packets": 60, "bad_crc": 0, "bad_version": 0, "bad_field": 0,
                               "skipped_bytes": 0, "buffered": 0}


def _torture_stream() -> tuple[bytes, list[TrackPacket]]:
    """Garbage, a torn packet, a corrupted one, fake syncs; and the packets that survive."""
    p = _sample_packets(9, seed=3)
    e = [encode(x) for x in p]
    corrupt = bytearray(e[3])
    corrupt[12] ^= 0x40
    v2 = _with_crc(e[6][:2] + b"\x02" + e[6][3:])
    field = _with_crc(e[6][:4] + b"\x09" + e[6][5:])
    stream = (b"hello\xba\xba\x00\x11garbage" + e[0]
              + e[1][:10] + e[2]                        # torn: the rest never came
              + bytes(corrupt) + e[4]                   # a corrupted byte
              + b"\xba\x11\x01\x03" + e[5]              # a fake sync right before a packet
              + b"\xba\x11" + e[6][:7] + e[7]           # a sync in garbage, inside the window
              + v2 + field + b"\xba\x11\xba" + e[8]     # version 2, target 9, a false start
              + b"\xba\x11\x01\x00\x00")                # a packet still arriving
    return stream, [p[0], p[2], p[4], p[5], p[7], p[8]]


def test_decoder_resyncs_after_garbage_and_fake_syncs():
    stream, expected = _torture_stream()
    dec = Decoder()
    assert dec.feed(stream) == expected
    s = dec.stats()
    assert s["packets"] == 6 and s["bad_version"] >= 1 and s["bad_field"] == 1
    assert s["bad_crc"] >= 3 and s["buffered"] == 5
    # every byte is in a packet, skipped, or buffered
    assert s["packets"] * 24 + s["skipped_bytes"] + s["buffered"] == len(stream)
    rnd = random.Random(11)
    for _ in range(20):
        again = Decoder()
        assert [x for c in _chunks(stream, rnd, 30) for x in again.feed(c)] == expected
        assert again.stats() == s


def test_a_fake_sync_cannot_swallow_a_real_packet():
    pkt = encode(_pkt(frame=42))
    for lead in range(1, 24):   # the fake candidate's window overlaps the packet's start
        fake = (SYNC + bytes([1]) + b"\x00" * 30)[:lead]
        dec = Decoder()
        assert dec.feed(fake + pkt) == [_pkt(frame=42)], lead


def test_the_buffer_stays_bounded():
    rnd = random.Random(2)
    dec = Decoder()
    alphabet = [0xBA, 0x11, 0x01, 0x00, 0xFF]
    fed = 0
    for _ in range(2000):
        chunk = bytes(rnd.choice(alphabet) for _ in range(rnd.randint(0, 90)))
        dec.feed(chunk)
        fed += len(chunk)
        assert dec.buffered < PACKET_SIZE
    s = dec.stats()
    assert s["packets"] * 24 + s["skipped_bytes"] + s["buffered"] == fed
    assert s["bad_version"] + s["bad_crc"] > 100
    dec.feed(b"\x00" * 100_000)
    assert dec.buffered == 0
    dec.feed(b"\x00\xba")
    assert dec.buffered == 1   # a trailing first sync byte waits for its second


@settings(max_examples=300, deadline=None)
@given(st.binary(max_size=400), st.lists(st.integers(1, 50), max_size=40))
def test_feed_never_raises_and_chunking_changes_nothing(data, cuts):
    whole = Decoder()
    expected = whole.feed(data)
    dec, got, i = Decoder(), [], 0
    for n in cuts:
        got += dec.feed(data[i:i + n])
        i += n
    got += dec.feed(data[i:])
    assert got == expected and dec.stats() == whole.stats()
    s = whole.stats()
    assert s["packets"] * 24 + s["skipped_bytes"] + s["buffered"] == len(data)
    assert s["buffered"] < 24


_packets = st.builds(
    packet_from_track, st.integers(0, 10**6), st.booleans(),
    st.floats(-3000, 3000), st.floats(-3000, 3000), st.floats(-10, 5000),
    st.none() | st.tuples(*[st.integers(0, 65535)] * 4), st.integers(0, MAX_TARGETS - 1),
    st.none() | st.integers(-10, 1000))


@settings(max_examples=200, deadline=None)
@given(st.lists(_packets, min_size=1, max_size=12), st.data())
def test_a_clean_stream_decodes_fully_however_it_is_cut(packets, data):
    stream = b"".join(encode(p) for p in packets)
    cuts = sorted(data.draw(st.lists(st.integers(0, len(stream)), max_size=30)))
    dec, got, last = Decoder(), [], 0
    for c in cuts + [len(stream)]:
        got += dec.feed(stream[last:c])
        last = c
    assert got == packets
    assert [decode(encode(p)) for p in packets] == packets
    assert dec.stats()["skipped_bytes"] == 0 and dec.buffered == 0


# --- the command ---------------------------------------------------------------------------
def test_select_and_parse_command():
    assert select_command(1) == b"T1\n"
    for t in range(MAX_TARGETS):
        cmd = select_command(t)
        assert parse_command(cmd) == parse_command(cmd[:-1] + b"\r\n") == t
        assert parse_command(cmd[:-1]) == t
    for bad in (-1, 8, 99, True, 1.0, "1"):
        with pytest.raises(ValueError, match="target"):
            select_command(bad)
    for junk in (b"", b"T", b"Tx\n", b"T8\n", b"T99\n", b"T07\n", b"t1\n", b" T1\n",
                 b"T1 \n", b"T1\n\n", b"T1\r\r\n", b"\xffT1\n", b"T\xb1\n", b"X1\n"):
        assert parse_command(junk) is None, junk


def test_link_imports_only_the_standard_library():
    code = ("import sys; import balloon_cli.link; "
            "bad = [m for m in sys.modules if m.split('.')[0] in "
            "('numpy', 'serial', 'cv2', 'jinja2', 'rich', 'typer')]; "
            "mods = [m for m in sys.modules if m.startswith('balloon_cli.')]; "
            "print(bad, mods)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout.strip()
    assert out == "[] ['balloon_cli.link']"


def test_link_py_works_copied_alone(tmp_path):
    """A robot-side program may copy link.py alone: it runs without site-packages."""
    shutil.copy(link.__file__, tmp_path / "link.py")
    code = ("import sys; sys.path.insert(0, sys.argv[1]); import link; "
            "d = link.Decoder(); "
            "p = link.packet_from_track(1, True, 2.0, 3.0, 4.0, None, 2, 9); "
            "print(d.feed(b'junk' + link.encode(p)) == [p], d.stats()['skipped_bytes'])")
    out = subprocess.run([sys.executable, "-S", "-I", "-c", code, str(tmp_path)],
                         capture_output=True, text=True, check=True).stdout.strip()
    assert out == "True 4"


# --- the C decoder (tests/conftest.py builds it: the c_decoder fixture) -------------------
def test_the_c_decoder_decodes_what_python_decodes(c_decoder):
    stream, expected = _torture_stream()
    lines, extra = c_decoder.run(stream)
    assert lines == c_decoder.expected(stream)
    assert len(lines) == len(expected) + 1
    assert lines[-1].split()[1] == "6"
    assert extra == [f"C {t} 3 84 {48 + t} 10 0" for t in range(8)] + \
        ["C 8 0", "C 9 0", f"K {0x29B1}"]   # "T<t>\n\0"; the CRC's check value


def test_the_c_decoder_on_clean_and_random_streams(c_decoder):
    packets = _sample_packets(300, seed=4)
    clean = b"".join(encode(p) for p in packets)
    lines, _ = c_decoder.run(clean)
    assert lines == c_decoder.expected(clean) and lines[-1] == "S 300 0 0 0 0 0"
    rnd = random.Random(8)
    e = [encode(p) for p in packets]
    for trial in range(30):
        parts = []
        for pkt in e[trial * 10:(trial + 1) * 10]:
            roll = rnd.random()
            if roll < 0.2:
                parts.append(bytes(rnd.choice([0xBA, 0x11, 0x01, 0x00, 0x07, 0xFF])
                                   for _ in range(rnd.randint(1, 40))))
            elif roll < 0.35:
                pkt = pkt[:rnd.randint(1, 23)]
            elif roll < 0.5:
                b = bytearray(pkt)
                b[rnd.randrange(24)] ^= 1 << rnd.randrange(8)
                pkt = bytes(b)
            parts.append(pkt)
        stream = b"".join(parts)
        assert c_decoder.run(stream)[0] == c_decoder.expected(stream), trial
    noise = bytes(rnd.choice([0xBA, 0x11, 0x01, 0x00]) for _ in range(20000))
    assert c_decoder.run(noise)[0] == c_decoder.expected(noise)


def test_the_header_compiles_as_cpp_for_arduino(tmp_path, c_decoder):
    """Arduino sketches are C++: the header must compile there too."""
    cxx = c_decoder.compiler("c++", "g++", "clang++")
    (tmp_path / "t.cpp").write_text(c_decoder.program)
    proc = subprocess.run([cxx, "-std=c++11", "-Wall", "-Wextra", "-Werror", "-pedantic",
                           "-I", str(HEADER.parent), "-c", str(tmp_path / "t.cpp"),
                           "-o", str(tmp_path / "t.o")], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr


def test_the_header_uses_no_heap_or_stdio():
    text = HEADER.read_text()
    includes = [line.split()[1] for line in text.splitlines() if line.startswith("#include")]
    assert includes == ["<stdint.h>"]
    for word in ("malloc", "printf", "free("):
        assert word not in text.split("*/", 1)[1], word   # outside the usage comment
