"""Parity: the rendered main.py on the emulated camera and `balloon eval`'s Detector print the
same per-frame values, frame for frame (floats compared as their repr).

Each camera run reports which video frame every snapshot showed (virtual time: the camera
set-up consumes some frames first), and the host runs the Detector over exactly those
frames. Paths: `balloon sim` (the emulator's runtime, no link) and `balloon flash` over
``emu://`` followed by `balloon monitor` (the same main.py started by a hard reset, its
output read off the serial port).
"""

from __future__ import annotations

import csv
import dataclasses

import pytest

from balloon_cli.device import open_transport
from balloon_cli.firmware.flash import flash
from balloon_cli.firmware.mainpy import render_main
from balloon_cli.firmware.monitor import frame_line_body, monitor, parse_frame_line
from balloon_cli.firmware.sim import run_script
from balloon_cli.scoring.eval import evaluate

from .clips import IDENTITY_GAINS, camera_body, frame_lines, green, host_bodies

FPS = 10.0
SETUP = 22  # snapshots of the camera set-up at FPS: 1 s of frames, then 6 x 2 skipped
FIRST = 24  # the video frame the loop starts on (the sensor reset takes 100 ms first)


def sim_lines(profile, video, frames):
    result = run_script(render_main(profile), video, frames=frames, fps=FPS)
    assert result.stopped == "frames", result.traceback
    lines = frame_lines(result.output)
    loop = result.source_frames[len(result.source_frames) - len(lines):]
    return lines, loop


def assert_parity(profile, video, lines, loop):
    assert lines, "the camera printed no per-frame line"
    assert all(parse_frame_line(line) is not None for line in lines)
    assert [int(line.split(",")[1]) for line in lines] == list(range(len(lines)))
    host = host_bodies(profile, video, loop)
    for n, (cam, ref) in enumerate(zip((camera_body(line) for line in lines), host)):
        assert cam == ref, f"frame {n} (video frame {loop[n]}): camera {cam!r} != eval {ref!r}"
    return [parse_frame_line(line) for line in lines]


@pytest.mark.parametrize("legacy", [False, True], ids=["default", "legacy"])
def test_sim_matches_eval_on_a_moving_disc(disc_mp4, legacy):
    profile = green(legacy=legacy)
    lines, loop = sim_lines(profile, disc_mp4, SETUP + 70 - FIRST)
    assert loop == tuple(range(FIRST, 70))  # consecutive video frames up to the last, no wrap
    frames = assert_parity(profile, disc_mp4, lines, loop)
    assert len(frames) == 70 - FIRST and all(f.tracking for f in frames)


def test_sim_matches_balloon_eval_csv(disc_mp4, tmp_path):
    """The same frames through `evaluate()` itself: its CSV rows agree with the camera's.
    The clip is 320x240 and the camera (profile) 240x160: the camera's values are the CSV's
    det_* columns (blob_*/track_* are the same, scaled to the input's pixels)."""
    profile = green()
    lines, loop = sim_lines(profile, disc_mp4, SETUP + 70 - FIRST)
    out = tmp_path / "eval.csv"
    report = evaluate(disc_mp4, profile, start=loop[0], end=loop[-1] + 1, csv_path=out)
    with out.open(encoding="utf-8") as handle:
        rows = list(csv.DictReader(handle))
    assert report.frames == len(rows) == len(lines)
    for row, line in zip(rows, lines):
        f = parse_frame_line(line)
        assert row["tracking"] == str(int(f.tracking))
        assert row["detected"] == str(int(f.box is not None))
        if f.box is not None:
            box = (row["det_blob_x"], row["det_blob_y"], row["det_blob_w"], row["det_blob_h"])
            assert box == tuple(map(str, f.box))
            assert row["score"] == f"{f.score:.3f}"
        if f.tracking:
            assert float(row["det_track_x"]) == pytest.approx(f.x, abs=5e-4)
            assert float(row["det_radius"]) == pytest.approx(f.radius, abs=5e-4)
    assert report.frames_tracking == sum(parse_frame_line(x).tracking for x in lines)


@pytest.mark.parametrize("legacy", [False, True], ids=["default", "legacy"])
def test_sim_matches_eval_with_distractors_and_occlusion(busy_pngs, legacy):
    profile = green(legacy=legacy)
    lines, loop = sim_lines(profile, busy_pngs, SETUP + 60)
    frames = assert_parity(profile, busy_pngs, lines, loop)
    assert len(frames) == 60
    assert any(f.box is None for f in frames) and any(f.box is not None for f in frames)


def with_highlight(profile, highlight_min):
    return dataclasses.replace(profile, detector=dataclasses.replace(
        profile.detector, highlight_min=highlight_min))


def test_sim_matches_eval_with_the_highlight_stage(glint_pngs):
    """The camera's get_statistics(roi=box).l_max() and the host's box_l_max choose alike:
    the big disc only in the frames where it has a glint, else the small one behind it."""
    profile = with_highlight(green(), 85)
    lines, loop = sim_lines(profile, glint_pngs, SETUP + 60)
    frames = assert_parity(profile, glint_pngs, lines, loop)
    plain = [parse_frame_line(x) for x in sim_lines(green(), glint_pngs, SETUP + 60)[0]]
    assert len(frames) == len(plain) == 60
    # the stage changed the choice in some frames, and kept it in others
    changed = [a.box != b.box for a, b in zip(frames, plain)]
    assert 5 < sum(changed) < 55


