"""balloon_cli.firmware.record: the frame line format, the outputs, and recording the emulated
camera."""

from __future__ import annotations

import binascii
import csv
import dataclasses
from pathlib import Path

import cv2
import numpy as np
import pytest

from balloon_cli import profile as profiles
from balloon_cli.device import open_transport
from balloon_cli.device.emulator.camera import Camera
from balloon_cli.device.emulator.modules.image import _bmp
from balloon_cli.errors import Interrupted
from balloon_cli.firmware import record
from balloon_cli.firmware.linecheck import line_crc
from balloon_cli.firmware.record import (Frame, Recorder, RecordError, format_frame_line,
                                         parse_frame_line, rgb565_bmp, run_recording,
                                         times_path_for)
from balloon_cli.pipeline.measure import bgr_to_rgb565

from ..pipeline.synth import disc_frame, disc_profile, read_video

#: GC2145 registers that make the emulated sensor's channel factors exactly 1.0.
NEUTRAL_GAINS = profiles.Gains(exposure=0x04E2, global_gain=0x55, pre_gain=0x40, post_gain=0x40,
                               r_gain=0x40, g_gain=0x40, b_gain=0x40, saturation=0x40,
                               saturation_cb=0x40, saturation_cr=0x40, contrast=0x40,
                               luma_offset=0)


def jpeg_frame(n=3, t_ms=100) -> Frame:
    ok, data = cv2.imencode(".jpg", disc_frame(n))
    assert ok
    return Frame(frame=n, t_ms=t_ms, raw=False, data=data.tobytes())


def read_times(path: Path) -> list[dict[str, int]]:
    with open(path, newline="") as handle:
        return [{k: int(v) for k, v in row.items()} for row in csv.DictReader(handle)]


def leftovers(directory: Path) -> list[str]:
    return sorted(p.name for p in directory.rglob(".*"))


# ----------------------------------------------------------------------------- line format

def test_frame_line_round_trip():
    f = jpeg_frame()
    line = format_frame_line(f)
    body = b"J,3,100,%d,%s" % (len(f.data), binascii.b2a_base64(f.data, newline=False))
    assert line == body + b",%x" % binascii.crc32(body)   # the whole line's CRC-32, in hex
    assert parse_frame_line(line) == f
    # a firmware without binascii.crc32: the F and S lines' CRC-16, in decimal
    short = format_frame_line(f, 2, "crc16")
    assert short == body + b",%d" % line_crc(body.decode())
    assert parse_frame_line(short, 2, "crc16") == f and parse_frame_line(short) is None
    raw = Frame(frame=0, t_ms=0, raw=True, data=bytes(range(256)) * 3)
    assert parse_frame_line(format_frame_line(raw)) == raw
    # format 1 (record.py of an older balloon): the data's CRC-32 or byte sum, before it
    old = format_frame_line(f, 1)
    assert old.startswith(b"J,3,100,%d,%x," % (len(f.data), binascii.crc32(f.data)))
    assert parse_frame_line(old, 1) == f and parse_frame_line(old) is None
    assert parse_frame_line(format_frame_line(raw, 1, "sum32"), 1, "sum32") == raw
    assert parse_frame_line(format_frame_line(raw, 1, "sum32"), 1, "crc32") is None


def _flip(line: bytes, at: int) -> bytes:
    b = bytearray(line)
    b[at] ^= 0x04
    return bytes(b)


@pytest.mark.parametrize("mangle", [
    lambda s: s[:-7],                              # torn (Ctrl-C or unplugged mid-line)
    lambda s: _flip(s, len(s) - 40),               # a bit flipped in the payload
    lambda s: s[:-41] + s[-40:],                   # a byte lost
    lambda s: s[:60] + b"A" + s[60:],              # a byte inserted
    lambda s: s.replace(b"J,3,", b"J,x,", 1),      # a header field garbled
    lambda s: s.replace(b"J,", b"Q,", 1),          # unknown kind
    lambda s: b"Traceback (most recent call last):",
    lambda s: b"",
])
def test_garbled_lines_are_rejected(mangle):
    assert parse_frame_line(mangle(format_frame_line(jpeg_frame()))) is None


# ----------------------------------------------------------------------------- outputs

def test_bmp_layout_is_the_boards_and_reads_back_exactly(tmp_path: Path):
    rng = np.random.default_rng(5)
    for shape in ((160, 240), (37, 51)):  # 51 px: rows need padding to 4 bytes
        frame = rng.integers(0, 65536, shape, dtype=np.uint16)
        data = rgb565_bmp(frame)
        assert data == _bmp(frame)  # what img.save("x.bmp") writes on the (emulated) camera
        path = tmp_path / "x.bmp"
        path.write_bytes(data)
        bgr = cv2.imread(str(path), cv2.IMREAD_COLOR)
        assert np.array_equal(bgr_to_rgb565(bgr), frame)  # OpenCV's 16-bit BMP decode is exact
    every = np.arange(65536, dtype=np.uint16).reshape(256, 256)
    (tmp_path / "all.bmp").write_bytes(rgb565_bmp(every))
    assert np.array_equal(bgr_to_rgb565(cv2.imread(str(tmp_path / "all.bmp"))), every)


