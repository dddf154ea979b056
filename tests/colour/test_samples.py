from __future__ import annotations

import hashlib
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from balloon_cli.colour.samples import format_csv, parse_text, read_samples, write_csv
from balloon_cli.errors import SampleError


def write(tmp_path: Path, name: str, content: str | bytes) -> Path:
    path = tmp_path / name
    if isinstance(content, str):
        path.write_text(content, encoding="utf-8")
    else:
        path.write_bytes(content)
    return path


def test_legacy_format(tmp_path: Path):
    path = write(tmp_path, "g.txt", "(-23, 15), (-24, 16), (-22, 14),\n(1, 2), (3, 4), (5, 6),\n")
    s = read_samples(path)
    assert s.format == "legacy"
    np.testing.assert_array_equal(s.ab, [[-23, 15], [-24, 16], [-22, 14], [1, 2], [3, 4], [5, 6]])
    assert s.sources == (("g.txt", hashlib.sha256(path.read_bytes()).hexdigest()),)
    assert s.lines_skipped == 0 and s.skipped_summary() is None


def test_legacy_junk_lines_are_counted_with_line_numbers(tmp_path: Path):
    text = ("(1, 2), (3, 4), (5, 6),\n"
            "garbage from the REPL\n"
            "(7, 8), (9,\n"          # torn line
            "\n"
            "(10, 11), (12, 13), (14, 15),\n"
            "(1, x), (2, 3),\n")     # not a number
    s = read_samples(write(tmp_path, "g.txt", text))
    assert s.n == 6
    assert s.lines_skipped == 3
    assert s.skipped_examples == (("g.txt", 2), ("g.txt", 3), ("g.txt", 6))
    assert s.skipped_summary() == "skipped 3 unreadable lines (first: g.txt:2, g.txt:3, g.txt:6)"


def test_csv_with_optional_columns(tmp_path: Path):
    text = "a,b,frame,row,col,side,t\n-20,14,0,10,14,center,0.0\n-21.5,15,0,10,15,center,0.0\n"
    s = read_samples(write(tmp_path, "s.csv", text))
    assert s.format == "csv"
    np.testing.assert_array_equal(s.ab, [[-20, 14], [-21.5, 15]])


def test_csv_column_order_bom_crlf_and_junk(tmp_path: Path):
    text = "\ufeffside,B,A\r\nleft,1,2\r\nleft,oops,3\r\nleft,4\r\nleft,5,6\r\n"
    s = read_samples(write(tmp_path, "s.csv", text))
    np.testing.assert_array_equal(s.ab, [[2, 1], [6, 5]])
    assert [line for _, line in s.skipped_examples] == [3, 4]


def test_only_first_few_skipped_lines_are_kept(tmp_path: Path):
    text = "a,b\n" + "x,y\n" * 20 + "1,2\n"
    s = read_samples(write(tmp_path, "s.csv", text))
    assert s.lines_skipped == 20 and len(s.skipped_examples) == 5 and s.n == 1


def test_several_files_are_concatenated(tmp_path: Path):
    a = write(tmp_path, "a.csv", "a,b\n1,2\n")
    b = write(tmp_path, "b.txt", "(3, 4), (5, 6),\n")
    s = read_samples([a, b])
    assert s.format == "mixed" and s.n == 3 and [n for n, _ in s.sources] == ["a.csv", "b.txt"]


@pytest.mark.parametrize(
    ("content", "message"),
    [
        ("", "{p}: the file is empty (record samples with: balloon sample -o FILE.csv)"),
        ("\n  \n", "{p}: the file is empty (record samples with: balloon sample -o FILE.csv)"),
        ("a,b\nx,y\n", "{p}: no usable (a, b) pair (1 unreadable lines) (a CSV needs numeric a,b "
                       "columns; legacy lines look like (a, b), (a, b),)"),
        ("hello world\n", "{p}:1: not a sample file: the first line is neither a CSV header with "
                          "columns a,b nor (a, b) tuples (a CSV starts with a header line such "
                          "as: a,b)"),
        ("a,b\n1,2\nnan,3\n", "{p}:3: a = nan is not a finite number (remove the line or "
                              "re-sample)"),
        ("(1, 2), (3, inf),\n", "{p}:1: b = inf is not a finite number (remove the line or "
                                "re-sample)"),
        (b"a,b\n1,2\n\xff\xfe\n", "{p}:3: not UTF-8 text (undecodable byte 0xff at offset 8) "
                                  "(is this a sample file? balloon reads CSV or (a, b) text)"),
    ],
)
def test_bad_files_give_one_clear_error(tmp_path: Path, content, message):
    path = write(tmp_path, "bad.csv", content)
    with pytest.raises(SampleError) as info:
        read_samples(path)
    assert str(info.value) == message.format(p=path)


