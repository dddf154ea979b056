from __future__ import annotations

from pathlib import Path

import pytest

from balloon_cli.colour.samples import read_samples
from balloon_cli.errors import SampleError
from balloon_cli.firmware.linecheck import crc16, line_crc
from balloon_cli import profile as P
from balloon_cli.firmware.sample import SIDES, CsvRecorder, SampleFrame, parse_frame_line


def frame_line(frame=3, ms=120, pairs=None):
    pairs = pairs or [(-23 + i, 15 - i) for i in range(9)]
    numbers = [frame, ms] + [v for p in pairs for v in p]
    body = "S," + ",".join(map(str, numbers))
    return f"{body},{line_crc(body)}"


def test_seed_sampling_cells():
    assert SIDES == {"left": 4, "center": 14, "right": 23}


def test_parse_frame_line():
    f = parse_frame_line(frame_line())
    assert f == SampleFrame(3, 120, tuple((-23 + i, 15 - i) for i in range(9)))


@pytest.mark.parametrize("line", [
    frame_line().replace(",-23,", ",-28,"),         # a digit changed: the check fails
    frame_line()[:-3],                                # torn
    frame_line() + ",1",                              # an extra field
    "S," + "x," * 20 + "0",                           # not numbers
    "Traceback (most recent call last):",
    frame_line(pairs=[(200, 0)] + [(0, 0)] * 8),      # out of the int8 range
])
def test_garbled_lines_are_rejected(line):
    assert parse_frame_line(line) is None


def test_recorder_writes_part_then_commits(tmp_path: Path):
    path = tmp_path / "green.csv"
    rec = CsvRecorder(path)
    rec.write_frame(parse_frame_line(frame_line(frame=0)), "center", 10, 14)
    part = tmp_path / "green.csv.part"
    assert part.exists() and not path.exists()
    # Every complete frame is already on disk before commit (survives a crash).
    assert len(part.read_text().splitlines()) == 1 + 9
    rec.write_frame(parse_frame_line(frame_line(frame=1)), "center", 10, 14)
    assert rec.commit() == path and not part.exists()
    s = read_samples(path)
    assert s.n == 18 and s.lines_skipped == 0
    lines = path.read_text().splitlines()
    assert lines[0] == "a,b,frame,row,col,side,t"
    assert lines[1] == "-23,15,0,9,13,center,0.120"
    assert lines[9] == "-15,7,0,11,15,center,0.120"


def test_recorder_refuses_to_clobber_and_can_append(tmp_path: Path):
    path = tmp_path / "s.csv"
    rec = CsvRecorder(path)
    rec.write_frame(parse_frame_line(frame_line(frame=0)), "left", 10, 4)
    rec.commit()
    before = path.read_text()
    with pytest.raises(SampleError) as info:
        CsvRecorder(path)
    assert str(info.value) == f"{path} exists (pass --append to add to it or --force to replace it)"
    rec = CsvRecorder(path, append=True)
    rec.write_frame(parse_frame_line(frame_line(frame=1)), "left", 10, 4)
    assert path.read_text() == before  # untouched until commit
    rec.commit()
    assert read_samples(path).n == 18
    rec = CsvRecorder(path, overwrite=True)
    rec.discard()
    assert read_samples(path).n == 18 and not (tmp_path / "s.csv.part").exists()


def test_recorder_refuses_leftover_part_and_foreign_csv(tmp_path: Path):
    (tmp_path / "a.csv.part").write_text("a,b\n")
    with pytest.raises(SampleError, match="left over from an interrupted run"):
        CsvRecorder(tmp_path / "a.csv")
    (tmp_path / "b.csv").write_text("a,b\n1,2\n")
    with pytest.raises(SampleError, match="cannot append to .*b.csv: its header is 'a,b'"):
        CsvRecorder(tmp_path / "b.csv", append=True)
    assert not (tmp_path / "b.csv.part").exists()


