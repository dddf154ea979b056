"""Scores on hand-made sequences, and the MOT counts cross-checked against motmetrics."""

from __future__ import annotations

import math

import numpy as np
import pytest

from balloon_cli.scoring.metrics import (
    FAIL_UNDER_METRICS,
    METRICS,
    GroundTruth,
    Predictions,
    box_centre_xy,
    check_fail_under,
    iou_xywh,
    score,
)

NAN = math.nan
BOX = (100.0, 100.0, 41.0, 41.0)  # centre (120, 120)


def _seq(track, visible=None, blobs=None, frames=None, box=BOX):
    """track: list of (x, y) or None (not tracking); blobs default to a box around the track."""
    n = len(track)
    visible = [True] * n if visible is None else visible
    tracking = np.array([t is not None for t in track])
    txy = np.array([t if t is not None else (NAN, NAN) for t in track], dtype=float)
    if blobs is None:
        blobs = [(t[0] - 20, t[1] - 20, 41, 41) if t is not None else None for t in track]
    detected = np.array([b is not None for b in blobs])
    bxy = np.array([b if b is not None else (NAN,) * 4 for b in blobs], dtype=float)
    frame = np.arange(n) if frames is None else np.asarray(frames)
    truth = GroundTruth(np.array([box if v else (NAN,) * 4 for v in visible], dtype=float),
                        np.array(visible))
    return Predictions(frame, bxy, detected, tracking, txy), truth


def test_box_centre_and_iou():
    assert box_centre_xy(np.array([[10, 20, 5, 8]])).tolist() == [[12.0, 23.5]]
    a = np.array([[0, 0, 10, 10], [0, 0, 10, 10], [0, 0, 10, 10], [NAN, NAN, NAN, NAN]])
    b = np.array([[0, 0, 10, 10], [5, 0, 10, 10], [20, 20, 5, 5], [0, 0, 10, 10]])
    assert iou_xywh(a, b).tolist() == [1.0, 50 / 150, 0.0, 0.0]


def test_perfect_track():
    p, t = _seq([(120, 120)] * 10)
    s = score(p, t)
    assert s.precision20 == 1.0 and s.recall == 1.0 and s.false_lock_rate == 0.0
    assert s.centre_error_mean_px == 0.0 and s.target_switches == 0
    # IoU 1 > t for all 21 thresholds except t = 1
    assert s.success_curve.tolist() == [1.0] * 20 + [0.0]
    assert s.auc == pytest.approx(20 / 21) and s.success50 == 1.0
    assert s.mot.mota == 1.0 and s.mot.matches == 10 and s.reacquire_frames == ()


def test_centre_error_precision_and_misses():
    # errors 0, 10, 20, 30 px; a frame without lock; a hidden frame (not scored for precision)
    track = [(120, 120), (130, 120), (120, 140), (150, 120), None, (120, 120)]
    p, t = _seq(track, visible=[True, True, True, True, True, False])
    s = score(p, t)
    err = s.per_frame.centre_error_px
    assert err[:4].tolist() == [0, 10, 20, 30] and math.isnan(err[4]) and math.isnan(err[5])
    assert s.visible_frames == 5
    assert s.precision20 == pytest.approx(3 / 5)  # the no-lock frame is a miss
    assert s.precision_curve[10] == pytest.approx(2 / 5)
    assert s.centre_error_mean_px == pytest.approx(15) and s.centre_error_median_px == 15
    # success: frame 4 has no blob -> IoU 0; the hidden frame is not counted
    assert np.isnan(s.per_frame.iou[5]) and s.per_frame.iou[4] == 0


def test_on_target_margin_and_false_locks():
    # box spans x 100..140; margin 10 -> on target for x in [90, 150]
    track = [(150, 120), (151, 120), (89, 120), (120, 120)]
    p, t = _seq(track, visible=[True, True, True, False])
    s = score(p, t, margin_px=10)
    assert s.per_frame.on_target.tolist() == [True, False, False, False]
    assert s.per_frame.false_lock.tolist() == [False, True, True, True]
    assert s.false_lock_frames == 3 and s.hidden_lock_frames == 1
    assert s.false_lock_rate == 0.75 and s.recall == pytest.approx(1 / 3)
    assert score(p, t, margin_px=0).on_target_frames == 0


def test_target_switches():
    on, off = (120, 120), (300, 300)
    # on, off (switch), on, off (switch), lost, off (no: lock restarted), on, hidden, off
    track = [on, off, on, off, None, off, on, off, off]
    visible = [True] * 7 + [False, True]
    p, t = _seq(track, visible=visible)
    assert score(p, t).target_switches == 3  # the last: on, (hidden, still locked), off


