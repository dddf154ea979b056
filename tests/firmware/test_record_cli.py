"""`balloon record` against the emulated camera: exit codes, summaries and exact error lines."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import pytest



@pytest.fixture(autouse=True)
def in_tmp(tmp_path: Path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    monkeypatch.delenv("BALLOON_PORT", raising=False)


def frames_in(path: str) -> int:
    cap = cv2.VideoCapture(path)
    n = 0
    while cap.read()[0]:
        n += 1
    cap.release()
    return n


def test_record_mp4_json(cli):
    r = cli("record", "-o", "run.mp4", "--port", "emu://nicla", "--frames", "20", "--json")
    assert r.exit_code == 0, r.stderr
    data = json.loads(r.stdout)
    assert {k: data[k] for k in ("path", "times", "kind", "frames", "dropped", "width",
                                 "height", "stopped")} == {
        "path": "run.mp4", "times": "run.times.csv", "kind": "mp4", "frames": 20, "dropped": 0,
        "width": 240, "height": 160, "stopped": "done"}
    assert frames_in("run.mp4") == 20
    assert Path("run.times.csv").read_text().splitlines()[:2] == ["frame,t_ms,camera_frame",
                                                                  "0,33,0"]


def test_record_summary_and_raw_directory(cli):
    r = cli("record", "-o", "raw/", "--raw", "--port", "emu://nicla", "--frames", "4")
    assert r.exit_code == 0, r.stderr
    assert r.stdout.startswith("4 RGB565 BMP frames (240x160) saved to raw/, times in "
                               "raw.times.csv; 30.0 fps camera time, ")
    assert "over USB" in r.stdout
    assert sorted(p.name for p in Path("raw").iterdir()) == [f"frame_{i:05d}.bmp"
                                                             for i in range(4)]


@pytest.mark.parametrize("args, line", [
    (["-o", "a.mp4", "--frames", "3", "--duration", "1"],
     "balloon: error: --duration and --frames cannot be used together (pick one)"),
    (["--frames", "3"],
     "balloon: error: missing option '-o' / '--output' (a .mp4 file, or a DIR/ for image "
     "files)"),
])
def test_usage_errors_exit_2(cli, args, line):
    r = cli("record", "--port", "emu://nicla", *args)
    assert (r.exit_code, r.stderr.strip()) == (2, line)
    assert list(Path(".").iterdir()) == []


def test_bad_quality_is_a_usage_error(cli):
    r = cli("record", "-o", "a.mp4", "--quality", "0")
    assert r.exit_code == 2 and "Invalid value for '--quality' / '-q'" in r.stderr


@pytest.mark.parametrize("args, line", [
    (["-o", "a.mp4", "--raw"],
     "balloon: error: --raw writes BMP files into a directory, not a.mp4 (pass -o a/)"),
    (["-o", "a.avi"],
     "balloon: error: cannot write a.avi: unsupported video type '.avi' (use a .mp4 file, or "
     "a directory ending in / for JPEG frames)"),
])
def test_output_errors_exit_1_before_touching_the_camera(cli, args, line):
    r = cli("record", "--port", "emu://nicla", *args)
    assert (r.exit_code, r.stderr.strip()) == (1, line)


def test_existing_output_needs_force(cli):
    Path("a.mp4").write_bytes(b"old")
    r = cli("record", "-o", "a.mp4", "--port", "emu://nicla", "--frames", "2")
    assert (r.exit_code, r.stderr.strip()) == (
        1, "balloon: error: a.mp4 exists (pass --force to replace it, or choose another name)")
    assert Path("a.mp4").read_bytes() == b"old"
    r = cli("record", "-o", "a.mp4", "--port", "emu://nicla", "--frames", "2", "--force")
    assert r.exit_code == 0, r.stderr
    assert frames_in("a.mp4") == 2


def test_no_camera_leaves_nothing_behind(cli, monkeypatch):
    from balloon_cli.device import ports as ports_module

    monkeypatch.setattr(ports_module, "_default_list_ports", lambda: [])
    r = cli("record", "-o", "run.mp4", "--frames", "1")
    assert r.exit_code == 1 and r.stderr.startswith("balloon: error: no camera found")
    assert sorted(p.name for p in Path(".").iterdir()) == []


def test_unplug_keeps_what_arrived(cli):
    r = cli("record", "-o", "run.mp4", "--port", "emu://nicla?disconnect_after=60000")
    assert r.exit_code == 1
    err = r.stderr.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("balloon: error: lost the connection")
    assert " frames (240x160) saved to run.mp4, times in run.times.csv" in r.stdout
    n = int(r.stdout.split()[0])
    assert n > 0 and frames_in("run.mp4") == n


def test_garbled_frames_are_reported(cli):
    r = cli("record", "-o", "run.mp4", "--port", "emu://nicla?corrupt=0.00004&seed=4",
            "--frames", "120")
    assert r.exit_code == 0, r.stderr
    assert "garbled frames dropped" in r.stdout


def test_ctrl_c_exits_130_with_the_file_kept(cli, monkeypatch):
    from balloon_cli.firmware import record

    original = record.Recorder.write

    def write_then_interrupt(self, frame, size_wh):
        if frame.frame == 5:
            raise KeyboardInterrupt
        return original(self, frame, size_wh)

    monkeypatch.setattr(record.Recorder, "write", write_then_interrupt)
    r = cli("record", "-o", "run.mp4", "--port", "emu://nicla")
    assert r.exit_code == 130
    assert r.stderr.strip() == "balloon: error: interrupted"
    assert r.stdout.startswith("5 frames (240x160) saved to run.mp4")
    assert frames_in("run.mp4") == 5


def test_a_recording_that_saved_no_frame_exits_1(cli, monkeypatch):
    """Every frame torn on the way: nothing saved is an error, not a result (issue 14)."""
    import dataclasses

    from balloon_cli.firmware import record as record_module

    real = record_module.run_recording

    def all_torn(*args, **kwargs):
        run = real(*args, **kwargs)
        return dataclasses.replace(run, frames=0, dropped=run.frames, path=None)

    monkeypatch.setattr(record_module, "run_recording", all_torn)
    r = cli("record", "-o", "run.mp4", "--port", "emu://nicla", "--frames", "3")
    assert r.exit_code == 1
    assert r.stderr.strip().splitlines()[-1].startswith(
        "balloon: error: no frame was saved (3 arrived torn or garbled)")