def test_sim_matches_eval_at_qvga(busy_pngs):
    """240x160 frames enlarged to 320x240 (cv2.INTER_AREA on both sides)."""
    p = green()
    profile = dataclasses.replace(p, camera=dataclasses.replace(p.camera, framesize="QVGA"))
    lines, loop = sim_lines(profile, busy_pngs, SETUP + 30)
    assert len(assert_parity(profile, busy_pngs, lines, loop)) == 30


def test_sim_matches_eval_with_identity_gains_locked(disc_mp4):
    profile = green(gains=IDENTITY_GAINS)
    lines, loop = sim_lines(profile, disc_mp4, SETUP + 70 - FIRST)
    assert_parity(profile, disc_mp4, lines, loop)


@pytest.mark.shared_data
@pytest.mark.parametrize("legacy", [False, True], ids=["default", "legacy"])
def test_sim_matches_eval_on_real_nicla_frames(shared_data, legacy):
    video = shared_data / "nicla_frames"
    profile = green(legacy=legacy)
    lines, loop = sim_lines(profile, video, SETUP + 92)
    assert sorted({k % 92 for k in loop}) == list(range(92))  # every real frame, once or twice
    frames = assert_parity(profile, video, lines, loop)
    assert len(frames) == 92 and sum(f.box is not None for f in frames) > 20


@pytest.mark.shared_data
def test_sim_matches_eval_on_real_nicla_frames_with_the_highlight_stage(shared_data):
    video = shared_data / "nicla_frames"
    profile = with_highlight(green(), 90)
    lines, loop = sim_lines(profile, video, SETUP + 92)
    frames = assert_parity(profile, video, lines, loop)
    assert len(frames) == 92 and sum(f.box is not None for f in frames) > 20


@pytest.mark.shared_data
def test_sim_matches_eval_on_real_nicla_frames_with_the_l_ceiling(shared_data):
    """profiles/purple.toml (highlight 85, l_mean_max fitted): the camera's
    get_statistics(roi=box).l_mean() and the host's box_l_stats reject the same bright
    candidates; without the ceiling some frames choose otherwise."""
    from balloon_cli import profile as profiles

    video = shared_data / "nicla_frames"
    profile = profiles.load_named("purple")
    assert profile.require_colour().l_mean_max > 0
    lines, loop = sim_lines(profile, video, SETUP + 92)
    frames = assert_parity(profile, video, lines, loop)
    assert len(frames) == 92
    off = profile.with_colour(dataclasses.replace(profile.require_colour(), l_mean_max=0))
    without = host_bodies(off, video, loop)
    changed = sum(camera_body(line) != body for line, body in zip(lines, without))
    assert changed >= 5, changed


def _flash_then_monitor(profile, video, uid, frames):
    url = f"emu://nicla?video={video}&fps={FPS:g}&keep=1&uid={uid}"
    result = flash(profile, port=url)
    assert result.uploaded and result.reset and len(result.frames) == 3
    seen = []
    with open_transport(f"emu://nicla?serial={uid}", enter_raw=False) as transport:
        outcome = monitor(transport, max_frames=frames, on_frame=lambda f, s: seen.append(f))
    assert outcome.stopped == "frames" and outcome.stats.reconnects == 0
    return result.frames + tuple(seen)


def _loop_start(profile, video):
    result = run_script(render_main(profile), video, frames=SETUP + 1, fps=FPS)
    assert len(frame_lines(result.output)) == 1
    return result.source_frames[-1]


@pytest.mark.parametrize("legacy", [False, True], ids=["default", "legacy"])
def test_flash_and_monitor_match_eval(busy_pngs, legacy):
    profile = green(legacy=legacy)
    got = _flash_then_monitor(profile, busy_pngs, f"3E00310019513330323900{int(legacy) + 10:02d}",
                              40)
    start = _loop_start(profile, busy_pngs)
    last = max(f.n for f in got)
    host = host_bodies(profile, busy_pngs, range(start, start + last + 1))
    for f in got:
        cam = frame_line_body(f.n, None, f.tracking, f.x, f.y, f.radius, f.box, f.score)
        assert cam == host[f.n], f"frame {f.n}: camera {cam!r} != eval {host[f.n]!r}"
    assert len({f.n for f in got}) >= 40


@pytest.mark.shared_data
def test_flash_and_monitor_match_eval_on_real_nicla_frames(shared_data):
    video = shared_data / "nicla_frames"
    profile = green(legacy=True)
    got = _flash_then_monitor(profile, video, "3E0031001951333032390020", 60)
    start = _loop_start(profile, video)
    host = host_bodies(profile, video, range(start, start + max(f.n for f in got) + 1))
    for f in got:
        cam = frame_line_body(f.n, None, f.tracking, f.x, f.y, f.radius, f.box, f.score)
        assert cam == host[f.n], f"frame {f.n}: camera {cam!r} != eval {host[f.n]!r}"