def test_reacquire_after_occlusions():
    on, off = (120, 120), (300, 300)
    #        0   1     2     3    4     5    6     7    8     9
    track = [on, None, None, off, off, on, on, None, None, None]
    visible = [True, False, False, True, True, True, False, True, True, False]
    frames = [0, 2, 4, 6, 8, 10, 12, 14, 16, 18]  # stride 2: counted in frame numbers
    p, t = _seq(track, visible=visible, frames=frames)
    s = score(p, t)
    # occlusion 1 ends at frame 6, on target at 10 -> 4; occlusion 2 ends at 14, never again
    assert s.reacquire_frames == (4, None)
    assert s.reacquire_mean_frames == 4 and s.reacquire_failures == 1


def test_hidden_at_the_start_is_not_an_occlusion():
    p, t = _seq([None, (120, 120)], visible=[False, True])
    assert score(p, t).reacquire_frames == ()


def test_no_visible_frames_gives_undefined_scores():
    p, t = _seq([(1, 1), None], visible=[False, False])
    s = score(p, t)
    assert s.precision20 is None and s.auc is None and s.recall is None and s.mota is None
    assert s.false_lock_rate == 0.5 and s.to_dict()["precision_curve"]["share"][0] is None


def test_validation():
    with pytest.raises(ValueError, match="blob_xywh_px must have shape"):
        Predictions(np.arange(2), np.zeros((2, 3)), np.ones(2, bool), np.ones(2, bool),
                    np.zeros((2, 2)))
    with pytest.raises(ValueError, match="frame numbers must increase"):
        Predictions(np.array([1, 1]), np.zeros((2, 4)), np.ones(2, bool), np.ones(2, bool),
                    np.zeros((2, 2)))
    with pytest.raises(ValueError, match="a visible frame needs a finite box"):
        GroundTruth(np.full((1, 4), NAN), np.array([True]))


def test_fail_under():
    p, t = _seq([(120, 120), None])
    s = score(p, t)
    short = check_fail_under(s, {"precision20": 0.4, "recall": 0.6})
    assert [str(x) for x in short] == ["recall = 0.5 is below 0.6"]
    with pytest.raises(KeyError):
        check_fail_under(s, {"false_lock_rate": 0.1})
    assert FAIL_UNDER_METRICS == ("auc", "mota", "precision20", "recall", "success50")
    assert set(s.summary()) == set(METRICS)


# -- motmetrics cross-check --------------------------------------------------------------------

def _random_sequence(seed: int, n: int = 300):
    """A target that hides in runs, and a lock that drops, re-locks and jumps off target."""
    rng = np.random.default_rng(seed)
    visible = np.ones(n, bool)
    tracking = np.ones(n, bool)
    for _ in range(6):
        a = rng.integers(0, n)
        visible[a:a + rng.integers(1, 15)] = False
    for _ in range(8):
        a = rng.integers(0, n)
        tracking[a:a + rng.integers(1, 8)] = False
    track = []
    offset_until = -1
    offset = np.zeros(2)
    for i in range(n):
        if rng.random() < 0.03:
            offset_until = i + rng.integers(2, 20)
            offset = rng.normal(0, 80, 2)
        jitter = rng.normal(0, 4, 2)
        xy = np.array([120.0, 120.0]) + jitter + (offset if i < offset_until else 0)
        track.append(tuple(xy) if tracking[i] else None)
    return _seq(track, visible=visible.tolist())


@pytest.mark.parametrize("seed", [1, 2, 3, 4, 5])
def test_mot_counts_match_motmetrics(seed):
    import motmetrics as mm  # the test extra installs it: a broken install fails, not skips
    p, t = _random_sequence(seed)
    s = score(p, t)
    pf = s.per_frame
    # hypothesis id = lock segment; distance 0 when on target, NaN (no match) otherwise
    segment = np.cumsum(pf.tracking & ~np.concatenate([[False], pf.tracking[:-1]]))
    acc = mm.MOTAccumulator(auto_id=False)
    for i in range(pf.frame.size):
        oids = [1] if pf.visible[i] else []
        hids = [int(segment[i])] if pf.tracking[i] else []
        d = np.full((len(oids), len(hids)), np.nan)
        if oids and hids and pf.on_target[i]:
            d[0, 0] = 0.0
        acc.update(oids, hids, d, frameid=int(pf.frame[i]))
    names = ["num_objects", "num_matches", "num_misses", "num_false_positives",
             "num_switches", "num_fragmentations", "mota"]
    ref = mm.metrics.create().compute(acc, metrics=names, name="x").iloc[0]
    assert s.mot.objects == ref["num_objects"] == s.visible_frames
    assert s.mot.matches == ref["num_matches"]
    assert s.mot.matches + s.mot.id_switches == s.on_target_frames
    assert s.mot.misses == ref["num_misses"]
    assert s.mot.false_positives == ref["num_false_positives"] == s.false_lock_frames
    assert s.mot.id_switches == ref["num_switches"]
    assert s.mot.fragmentations == ref["num_fragmentations"]
    assert s.mot.mota == pytest.approx(ref["mota"])
    assert s.recall == pytest.approx(1 - s.mot.misses / s.mot.objects)
    assert s.mot.id_switches > 0 and s.mot.false_positives > 0  # the sequence exercises them