def test_missing_file_and_directory(tmp_path: Path):
    with pytest.raises(SampleError, match="sample file .*none.csv not found"):
        read_samples(tmp_path / "none.csv")
    with pytest.raises(SampleError, match="is a directory, not a sample file"):
        read_samples(tmp_path)


def test_write_csv_round_trips(tmp_path: Path):
    ab = np.array([[-23.0, 15.0], [1.5, -2.25]])
    path = tmp_path / "out.csv"
    write_csv(path, ab, {"frame": [0, 1], "side": ["left", "left"]})
    assert path.read_text().splitlines()[0] == "a,b,frame,side"
    np.testing.assert_array_equal(read_samples(path).ab, ab)
    with pytest.raises(ValueError, match="unknown sample column 'colour'"):
        format_csv(ab, {"colour": [1, 2]})


def test_real_legacy_file(shared_data: Path):
    s = read_samples(shared_data / "samples" / "green_center.txt")
    assert s.format == "legacy" and s.n == 11274 and s.lines_skipped == 0
    assert s.ab.mean(axis=0) == pytest.approx([-23.083, 15.279], abs=5e-4)


# ----------------------------------------------------------------------------- junk in, never a crash

junk_text = st.text(st.sampled_from(list("(),- \n\t0123456789.abAB,nfi\x00\"'e+") + ["\u00e9"]),
                    max_size=300)


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(junk_text)
def test_property_parsers_never_crash_on_junk(text):
    for candidate in (text, "a,b\n" + text, "(1, 2),\n" + text):
        try:
            fmt, ab, skipped = parse_text(candidate, "junk")
        except SampleError:
            continue
        assert fmt in ("csv", "legacy")
        assert ab.ndim == 2 and ab.shape[1] == 2 and np.isfinite(ab).all()
        assert all(isinstance(n, int) and n >= 1 for n in skipped)


@settings(max_examples=100, deadline=None)
@given(st.lists(st.tuples(st.integers(-128, 127), st.integers(-128, 127)), min_size=1,
                max_size=50),
       st.lists(st.integers(0, 60), max_size=5))
def test_property_legacy_pairs_survive_junk_lines(pairs, junk_at):
    lines = [f"({a}, {b})," for a, b in pairs]
    for pos in sorted(junk_at, reverse=True):
        lines.insert(min(pos, len(lines)), "Traceback (most recent call last):")
    fmt, ab, skipped = parse_text("\n".join(lines), "t")
    assert ab.tolist() == [list(p) for p in pairs]
    assert len(skipped) == len(junk_at)


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(st.floats(-200, 200, allow_nan=False), st.integers(-128, 127),
                          st.sampled_from(["left", "center", "right"])), min_size=1, max_size=40),
       st.booleans())
def test_property_fast_csv_path_equals_careful_path(rows, with_junk):
    import balloon_cli.colour.samples as samples

    text = "a,b,side\n" + "".join(f"{a!r},{b},{side}\n" for a, b, side in rows)
    if with_junk:
        text += "torn,\n"
    fast = parse_text(text, "t")
    original = samples._parse_csv_fast
    samples._parse_csv_fast = lambda *args: None
    try:
        careful = parse_text(text, "t")
    finally:
        samples._parse_csv_fast = original
    np.testing.assert_array_equal(fast[1], careful[1])
    assert fast[2] == careful[2] == ([len(rows) + 2] if with_junk else [])
