"""The host detector end to end on synthetic frames, and evaluate() on a clip."""

from __future__ import annotations

import csv

import cv2
import numpy as np
import pytest

from balloon_cli.pipeline import Detector
from balloon_cli.scoring.eval import CSV_COLUMNS, evaluate

from .synth import disc_centre, disc_frame, disc_profile, write_clip


@pytest.mark.parametrize("framesize, size", [("HQVGA", (240, 160)), ("QVGA", (320, 240))])
def test_tracker_follows_the_disc(framesize, size):
    det = Detector(disc_profile(framesize=framesize))
    errors = []
    for i in range(30):
        r = det.step(disc_frame(i, size))
        assert r.detected and r.tracking and r.resized_from is None
        cx, cy = disc_centre(i, size)
        errors.append(np.hypot(r.track_x - cx, r.track_y - cy))
        assert r.cells.shape == (12, 18) and r.cells.any()
    # within a few pixels: the mask is made of whole cells (13x13 or 17x20 pixels)
    assert max(errors) < 7.0, errors
    assert np.median(errors) < 4.5, errors


def test_legacy_starts_from_the_origin_and_lags():
    det = Detector(disc_profile(legacy=True))
    first = det.step(disc_frame(0))
    assert first.detected and first.tracking
    assert (first.track_x, first.track_y) == (0, 0)   # the smoothed prediction before the fix
    assert isinstance(first.radius, int)
    late = [det.step(disc_frame(i)) for i in range(1, 30)][-1]
    cx, cy = disc_centre(29, (240, 160))
    assert np.hypot(late.track_x - cx, late.track_y - cy) < 12


def test_no_balloon_no_track():
    det = Detector(disc_profile())
    grey = np.full((160, 240, 3), 128, np.uint8)
    for _ in range(3):
        r = det.step(grey)
        assert not r.detected and not r.tracking and r.track_xy is None and r.n_blobs == 0
        assert not r.cells.any()


def test_other_frame_sizes_are_resized_and_flagged():
    det = Detector(disc_profile())
    r = det.step(disc_frame(0, (480, 320)))
    assert r.resized_from == (480, 320) and r.detected
    cx, cy = disc_centre(0, (240, 160))
    assert abs(r.track_x - cx) < 4 and abs(r.track_y - cy) < 4


def test_rgb565_input_equals_bgr_input():
    from balloon_cli.imlib.lab import bgr888_to_rgb565

    a, b = Detector(disc_profile()), Detector(disc_profile())
    for i in range(5):
        f = disc_frame(i)
        ra, rb = a.step(f), b.step(bgr888_to_rgb565(f))
        assert (ra.blob, ra.track_xy, ra.radius) == (rb.blob, rb.track_xy, rb.radius)
        np.testing.assert_array_equal(ra.confidence, rb.confidence)


