from __future__ import annotations

from pathlib import Path

import pytest

from balloon_cli.colour.samples import read_samples
from balloon_cli.errors import SampleError
from balloon_cli.firmware.sample import SIDES, CsvRecorder, SampleFrame, parse_frame_line


def frame_line(frame=3, ms=120, pairs=None):
    pairs = pairs or [(-23 + i, 15 - i) for i in range(9)]
    numbers = [frame, ms] + [v for p in pairs for v in p]
    return "S," + ",".join(map(str, numbers + [sum(numbers) & 0xFFFF]))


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
