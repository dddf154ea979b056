"""`balloon sim`: any OpenMV script on video frames in the emulator's runtime, no serial link."""

from __future__ import annotations

import hashlib
from pathlib import Path

import numpy as np
import pytest

from balloon_cli.device.emulator import registry
from balloon_cli.errors import VideoError
from balloon_cli.firmware.sim import SimError, run_script, sim
from balloon_cli.pipeline.measure import to_rgb565
from balloon_cli.video import open_source

USER_SCRIPT = """\
import sensor, time
sensor.reset()
sensor.set_pixformat(sensor.RGB565)
sensor.set_framesize(sensor.QQVGA)
clock = time.clock()
while True:
    clock.tick()
    img = sensor.snapshot()
    print("mean", img.get_statistics().l_mean(), img.width(), img.height())
"""

FRAME_HASH = """\
import csi, hashlib, binascii
cam = csi.CSI()
cam.reset()
cam.pixformat(csi.RGB565)
cam.ioctl(csi.IOCTL_SET_FOV_WIDE, True)
cam.framesize(csi.{size})
while True:
    img = cam.snapshot()
    print(binascii.hexlify(hashlib.sha256(img.bytearray()).digest()).decode())
"""


def test_a_user_script_stops_after_n_snapshots(disc_mp4):
    result = run_script(USER_SCRIPT, disc_mp4, frames=5)
    assert result.stopped == "frames" and result.snapshots == 5
    lines = result.output.splitlines()
    assert len(lines) == 5 and all(line.startswith("mean ") and line.endswith(" 160 120")
                                   for line in lines)
    assert result.source_frames == (2, 3, 4, 5, 6)  # the file is 10 fps; the reset takes 100 ms
    assert not registry.boards()  # never shows up as a serial port


def test_output_streams_to_a_callback(disc_mp4):
    chunks = []
    result = run_script(USER_SCRIPT, disc_mp4, frames=3, on_output=chunks.append)
    assert result.output == "" and "".join(chunks).count("\n") == 3


def test_a_script_that_ends_raises_or_resets(disc_mp4):
    assert run_script("print('hi')\n", disc_mp4).stopped == "ended"
    assert run_script("import sys\nsys.exit()\n", disc_mp4).stopped == "ended"
    failed = run_script("x = 1\nprint(x)\ny = x / 0\n", disc_mp4, filename="t.py")
    assert failed.stopped == "exception" and failed.output == "1\n"
    assert failed.traceback == ('Traceback (most recent call last):\n  File "t.py", line 3, in '
                                '<module>\nZeroDivisionError: divide by zero\n')
    assert run_script("import machine\nmachine.reset()\n", disc_mp4).stopped == "reset"
    assert run_script("input()\n", disc_mp4).stopped == "exception"  # no serial link to read


@pytest.mark.parametrize("size, wh", [("HQVGA", (240, 160)), ("QVGA", (320, 240))])
def test_the_camera_sees_the_frames_eval_sees(disc_mp4, busy_pngs, size, wh):
    """Same decoder, same cv2.INTER_AREA resize to the frame size, same RGB565 truncation."""
    for video in (disc_mp4, busy_pngs):
        result = run_script(FRAME_HASH.format(size=size), video, frames=4)
        frames = [f for _, _, f in open_source(video)]
        expected = [hashlib.sha256(to_rgb565(frames[k % len(frames)], wh)[0].astype("<u2")
                                   .tobytes()).hexdigest() for k in result.source_frames]
        assert result.output.split() == expected


@pytest.mark.shared_data
def test_the_camera_sees_real_frames_as_eval_does(shared_data):
    video = shared_data / "nicla_frames"
    result = run_script(FRAME_HASH.format(size="HQVGA"), video, frames=92, fps=30)
    files = open_source(video)
    frames = {i: f for i, _, f in files}
    expected = [hashlib.sha256(to_rgb565(frames[k % 92], (240, 160))[0].astype("<u2").tobytes())
                .hexdigest() for k in result.source_frames]
    assert result.output.split() == expected
    assert len({k % 92 for k in result.source_frames}) == 92


def test_sim_renders_main_py_from_a_profile(disc_mp4):
    result = sim(None, disc_mp4, profile="green", frames=25, fps=10)
    lines = result.output.splitlines()
    assert lines[0].startswith("BALLOON-MAIN {'format': 2, 'profile': 'green'")
    assert len([x for x in lines if x.startswith("F,")]) == 3