def test_evaluate_clip_writes_csv_and_annotated_video(tmp_path):
    clip = write_clip(tmp_path / "disc.mp4", 24)
    seen = []
    report = evaluate(clip, disc_profile(), csv_path=tmp_path / "out.csv",
                      out_path=tmp_path / "annotated.mp4",
                      progress=lambda done, total: seen.append((done, total)))
    assert report.frames == 24 and report.frames_detected == 24
    assert report.frames_tracking == 24 and report.lock_switches == 0
    assert report.jitter_median is not None and 1.0 < report.jitter_median < 6.0
    assert report.fps > 0 and not report.resized
    assert seen[-1] == (24, 24) and len(seen) == 24
    with open(tmp_path / "out.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert tuple(rows[0]) == CSV_COLUMNS and len(rows) == 24
    assert rows[5]["frame"] == "5" and rows[5]["file"] == "" and rows[5]["detected"] == "1"
    cx, cy = disc_centre(5, (240, 160))
    assert abs(float(rows[5]["track_x"]) - cx) < 6 and abs(float(rows[5]["track_y"]) - cy) < 6
    cap = cv2.VideoCapture(str(tmp_path / "annotated.mp4"))
    n = 0
    while cap.read()[0]:
        n += 1
    assert n == 24
    assert not list(tmp_path.glob(".*"))             # no temporary files left


def test_evaluate_counts_a_lock_switch(tmp_path):
    # The disc jumps across the frame at frame 10: the lock follows it, one switch.
    from .synth import write_images

    paths = write_images(tmp_path / "seq", range(20))
    for k in range(10, 20):
        f = np.full((160, 240, 3), 128, np.uint8)
        cv2.circle(f, (190, 40), 22, (40, 190, 40), -1)
        cv2.imwrite(str(paths[k]), f)
    report = evaluate(tmp_path / "seq", disc_profile(), switch_distance=30.0,
                      csv_path=tmp_path / "o.csv")
    assert report.frames == 20 and report.lock_switches >= 1
    with open(tmp_path / "o.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert rows[0]["file"] == "image_0000.png"


def test_evaluate_stride_and_range(tmp_path):
    clip = write_clip(tmp_path / "disc.mp4", 20)
    report = evaluate(clip, disc_profile(), start=4, end=16, stride=3,
                      csv_path=tmp_path / "o.csv")
    assert report.frames == 4
    with open(tmp_path / "o.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert [r["frame"] for r in rows] == ["4", "7", "10", "13"]


def test_measure_ahead_in_another_thread_then_step_equals_step():
    """What `balloon eval` does: measure() in the reading thread, step(measured=) after."""
    from concurrent.futures import ThreadPoolExecutor

    frames = [disc_frame(i, (320, 240)) for i in range(25)]  # resized: HQVGA profile
    a, b = Detector(disc_profile()), Detector(disc_profile())
    with ThreadPoolExecutor(1) as pool:
        measured = list(pool.map(b.measure, frames))
    for i, (f, m) in enumerate(zip(frames, measured)):
        ra, rb = a.step(f, i), b.step(None, i, measured=m)
        assert (ra.detected, ra.blob, ra.tracking, ra.track_x, ra.track_y, ra.radius,
                ra.resized_from) == (rb.detected, rb.blob, rb.tracking, rb.track_x,
                                     rb.track_y, rb.radius, rb.resized_from)
        np.testing.assert_array_equal(ra.confidence, rb.confidence)
    assert rb.resized_from == (320, 240)
    with pytest.raises(ValueError, match="needs a frame"):
        a.step(None)


def test_a_detector_pickles_for_process_pools():
    import pickle

    det = Detector(disc_profile())
    first = det.step(disc_frame(0))
    clone = pickle.loads(pickle.dumps(det))
    a, b = det.step(disc_frame(1)), clone.step(disc_frame(1))
    assert first.detected and (a.track_x, a.track_y, a.blob) == (b.track_x, b.track_y, b.blob)


def test_build_equals_the_dataclass_constructor():
    """result.build: the same frozen object as the constructor, all fields required."""
    import dataclasses

    import pytest

    from balloon_cli.pipeline.result import ChosenBlob, FrameResult, build

    blob = dict(x=1, y=2, w=3, h=4, cx=2, cy=4, pixels=9, score=1.5)
    assert build(ChosenBlob, **blob) == ChosenBlob(**blob)
    kw = dict(index=3, detected=True, blob=ChosenBlob(**blob), tracking=True, track_x=1.0,
              track_y=2.0, radius=3.0, filled=((0, 1),), confidence_rows=((0.5, 1.0),),
              n_blobs=1, resized_from=None)
    a, b = build(FrameResult, **kw), FrameResult(**kw)
    assert {f.name: getattr(a, f.name) for f in dataclasses.fields(FrameResult)} == \
        {f.name: getattr(b, f.name) for f in dataclasses.fields(FrameResult)}
    assert a.cells.tolist() == [[False, True]] and a.confidence.tolist() == [[0.5, 1.0]]
    with pytest.raises(dataclasses.FrozenInstanceError):
        a.index = 4
    with pytest.raises(TypeError, match=r"missing \['resized_from'\]"):
        build(FrameResult, **{k: v for k, v in kw.items() if k != "resized_from"})
