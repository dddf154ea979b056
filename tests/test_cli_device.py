"""`balloon ports/gains/sample/emulate` against the emulated camera (emu:// and a real pty)."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from balloon_cli import profile as P
from balloon_cli.colour.samples import read_samples


@pytest.fixture(autouse=True)
def in_tmp(tmp_path: Path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    monkeypatch.delenv("BALLOON_PORT", raising=False)


def test_ports_lists_emulated_boards(cli, monkeypatch):
    from balloon_cli.device import ports as ports_module
    from balloon_cli.device.emulator import Emulator, comports

    monkeypatch.setattr(ports_module, "_default_list_ports", lambda: list(comports()))
    board = Emulator()
    board.power_on()
    try:
        r = cli("ports", "--json")
        assert r.exit_code == 0, r.stderr
        found = [c for c in json.loads(r.stdout) if c["serial_number"] == board.serial_number]
        assert len(found) == 1 and found[0]["board"] == "Nicla Vision"
        assert (found[0]["vid"], found[0]["pid"]) == (0x2341, 0x045F)
    finally:
        board.power_off()


def test_no_camera_gives_one_line_with_the_fix(cli, monkeypatch):
    from balloon_cli.device import ports as ports_module

    monkeypatch.setattr(ports_module, "_default_list_ports", lambda: [])
    r = cli("sample", "--side", "center", "--frames", "1")
    assert r.exit_code == 1
    assert r.stderr.strip() == (
        "balloon: error: no camera found (plug the Nicla Vision in with a data USB cable, or "
        "pass --port (or set BALLOON_PORT); to use the emulator pass --port emu://nicla)")
    assert not Path("samples-center.csv").exists()
    assert not Path("samples-center.csv.part").exists()


def test_gains_into_a_new_and_an_existing_profile(cli):
    r = cli("gains", "--port", "emu://nicla", "--profile", "arena", "--settle", "0.5",
            "--lock", "0.2", "--json")
    assert r.exit_code == 0, r.stderr
    data = json.loads(r.stdout)
    assert data["created"] is True and data["profile"].endswith("profiles/arena.toml")
    p = P.load("profiles/arena.toml")
    assert p.camera.gains is not None and p.camera.gains.exposure == data["gains"]["exposure"]
    text = Path("profiles/arena.toml").read_text().replace("decay = 0.7", "decay = 0.5 # mine")
    Path("profiles/arena.toml").write_text(text)
    r = cli("gains", "--port", "emu://nicla", "--profile", "arena", "--settle", "0.2")
    assert r.exit_code == 0, r.stderr
    assert "updated [camera]" in r.stdout
    assert "decay = 0.5 # mine" in Path("profiles/arena.toml").read_text()


def test_sample_then_fit(cli):
    r = cli("sample", "--side", "left", "--port", "emu://nicla", "--frames", "12", "--json")
    assert r.exit_code == 0, r.stderr
    got = json.loads(r.stdout)
    assert 0 <= got.pop("neutral_share") <= 1
    assert got == {"path": "samples-left.csv", "frames": 12, "rows": 108, "garbled": 0,
                   "lost": 0, "stopped": "done"}
    s = read_samples("samples-left.csv")
    assert s.n == 108 and s.lines_skipped == 0
    lines = Path("samples-left.csv").read_text().splitlines()
    assert lines[0] == "a,b,frame,row,col,side,t"
    assert {line.split(",")[4] for line in lines[1:]} == {"3", "4", "5"}  # columns around 4
    r = cli("sample", "--side", "left", "--port", "emu://nicla", "--frames", "3")
    assert r.exit_code == 1 and "samples-left.csv exists (pass --append" in r.stderr
    r = cli("sample", "--side", "left", "--port", "emu://nicla", "--frames", "3", "--append")
    assert r.exit_code == 0 and read_samples("samples-left.csv").n == 108 + 27


def test_sample_duration_uses_camera_time(cli):
    r = cli("sample", "--side", "center", "--port", "emu://nicla", "--duration", "1", "--json")
    assert r.exit_code == 0, r.stderr
    frames = json.loads(r.stdout)["frames"]
    assert 20 <= frames <= 40  # about one second of frames at the sensor's rate


def test_unplug_keeps_what_arrived(cli):
    r = cli("sample", "--side", "center", "--port", "emu://nicla?disconnect_after=30000")
    assert r.exit_code == 1
    # the default emulated scene leaves the centre block grey: sample may say so, live,
    # once 10 frames are in (how many arrive before the unplug depends on the machine)
    lines = [line for line in r.stderr.strip().splitlines() if line.strip()]
    warnings = [line for line in lines if line.startswith("balloon: warning: ")]
    assert all("of the center block's samples are near neutral grey" in w for w in warnings)
    err = [line for line in lines if line not in warnings]
    assert len(err) == 1 and err[0].startswith("balloon: error: ")
    assert "samples from" in r.stdout and "saved to samples-center.csv" in r.stdout
    s = read_samples("samples-center.csv")
    assert s.n > 0 and s.n % 9 == 0 and s.lines_skipped == 0
    assert not Path("samples-center.csv.part").exists()


def test_garbled_lines_are_counted_and_skipped(cli):
    r = cli("sample", "--side", "center", "--port", "emu://nicla?corrupt=0.0005&seed=3",
            "--frames", "200", "--json")
    # the faults are seeded and the camera's time is virtual, so this run is the same every
    # time: seed 3 garbles a few frame lines and no protocol byte (another seed may end the
    # session; that path is test_unplug_keeps_what_arrived's)
    assert r.exit_code == 0, r.stderr
    assert r.exception is None
    data = json.loads(r.stdout)
    assert data["garbled"] > 0 and data["rows"] == 9 * data["frames"]
    assert 0 < data["frames"] < 200
    # the camera sent 200 frames: those that did not arrive intact are counted as lost
    assert data["lost"] > 0 and data["frames"] + data["lost"] == 200
    s = read_samples("samples-center.csv")
    assert s.lines_skipped == 0 and s.n % 9 == 0


def test_ctrl_c_keeps_every_complete_frame(cli, monkeypatch):
    from balloon_cli.firmware import sample

    original = sample.CsvRecorder.write_frame

    def write_then_interrupt(self, frame, *args):
        if frame.frame == 5:
            raise KeyboardInterrupt
        original(self, frame, *args)

    monkeypatch.setattr(sample.CsvRecorder, "write_frame", write_then_interrupt)
    r = cli("sample", "--side", "right", "--port", "emu://nicla")
    assert r.exit_code == 130
    assert r.stderr.strip() == "balloon: error: interrupted"
    assert "45 samples from 5 frames saved to samples-right.csv" in r.stdout
    assert read_samples("samples-right.csv").n == 45


def test_bad_side_is_refused_before_touching_the_camera(cli):
    r = cli("sample", "--side", "up", "--port", "emu://nicla")
    assert r.exit_code == 2   # a bad option value: usage error, the choices named
    assert r.stderr.strip().splitlines()[-1] == (
        "Error: Invalid value for '--side': 'up' is not one of 'left', 'center', "
        "'right'.")


def test_emulate_serves_a_pty_until_ctrl_c(tmp_path: Path):
    proc = subprocess.Popen([sys.executable, "-m", "balloon_cli", "emulate", "--virtual-time"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        path = proc.stdout.readline().strip()
        assert path.startswith("/dev/")
        from balloon_cli.device import open_transport

        with open_transport(path) as transport:
            assert transport.eval("6 * 7") == 42
            assert transport.eval("__import__('omv').board_type()") == "NICLAV"
    finally:
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=10)
    assert proc.returncode == 0
    assert "emulator stopped" in err


def test_sample_legacy_text_matches_the_csv(cli):
    r = cli("sample", "--side", "center", "--port", "emu://nicla", "--count", "7",
            "--legacy-text", "-o", "green.csv", "--json")
    assert r.exit_code == 0, r.stderr
    assert json.loads(r.stdout)["legacy_text"] == "green.txt"
    legacy, csv_samples = read_samples("green.txt"), read_samples("green.csv")
    assert legacy.format == "legacy" and legacy.n == csv_samples.n == 63
    assert (legacy.ab == csv_samples.ab).all()
    assert Path("green.txt").read_text().splitlines()[0].endswith("),")
    r = cli("sample", "--side", "center", "--port", "emu://nicla", "--count", "1",
            "--legacy-text", "-o", "green.csv")
    assert r.exit_code == 1 and not Path("green.txt.part").exists()