def test_sim_argument_errors(tmp_path: Path, disc_mp4):
    with pytest.raises(SimError, match="give a SCRIPT or --profile, not both"):
        sim(tmp_path / "a.py", disc_mp4, profile="green")
    with pytest.raises(SimError, match="nothing to run"):
        sim(None, disc_mp4)
    with pytest.raises(SimError, match=f"cannot read script {tmp_path / 'missing.py'}: No such"):
        sim(tmp_path / "missing.py", disc_mp4)
    with pytest.raises(VideoError, match="cannot simulate on"):
        run_script("print(1)\n", tmp_path / "none.mp4")


def test_cli_sim_prints_what_the_script_prints(cli, tmp_path: Path, disc_mp4):
    script = tmp_path / "s.py"
    script.write_text(USER_SCRIPT, encoding="utf-8")
    r = cli("sim", str(script), str(disc_mp4), "--frames", "4")
    assert r.exit_code == 0, r.stderr
    assert len(r.stdout.splitlines()) == 4 and r.stdout.startswith("mean ")
    assert r.stderr.startswith("sim: 4 snapshots in ") and r.stderr.strip().endswith(
        "stopped: frames")
    r = cli("sim", "--profile", "green", str(disc_mp4), "--frames", "23", "--fps", "10")
    assert r.exit_code == 0 and r.stdout.splitlines()[1].startswith("F,0,,")


def test_cli_sim_errors(cli, tmp_path: Path, disc_mp4):
    bad = tmp_path / "bad.py"
    bad.write_text("print('before')\nraise ValueError('boom')\n", encoding="utf-8")
    r = cli("sim", str(bad), str(disc_mp4))
    assert r.exit_code == 1
    assert r.stdout.startswith("before\nTraceback (most recent call last):")
    assert r.stderr.strip().splitlines()[-1] == "balloon: error: the script raised ValueError: boom"
    r = cli("sim", str(disc_mp4))
    assert (r.exit_code, r.stderr.strip()) == (2, "balloon: error: missing SCRIPT: pass SCRIPT "
                                                   "VIDEO, or --profile P VIDEO")
    r = cli("sim", "a", "b", "c")
    assert (r.exit_code, r.stderr.strip()) == (2, "balloon: error: too many arguments: expected "
                                                   "[SCRIPT] VIDEO")


def test_sim_speed_is_reported(disc_mp4):
    # what the speed is, is benchmarks/bench_flash.py's (a wall-clock bound here would fail
    # on a busy machine); here, that it is reported and consistent
    result = sim(None, disc_mp4, profile="green", frames=60, fps=10)
    assert result.snapshots == 60 and result.camera_ms == pytest.approx(6100.0)
    assert np.isfinite(result.seconds) and result.seconds > 0
    assert result.fps == pytest.approx(result.snapshots / result.seconds)


def test_each_printed_line_says_which_frame_the_script_was_looking_at(cli, tmp_path, disc_mp4):
    result = run_script(USER_SCRIPT.replace('print("mean"', 'print("a")\n    print("mean"'),
                        disc_mp4, frames=4)
    got = [(line.text.split()[0], line.source_frame, line.snapshots) for line in result.lines]
    assert got == [("a", 2, 1), ("mean", 2, 1), ("a", 3, 2), ("mean", 3, 2), ("a", 4, 3),
                   ("mean", 4, 3), ("a", 5, 4), ("mean", 5, 4)]
    before = run_script("print('first')\nimport sensor\nsensor.reset()\n"
                        "sensor.set_pixformat(sensor.RGB565)\n"
                        "sensor.set_framesize(sensor.QQVGA)\nsensor.snapshot()\n"
                        "print('x', end='')\nprint('y')\n", disc_mp4)
    assert before.stopped == "ended", before.traceback
    assert [(x.text, x.source_frame) for x in before.lines] == [("first", None), ("xy", 2)]
    script = tmp_path / "s.py"
    script.write_text(USER_SCRIPT, encoding="utf-8")
    r = cli("sim", script, disc_mp4, "--frames", "3", "--json")
    import json

    data = json.loads(r.stdout)   # the only thing on stdout: the script's lines are in it
    assert [x["source_frame"] for x in data["lines"]] == [2, 3, 4]
    assert data["lines"][0]["text"].startswith("mean ")


def test_a_16_bit_register_address_writes_its_low_byte_as_the_firmware_does(disc_mp4):
    """The seed's capture script calls sensor.__write_reg(0x3212, 0x13), an address meant for
    another sensor: the Nicla's GC2145 path writes register 0x12 and ignores the result."""
    script = ("import sensor\nsensor.reset()\nw = getattr(sensor, '__write_reg')\n"
              "r = getattr(sensor, '__read_reg')\nw(0xFE, 0)\nprint(w(0x3212, 0x13))\n"
              "print(r(0x12), r(0x3212))\n")
    result = run_script(script, disc_mp4)
    assert result.stopped == "ended", result.traceback
    assert result.output.splitlines() == ["None", "19 19"]
