"""Fuzz tests of everything that reads what a camera or a labelling tool wrote: the sampler's
`S,` lines, main.py's `F,` lines and header, `balloon record`'s frame lines and header, and
the truth files (plain CSV, MOTChallenge gt.txt, CVAT XML, boxes CSV).

Arbitrary text or bytes never raise anything but the documented error (the line decoders
return None; the truth readers raise TruthError with one line), valid lines and files read
back what was written, and one changed character of a checked line never yields a different
frame (a CRC-16 detects every error of one byte).
"""

from __future__ import annotations

import binascii
import math
import tempfile
from pathlib import Path

from hypothesis import HealthCheck, assume, example, given, settings
from hypothesis import strategies as st

from balloon_cli.errors import TruthError
from balloon_cli.firmware import monitor, record, sample
from balloon_cli.firmware.linecheck import line_crc
from balloon_cli.truth.boxes import Box, load_boxes
from balloon_cli.truth.formats import detect_format, load

FUZZ = settings(max_examples=200, deadline=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
#: Text that looks like the lines and files read here, and anything else.
LINEISH = st.one_of(
    st.text(max_size=160),
    st.text(alphabet="SFJR0123456789,-.+_ e\r\t\x00\x04", max_size=160),
    st.lists(st.sampled_from(["S", "F", "J", "R", ",", "-", "1", "23", "127", "-128", "",
                              "1.5", "nan", "1e9", "\u0663", "9" * 5000]),
             max_size=40).map(",".join),
)
int8 = st.integers(-128, 127)
counters = st.integers(0, 10**9)


def _tmp(name: str, data: bytes) -> Path:
    path = Path(tempfile.mkdtemp(prefix="fuzz-")) / name
    path.write_bytes(data)
    return path


def _change_one_char(text: str, at: int, char: str) -> str:
    at %= len(text)
    assume(text[at] != char)
    return text[:at] + char + text[at + 1:]


# -- the sampler's S, lines ----------------------------------------------------------------
def _sample_line(frame: int, ms: int, pairs) -> str:
    body = "S," + ",".join(str(v) for v in [frame, ms] + [x for p in pairs for x in p])
    return f"{body},{line_crc(body)}"


@FUZZ
@given(LINEISH)
@example("S," + ",".join(["1"] * 20) + "," + "9" * 5000)
def test_sample_line_decoder_never_raises(text):
    assert sample.parse_frame_line(text) is None or \
        isinstance(sample.parse_frame_line(text), sample.SampleFrame)


@FUZZ
@given(counters, counters, st.lists(st.tuples(int8, int8), min_size=9, max_size=9))
def test_sample_lines_round_trip(frame, ms, pairs):
    got = sample.parse_frame_line(_sample_line(frame, ms, pairs))
    assert got == sample.SampleFrame(frame, ms, tuple(pairs))


@FUZZ
@given(counters, counters, st.lists(st.tuples(int8, int8), min_size=9, max_size=9),
       st.integers(0, 10**6), st.characters(min_codepoint=0, max_codepoint=127))
def test_one_changed_character_of_a_sample_line_is_caught(frame, ms, pairs, at, char):
    good = sample.SampleFrame(frame, ms, tuple(pairs))
    bad = _change_one_char(_sample_line(frame, ms, pairs), at, char)
    assert sample.parse_frame_line(bad) in (None, good)


# -- main.py's F, lines and header --------------------------------------------------------------
@FUZZ
@given(LINEISH, st.sampled_from([1, 2]))
@example("F,1,,0,,,,,,,,," + "9" * 5000, 2)
@example("F," + "9" * 5000 + ",,0,,,,,,,,", 2)
def test_frame_line_decoder_never_raises(text, fmt):
    got = monitor.parse_frame_line(text, fmt)
    assert got is None or isinstance(got, monitor.FrameLine)
    crafted = text.rpartition(",")[0] if "," in text else text   # a body with a valid check
    got = monitor.parse_frame_line(f"{crafted},{monitor.line_check(crafted, fmt)}", fmt)
    assert got is None or isinstance(got, monitor.FrameLine)


@FUZZ
@given(st.sampled_from([1, 2]), st.integers(0, 10**6),
       st.one_of(st.none(), st.integers(0, 10**5)), st.booleans(),
       st.tuples(st.floats(-1e3, 1e3), st.floats(-1e3, 1e3), st.floats(0, 1e3)),
       st.one_of(st.none(), st.tuples(st.integers(0, 320), st.integers(0, 240),
                                      st.integers(1, 320), st.integers(1, 240))),
       st.floats(0, 1e5))
def test_frame_lines_round_trip_in_both_formats(fmt, n, dt, tracking, xyr, box, score):
    x, y, r = xyr if tracking else (None, None, None)
    body = monitor.frame_line_body(n, dt, tracking, x, y, r, box, score if box else None)
    got = monitor.parse_frame_line(f"{body},{monitor.line_check(body, fmt)}", fmt)
    assert got == monitor.FrameLine(n, dt, tracking, x, y, r, box, score if box else None)


@FUZZ
@given(st.integers(0, 10**6), st.integers(0, 10**5), st.floats(-1e3, 1e3),
       st.integers(0, 10**6), st.characters(min_codepoint=0, max_codepoint=127))
def test_one_changed_character_of_a_frame_line_is_caught(n, dt, x, at, char):
    body = monitor.frame_line_body(n, dt, True, x, 2.0, 1.5, (1, 2, 3, 4), 9.5)
    good = monitor.parse_frame_line(f"{body},{monitor.line_check(body)}")
    assert good is not None
    bad = _change_one_char(f"{body},{monitor.line_check(body)}", at, char)
    assert monitor.parse_frame_line(bad) in (None, good)


@FUZZ
@given(LINEISH, st.sampled_from([monitor.HEADER_MARKER, monitor.TARGET_MARKER]))
@example("BALLOON-MAIN {[]: 1}", monitor.HEADER_MARKER)
@example("BALLOON-MAIN {{1: 2}}", monitor.HEADER_MARKER)
@example("BALLOON-MAIN " + "[" * 10000, monitor.HEADER_MARKER)
def test_header_decoder_never_raises(text, marker):
    for line in (text, f"{marker} {text}"):
        got = monitor.parse_header(line, marker)
        assert got is None or isinstance(got, dict)


@FUZZ
@given(st.dictionaries(st.text(max_size=10), st.one_of(st.integers(), st.text(max_size=10),
                                                       st.booleans(), st.none()),
                       max_size=6))
def test_headers_round_trip(header):
    assert monitor.parse_header(f"{monitor.HEADER_MARKER} {header!r}") == header


# -- balloon record's frame lines and header ---------------------------------------------------
frames_strategy = st.builds(record.Frame, frame=counters, t_ms=counters, raw=st.booleans(),
                            data=st.binary(max_size=600))


@FUZZ
@given(st.one_of(st.binary(max_size=200), LINEISH.map(lambda t: t.encode("utf-8", "replace"))),
       st.sampled_from([(2, "crc32"), (1, "crc32"), (1, "sum32")]))
@example(b"J,1,2,3,AAAA," + b"9" * 5000, (2, "crc32"))
@example(b"J," + b"9" * 5000 + b",1,0,,0", (1, "crc32"))
def test_record_line_decoder_never_raises(data, fmt):
    got = record.parse_frame_line(data, *fmt)
    assert got is None or isinstance(got, record.Frame)
    body = data.rpartition(b",")[0]
    crafted = b"%s,%d" % (body, binascii.crc_hqx(body, 0xFFFF))   # a valid check
    got = record.parse_frame_line(crafted, *fmt)
    assert got is None or isinstance(got, record.Frame)


@FUZZ
@given(frames_strategy, st.sampled_from([(2, "crc32"), (1, "crc32"), (1, "sum32")]))
def test_record_lines_round_trip(frame, fmt):
    assert record.parse_frame_line(record.format_frame_line(frame, *fmt), *fmt) == frame


@FUZZ
@given(frames_strategy, st.integers(0, 10**6), st.integers(0, 255))
def test_one_changed_byte_of_a_record_line_is_caught(frame, at, byte):
    """The CRC-16 covers the frame number and time too (format 1 checked the data only)."""
    line = record.format_frame_line(frame)
    at %= len(line)
    assume(line[at] != byte)
    bad = line[:at] + bytes([byte]) + line[at + 1:]
    assert record.parse_frame_line(bad) in (None, frame)


@FUZZ
@given(st.one_of(st.binary(max_size=200), LINEISH.map(lambda t: t.encode("utf-8", "replace"))))
@example(b"BALLOON-RECORD {[]: 1}")
@example(b"BALLOON-RECORD {'format': [], 'check': {}}")
@example(b"BALLOON-RECORD \xff\xfe{")
def test_record_header_decoder_never_raises(data):
    for line in (data, b"BALLOON-RECORD " + data):
        header = record.parse_header(line)
        assert header is None or isinstance(header, dict)
        if header is not None:
            fmt, check = record.header_format(header)
            assert fmt in (1, record.LINE_FORMAT)
            assert check in (record.FORMAT1_CHECKS if fmt == 1 else record.LINE_CHECKS)


@FUZZ
@given(st.integers(120, 640), st.integers(80, 480), st.booleans(), st.integers(1, 100))
def test_record_headers_round_trip(w, h, raw, quality):
    for check in record.LINE_CHECKS:
        new = {"width": w, "height": h, "raw": raw, "quality": quality, "format": 2,
               "check": check}
        assert record.parse_header(f"BALLOON-RECORD {new!r}".encode()) == new
        assert record.header_format(new) == (2, check)
    old = {"width": w, "height": h, "raw": raw, "quality": quality, "check": "sum32"}
    assert record.header_format(record.parse_header(f"BALLOON-RECORD {old!r}".encode())) \
        == (1, "sum32")


# -- truth files ------------------------------------------------------------------------------
TRUTHISH = st.one_of(
    st.text(max_size=300),
    st.text(alphabet="0123456789,.-+\n\r <>/=\"' abcdefghilmnorstuvwxyz_&;!?", max_size=300),
    st.lists(st.sampled_from(["frame,x,y,w,h", "frame,x,y,w,h,visible", "file,label,x,y,w,h",
                              "1,1,10,20,5,5", "0,10,20,5,5,1", "0,,,,,0", "a.png,green,1,2,3,4",
                              "nan", "inf", "-1", "1e400", "\"", "\r", "\x00", "\ufeff",
                              "<annotations>", "</annotations>", "<image id=\"0\">", "</image>",
                              "<box label=\"g\" xtl=\"1\" ytl=\"2\" xbr=\"3\" ybr=\"4\"/>",
                              "<track id=\"1\" label=\"g\">", "</track>",
                              "<box frame=\"0\" xtl=\"1\" ytl=\"2\" xbr=\"3\" ybr=\"4\"/>",
                              "<!DOCTYPE a [<!ENTITY e \"x\">]>", "&e;"]),
             max_size=25).map("\n".join),
)


def _loads_or_truth_error(read, *args, **kwargs):
    try:
        return read(*args, **kwargs)
    except TruthError as exc:
        assert "\n" not in str(exc) and str(exc)
        return None


@FUZZ
@given(st.one_of(TRUTHISH.map(lambda t: t.encode("utf-8")), st.binary(max_size=300)),
       st.sampled_from(["gt.txt", "truth.csv", "a.xml"]),
       st.sampled_from([None, "mot", "csv", "cvat"]),
       st.sampled_from([{}, {"truth_id": 1}, {"truth_label": "g"}]))
@example(b"frame,x,y,w,h\r0,1,2,3,4\r", "t.csv", None, {})   # CR line ends (classic Mac)
@example(b"frame,x,y,w,h\n0,1,2,3,\"4\r5\"\n", "t.csv", None, {})
@example(b"<annotations>" + b"<a>" * 2000, "a.xml", None, {})
def test_truth_readers_raise_only_truth_error(data, name, fmt, options):
    table = _loads_or_truth_error(load, _tmp(name, data), format=fmt, **options)
    if table is not None:
        assert len(table) > 0 and table.box_xywh_px.shape == (len(table), 4)
        assert table.visible.dtype == bool and (table.frame >= 0).all()
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError:
        return
    assert detect_format(name, text) in ("mot", "csv", "cvat")


@FUZZ
@given(st.one_of(TRUTHISH.map(lambda t: t.encode("utf-8")), st.binary(max_size=300)))
@example(b"file,label,x,y,w,h\r a.png,green,1,2,3,4\r")
@example(b"file,label,x,y,w,h\n" + b"a" * 200_000 + b",g,1,2,3,4\n")
@example(b"file,label,x,y,w,h\n\"a.png,g,1,2,3,4\n")
def test_boxes_reader_raises_only_truth_error(data):
    table = _loads_or_truth_error(load_boxes, _tmp("boxes.csv", data))
    if table is not None:
        assert table.frames and all(isinstance(b, Box) for v in table.frames.values() for b in v)


finite = st.floats(-1e4, 1e4, allow_nan=False)
sizes = st.floats(0.5, 1e3, allow_nan=False)
boxes_by_frame = st.dictionaries(st.integers(0, 500), st.one_of(st.none(),
                                 st.tuples(finite, finite, sizes, sizes)), min_size=1, max_size=12)


def _expected(rows):
    return {f: (None if b is None else tuple(b)) for f, b in rows.items()}


def _read_back(table):
    out = {}
    for f, box, vis in zip(table.frame.tolist(), table.box_xywh_px.tolist(),
                           table.visible.tolist()):
        out[f] = tuple(box) if vis else None
        if not vis:
            assert all(math.isnan(v) for v in box)
    return out


@FUZZ
@given(boxes_by_frame, st.booleans())
def test_truth_csv_round_trips(rows, with_visible):
    lines = ["frame,x,y,w,h" + (",visible" if with_visible else "")]
    for f, b in rows.items():
        cells = [repr(v) for v in b] if b else ["", "", "", ""]
        lines.append(",".join([str(f), *cells] + ([str(int(b is not None))] if with_visible
                                                 else [])))
    table = load(_tmp("truth.csv", ("\n".join(lines) + "\n").encode()))
    assert table.format == "csv" and _read_back(table) == _expected(rows)


@FUZZ
@given(boxes_by_frame, st.integers(1, 99))
def test_mot_gt_round_trips(rows, oid):
    lines = [f"{f + 1},{oid},{b[0]!r},{b[1]!r},{b[2]!r},{b[3]!r},1,1,1.0"
             for f, b in sorted(rows.items()) if b is not None]
    assume(lines)
    table = load(_tmp("gt.txt", ("\n".join(lines) + "\n").encode()))
    last = max(f for f, b in rows.items() if b is not None)
    want = {f: None for f in range(last + 1)}
    want.update({f: tuple(b) for f, b in rows.items() if b is not None})
    assert table.format == "mot" and _read_back(table) == want


@FUZZ
@given(st.dictionaries(st.integers(0, 500), st.one_of(
    st.none(), st.tuples(finite, finite, sizes, sizes)), min_size=1, max_size=12))
def test_cvat_xml_round_trips(rows):
    images = []
    want = {}
    for f, b in sorted(rows.items()):
        box = ""
        if b is not None:
            xtl, ytl, w, h = b
            xbr, ybr = xtl + w, ytl + h
            assume(xbr > xtl and ybr > ytl)
            box = (f'<box label="balloon" occluded="0" xtl="{xtl!r}" ytl="{ytl!r}" '
                   f'xbr="{xbr!r}" ybr="{ybr!r}"></box>')
            want[f] = (xtl, ytl, xbr - xtl, ybr - ytl)
        else:
            want[f] = None
        images.append(f'<image id="{f}" name="frame_{f:06d}.png" width="320" height="240">'
                      f'{box}</image>')
    assume(any(b is not None for b in rows.values()))
    text = '<?xml version="1.0"?>\n<annotations>\n<version>1.1</version>\n' + \
        "\n".join(images) + "\n</annotations>\n"
    table = load(_tmp("annotations.xml", text.encode()))
    assert table.format == "cvat" and table.image_size_wh == (320, 240)
    assert _read_back(table) == want


@FUZZ
@given(st.dictionaries(st.from_regex(r"[a-z]{1,8}_[0-9]{1,4}\.png", fullmatch=True),
                       st.lists(st.tuples(st.sampled_from(["green", "red", "purple"]), finite,
                                          finite, sizes, sizes), max_size=3),
                       min_size=1, max_size=8))
def test_boxes_files_round_trip(frames):
    lines = ["file,label,x,y,w,h"]
    for name, boxes in frames.items():
        if not boxes:
            lines.append(f"{name},none,0,0,0,0")
        for label, x, y, w, h in boxes:
            lines.append(f"{name},{label},{x!r},{y!r},{w!r},{h!r}")
    table = load_boxes(_tmp("boxes.csv", ("\n".join(lines) + "\n").encode()))
    assert table.frames == {name: tuple(Box(*b) for b in boxes)
                            for name, boxes in frames.items()}