def test_times_path():
    assert times_path_for("run.mp4") == Path("run.times.csv")
    assert times_path_for("out/run.mp4") == Path("out/run.times.csv")
    assert times_path_for("frames/") == Path("frames.times.csv")
    assert times_path_for("a/frames/") == Path("a/frames.times.csv")


def test_recorder_refuses_what_cannot_work(tmp_path: Path):
    with pytest.raises(RecordError) as info:
        Recorder(tmp_path / "run.mp4", raw=True)
    assert str(info.value) == (f"--raw writes BMP files into a directory, not "
                               f"{tmp_path / 'run.mp4'} (pass -o {tmp_path / 'run'}/)")
    with pytest.raises(RecordError, match=r"unsupported video type '\.avi'"):
        Recorder(tmp_path / "run.avi")
    (tmp_path / "run.mp4").write_bytes(b"keep me")
    with pytest.raises(RecordError) as info:
        Recorder(tmp_path / "run.mp4")
    assert str(info.value) == (f"{tmp_path / 'run.mp4'} exists (pass --force to replace it, "
                               f"or choose another name)")
    rec = Recorder(tmp_path / "run.mp4", overwrite=True)
    rec.discard()  # nothing recorded: the old file is untouched, no temporary file is left
    assert (tmp_path / "run.mp4").read_bytes() == b"keep me"
    assert leftovers(tmp_path) == []
    rec = Recorder(f"{tmp_path}/new/")
    rec.discard()
    assert not (tmp_path / "new").exists()


def test_directory_output_replaces_only_frames(tmp_path: Path):
    out = tmp_path / "frames"
    out.mkdir()
    for i in range(5):
        (out / f"frame_{i:05d}.jpg").write_bytes(b"old")
    (out / "notes.txt").write_text("mine")
    with pytest.raises(RecordError, match="frames/ holds frames"):
        Recorder(f"{out}/")
    rec = Recorder(f"{out}/", overwrite=True)
    for i in range(2):
        assert rec.write(jpeg_frame(i, 100 * i), (240, 160))
    assert rec.commit() == out
    assert sorted(p.name for p in out.iterdir()) == ["frame_00000.jpg", "frame_00001.jpg",
                                                     "notes.txt"]
    assert (out / "frame_00001.jpg").read_bytes() == jpeg_frame(1).data
    assert read_times(tmp_path / "frames.times.csv") == [
        {"frame": 0, "t_ms": 0, "camera_frame": 0}, {"frame": 1, "t_ms": 100, "camera_frame": 1}]
    assert leftovers(tmp_path) == []


def test_render_script_is_valid_micropython():
    p = disc_profile()
    p = p.with_gains(NEUTRAL_GAINS)
    for raw in (False, True):
        script = record.render_script(p, raw=raw, quality=70, frames=5)
        assert f"RAW = {raw!r}" in script and "QUALITY = 70" in script
        assert "cam_lock_gains(GAINS)" in script and "'exposure': 1250" in script
    with pytest.raises(RecordError, match="--frames and --duration cannot be used together"):
        record.render_script(p, frames=3, duration_s=1.0)
    with pytest.raises(RecordError, match=r"--quality must be 1\.\.100, got 0"):
        record.render_script(p, quality=0)


# ----------------------------------------------------------------------------- the camera

def _record(url: str, out, profile=None, **kwargs):
    profile = profile or profiles.Profile.new("default")
    rec = Recorder(out, raw=kwargs.pop("raw", False))
    with open_transport(url) as transport:
        return run_recording(transport, profile, rec, **kwargs)


def test_record_mp4_from_the_emulated_camera(tmp_path: Path):
    run = _record("emu://nicla", tmp_path / "run.mp4", frames=45, quality=80)
    assert (run.frames, run.dropped, run.stopped, run.kind) == (45, 0, "done", "mp4")
    assert run.path == tmp_path / "run.mp4" and run.times_path == tmp_path / "run.times.csv"
    frames = read_video(run.path)
    assert len(frames) == 45 and frames[0].shape == (160, 240, 3)
    assert run.video_fps == pytest.approx(30, abs=0.2) and run.fps == pytest.approx(30, abs=0.2)
    times = read_times(run.times_path)
    assert [t["frame"] for t in times] == list(range(45))
    assert [t["camera_frame"] for t in times] == list(range(45))
    assert all(b["t_ms"] > a["t_ms"] for a, b in zip(times, times[1:]))
    assert run.link_bytes > 45 * 1000 and run.wall_fps and run.bytes_per_second
    assert leftovers(tmp_path) == []


def test_record_jpeg_files_as_sent(tmp_path: Path):
    run = _record("emu://nicla", f"{tmp_path}/jpg/", duration_s=0.5)
    assert run.kind == "jpeg" and 13 <= run.frames <= 16  # half a second at 30 fps
    files = sorted((tmp_path / "jpg").iterdir())
    assert [f.name for f in files] == [f"frame_{i:05d}.jpg" for i in range(run.frames)]
    assert cv2.imread(str(files[0])).shape == (160, 240, 3)
    assert max(t["t_ms"] for t in read_times(tmp_path / "jpg.times.csv")) < 500