def test_the_check_catches_what_a_sum_lets_through():
    """Two dropped digits of opposite sign kept the old sum (frame 24 -> 4, -22 -> -2); a
    CRC-16 does not let them, nor any change of one or two bytes, through."""
    import random

    good = frame_line(frame=24, pairs=[(-22, 15)] + [(-23 + i, 15 - i) for i in range(8)])
    assert parse_frame_line(good) is not None
    cancelled = good.replace("S,24,", "S,4,", 1).replace(",-22,", ",-2,", 1)
    old_sum = good.rsplit(",", 1)[1]
    assert parse_frame_line(cancelled.rsplit(",", 1)[0] + "," + old_sum) is None
    rng = random.Random(3)
    body = good.rsplit(",", 1)[0]
    accepted = 0
    for _ in range(3000):
        chars = list(body)
        for _ in range(rng.choice((1, 2))):
            k = rng.randrange(len(chars))
            op = rng.random()
            if op < 0.4:
                chars[k] = rng.choice("0123456789-,")
            elif op < 0.7:
                del chars[k]
            elif k + 1 < len(chars):
                chars[k], chars[k + 1] = chars[k + 1], chars[k]
        bad = "".join(chars)
        if bad != body:
            accepted += parse_frame_line(f"{bad},{line_crc(body)}") is not None
    assert accepted == 0
    assert crc16(b"123456789") == 0x29B1   # the CRC-16/CCITT-FALSE check value


def test_the_camera_crc_is_the_hosts():
    """The nibble-table CRC of the templates (run here with CPython) equals binascii's;
    tests/firmware/test_micropython.py runs it under MicroPython inside main.py."""
    import random

    from balloon_cli.resources import templates_dir

    code = (templates_dir() / "_crc16.py.j2").read_text(encoding="utf-8")
    ns: dict = {}
    exec(code, ns)
    rng = random.Random(5)
    for n in (0, 1, 2, 17, 80, 200):
        data = bytes(rng.randrange(256) for _ in range(n))
        assert ns["crc16"](data) == crc16(data)


def test_a_full_disk_keeps_the_complete_rows_and_ends_in_one_line(cli, tmp_path, monkeypatch):
    """Issue 14 item 2: ENOSPC in the middle of a frame's rows: the CSV keeps every complete
    frame (whole lines only), the command ends with one line and exit 1."""
    import errno

    from balloon_cli.firmware import sample as sample_module

    import os

    calls = {"n": 0}

    def filling(fd, data):
        calls["n"] += 1
        if calls["n"] == 6:                      # the 6th frame: half of it, then no space
            os.write(fd, data[: len(data) // 2])
            raise OSError(errno.ENOSPC, "No space left on device")
        return os.write(fd, data)

    monkeypatch.setattr(sample_module.CsvRecorder, "raw_write", staticmethod(filling))
    out = tmp_path / "s.csv"
    r = cli("sample", "--side", "center", "--port", "emu://nicla", "--frames", "20", "-o", out)
    assert r.exit_code == 1
    lines = [x for x in r.stderr.strip().splitlines() if x.strip()
             and not x.startswith("balloon: warning:")]
    assert len(lines) == 1 and lines[0].startswith(
        f"balloon: error: cannot write {out}.part: No space left on device; the 45 complete "
        f"rows before it are kept")
    text = out.read_text()
    assert text.endswith("\n") and len(text.splitlines()) == 1 + 45
    assert read_samples(out).n == 45 and not (tmp_path / "s.csv.part").exists()


def test_the_camera_checks_its_lines_with_crc32_when_it_has_it():
    """sample.py uses the firmware's binascii.crc32 (hex) and says so in its header; the
    CRC-16 (decimal) is the fallback of a firmware without it."""
    import binascii

    from balloon_cli.firmware.sample import render_script

    body = "S,3,120," + ",".join(["-20,15"] * 9)
    line32 = f"{body},{binascii.crc32(body.encode()) & 0xFFFFFFFF:x}"
    line16 = f"{body},{line_crc(body)}"
    assert parse_frame_line(line32, "crc32").frame == 3 and parse_frame_line(line32) is None
    assert parse_frame_line(line16).frame == 3 and parse_frame_line(line16, "crc32") is None
    script = render_script(P.Profile.new("x"), "center", frames=1)
    assert '"check": "crc16" if _crc32 is None else "crc32"' in script