def test_raw_bmps_are_the_emulators_frames_and_eval_agrees(tmp_path: Path, monkeypatch):
    # The camera watches 360x240 disc frames; it resizes them to HQVGA as balloon eval does.
    src = tmp_path / "src"
    src.mkdir()
    for i in range(8):
        cv2.imwrite(str(src / f"image_{i:04d}.png"), disc_frame(i, (360, 240)))
    seen: list[tuple[int, np.ndarray]] = []
    skip, render = Camera.skip, Camera.render

    def ours(camera) -> bool:  # other tests' emulated boards may still be running
        return getattr(camera.frames, "path", None) == str(src)

    def spy_skip(self):
        index = skip(self)
        if ours(self):
            seen.append((index, None))
        return index

    def spy_render(self, rgb, **kwargs):
        out = render(self, rgb, **kwargs)
        if ours(self):
            seen[-1] = (seen[-1][0], out.copy())
        return out

    monkeypatch.setattr(Camera, "skip", spy_skip)
    monkeypatch.setattr(Camera, "render", spy_render)
    profile = disc_profile().with_gains(NEUTRAL_GAINS)
    run = _record(f"emu://nicla?video={src}", f"{tmp_path}/raw/", profile, raw=True, frames=12)
    assert (run.frames, run.dropped, run.kind) == (12, 0, "bmp")
    shots = seen[-12:]
    bmps = sorted((tmp_path / "raw").glob("frame_*.bmp"))
    assert len(bmps) == 12
    for (_, expected), path in zip(shots, bmps, strict=True):
        assert np.array_equal(bgr_to_rgb565(cv2.imread(str(path))), expected)
    # eval on the BMPs == eval on the source frames the camera looked at, in its order
    from balloon_cli.scoring.eval import evaluate

    order = tmp_path / "order"
    order.mkdir()
    for k, (index, _) in enumerate(shots):
        name = f"image_{index % 8:04d}.png"
        (order / f"f_{k:04d}.png").write_bytes((src / name).read_bytes())
    evaluate(tmp_path / "raw", profile, csv_path=tmp_path / "a.csv")
    evaluate(order, profile, csv_path=tmp_path / "b.csv")

    def rows(path):  # the detector's values (det_*): the two inputs differ in size
        with open(path) as handle:
            return [{k: v for k, v in r.items()
                     if k in ("frame", "detected", "score", "tracking") or k.startswith("det_")}
                    for r in csv.DictReader(handle)]

    a, b = rows(tmp_path / "a.csv"), rows(tmp_path / "b.csv")
    assert a == b and len(a) == 12 and any(r["detected"] == "1" for r in a)


def test_corrupted_frames_are_dropped_and_counted(tmp_path: Path):
    run = _record("emu://nicla?corrupt=0.00004&seed=4", tmp_path / "run.mp4", frames=120)
    assert run.stopped == "done" and run.dropped > 0
    assert run.frames + run.dropped == 120
    assert len(read_video(run.path)) == run.frames
    cams = [t["camera_frame"] for t in read_times(run.times_path)]
    assert len(cams) == run.frames and cams == sorted(set(cams)) and len(cams) < 120


def test_disconnect_keeps_what_arrived_and_the_mp4_plays(tmp_path: Path):
    run = _record("emu://nicla?disconnect_after=60000", tmp_path / "run.mp4")
    assert run.stopped == "disconnected" and run.error is not None
    assert 1 <= run.frames < 30
    assert len(read_video(run.path)) == run.frames
    assert len(read_times(run.times_path)) == run.frames
    assert leftovers(tmp_path) == []


def test_ctrl_c_keeps_every_complete_frame(tmp_path: Path, monkeypatch):
    original = Recorder.write

    def write_then_interrupt(self, frame, size_wh):
        if frame.frame == 7:
            raise KeyboardInterrupt
        return original(self, frame, size_wh)

    monkeypatch.setattr(Recorder, "write", write_then_interrupt)
    with pytest.raises(Interrupted) as info:
        _record("emu://nicla", tmp_path / "run.mp4")
    run = info.value.result
    assert (run.frames, run.stopped) == (7, "interrupted")
    assert len(read_video(tmp_path / "run.mp4")) == 7
    assert len(read_times(tmp_path / "run.times.csv")) == 7
    assert leftovers(tmp_path) == []


def test_long_streams_are_not_kept_in_the_transport(tmp_path: Path):
    with open_transport("emu://nicla") as transport:
        rec = Recorder(f"{tmp_path}/r/", raw=True)
        run_recording(transport, profiles.Profile.new("x"), rec, frames=10)
        assert len(transport._rx) < 4096  # streamed frames were handed on, not accumulated


def test_profile_frame_size_is_used(tmp_path: Path):
    p = profiles.Profile.new("q")
    p = dataclasses.replace(p, camera=dataclasses.replace(p.camera, framesize="QVGA"))
    run = _record("emu://nicla", tmp_path / "q.mp4", p, frames=3)
    assert run.size_wh == (320, 240) and read_video(run.path)[0].shape == (240, 320, 3)
