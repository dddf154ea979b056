"""Unit tests of the portable decisions, fixed behaviour and each legacy quirk."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from balloon_cli.pipeline.portable.blobs import blob_score, blob_shape_ok, choose_blob
from balloon_cli.pipeline.portable.confidence import (blob_confidence, colour_confidence,
                                                      lock_boost, new_confidence_grid,
                                                      update_confidence)
from balloon_cli.pipeline.portable.frame import decide_frame
from balloon_cli.pipeline.portable.kalman import (KalmanState, correct, kf_gate_point, kf_new,
                                                  kf_position, kf_radius, predict, smooth)


def unit_params(**extra):
    """A small hand-checkable parameter set: mean (0, 0), precision I."""
    p = {"legacy": False, "width": 240, "height": 160, "grid_rows": 12, "grid_cols": 18,
         "cell_w": 13, "cell_h": 13, "mean": [0.0, 0.0], "precision": [[1.0, 0.0], [0.0, 1.0]],
         "threshold": 0.35 / 2.7, "decay": 0.7, "aspect_min": 0.5, "aspect_max": 2.0,
         "solidity_min": 0.4, "elongation_max": 0.8, "near_radius": 20.0, "near_boost": 1.8,
         "lock_boost": True, "highlight_min": 0, "l_mean_max": 0, "dt": 0.025, "q": 3.0, "r": 10.0, "vel_alpha": 0.6,
         "vel_decay": 0.98, "pos_smooth_alpha": 0.8, "max_cov_trace": 400.0}
    p.update(extra)
    return p


def grid_means(value, rows=12, cols=18):
    return [[value for _ in range(cols)] for _ in range(rows)]


# ----------------------------------------------------------------------------- confidence

def test_colour_confidence_formula():
    p = unit_params()
    assert colour_confidence(0, 0, p) == 1.0
    # m = 1 + 1 = 2: 1 / (1 + 1 + 0.5)
    assert colour_confidence(1, 1, p) == pytest.approx(0.4)
    q = unit_params(mean=[2.0, -1.0], precision=[[2.0, 0.5], [0.5, 1.0]])
    d = np.array([3 - 2.0, 1 + 1.0])
    m = d @ np.array([[2.0, 0.5], [0.5, 1.0]]) @ d
    assert colour_confidence(3, 1, q) == pytest.approx(1 / (1 + 0.5 * m + 0.125 * m * m))


@pytest.mark.parametrize("legacy, expected", [(False, 0.4), (True, 0.8)])
def test_update_adds_confidence_once_fixed_twice_legacy(legacy, expected):
    p = unit_params(legacy=legacy)
    conf = new_confidence_grid(p)
    means = grid_means((9, 9))                    # far away: conf ~ 0 < T
    means[3][4] = (1, 1)                          # conf 0.4 > T
    filled = update_confidence(conf, means, p)
    assert filled == [(3, 4)]
    assert conf[3][4] == pytest.approx(expected)
    # capped at 1.0
    update_confidence(conf, means, p)
    update_confidence(conf, means, p)
    assert conf[3][4] == 1.0


def test_update_decays_cells_below_threshold():
    p = unit_params()
    conf = [[0.5] * 18 for _ in range(12)]
    assert update_confidence(conf, grid_means((9, 9)), p) == []
    assert conf[0][0] == pytest.approx(0.35)
    update_confidence(conf, grid_means((9, 9)), p)
    assert conf[11][17] == pytest.approx(0.5 * 0.7 * 0.7)


def test_threshold_is_strict():
    p = unit_params(threshold=0.4)
    conf = new_confidence_grid(p)
    means = grid_means((9, 9))
    means[0][0] = (1, 1)                          # exactly 0.4: not > T
    assert update_confidence(conf, means, p) == []


def test_blob_confidence_index_ranges():
    p = unit_params()                             # cells 13 x 13
    conf = [[float(r * 100 + c) for c in range(18)] for r in range(12)]
    # x 13..38 (w 26): cols 13 // 13 = 1 .. (13 + 26) // 13 = 3 -> 1, 2, 3 (the seed's
    # range reaches the cell holding pixel x + w); rows 0 // 13 = 0 .. 20 // 13 = 1.
    got = blob_confidence(conf, 13, 0, 26, 20, p)
    cells = [r * 100 + c for r in (0, 1) for c in (1, 2, 3)]
    assert got == pytest.approx(sum(cells) / len(cells))
    # clamped at the grid's edge: x + w = 240 -> col 18 -> min(18, 19) = 18 -> cols 16, 17
    got = blob_confidence(conf, 220, 150, 20, 10, p)
    cells = [r * 100 + c for r in (11,) for c in (16, 17)]
    assert got == pytest.approx(sum(cells) / len(cells))


def test_blob_confidence_outside_grid_is_zero():
    p = unit_params()
    conf = [[1.0] * 18 for _ in range(12)]
    assert blob_confidence(conf, 0, 157, 10, 3, p) == 0.0   # row 12: no cell


def test_lock_boost_sets_3x3_clamped():
    p = unit_params()
    conf = [[0.25] * 18 for _ in range(12)]
    lock_boost(conf, 0, 0, p)                     # corner: 2 x 2 cells inside the grid
    assert [conf[r][c] for r in (0, 1) for c in (0, 1)] == [1.0] * 4
    assert conf[2][0] == 0.25 and conf[0][2] == 0.25
    lock_boost(conf, -50.7, 500, p)               # clamped to row 11, col 0
    assert conf[11][0] == 1.0 and conf[10][1] == 1.0


# ----------------------------------------------------------------------------- blobs

def blob(x=10, y=10, w=20, h=20, cx=None, cy=None, solidity=0.9, elongation=0.1):
    return (x, y, w, h, x + w // 2 if cx is None else cx, y + h // 2 if cy is None else cy,
            solidity, elongation)


@pytest.mark.parametrize("b, ok", [
    (blob(w=10, h=20), True),                     # aspect 0.5: inclusive
    (blob(w=40, h=20), True),                     # aspect 2.0: inclusive
    (blob(w=9, h=20), False),
    (blob(w=41, h=20), False),
    (blob(solidity=0.4), True),
    (blob(solidity=0.39), False),
    (blob(elongation=0.8), True),
    (blob(elongation=0.81), False),
])
def test_shape_filter(b, ok):
    assert blob_shape_ok(b, unit_params()) is ok


def test_legacy_elongation_limit_never_rejects():
    # OpenMV elongation is in [0, 1]; the seed's limit of 2.0 keeps everything.
    assert blob_shape_ok(blob(elongation=1.0), unit_params(elongation_max=2.0, legacy=True))
    assert not blob_shape_ok(blob(elongation=1.0), unit_params())


def test_score_and_near_boost():
    p = unit_params()
    conf = [[0.5] * 18 for _ in range(12)]
    b = blob(x=26, y=26, w=26, h=26)              # centre (39, 39)
    assert blob_score(b, conf, None, p) == pytest.approx(26 * 26 * 0.5)
    assert blob_score(b, conf, (39 + 19.9, 39), p) == pytest.approx(26 * 26 * 0.5 * 1.8)
    assert blob_score(b, conf, (39 + 20, 39), p) == pytest.approx(26 * 26 * 0.5)  # not < 20


def test_choose_highest_positive_score_first_on_ties():
    p = unit_params()
    conf = [[0.5] * 18 for _ in range(12)]
    small, big = blob(x=0, y=0, w=13, h=13), blob(x=100, y=100, w=39, h=39)
    bad = blob(x=0, y=100, w=80, h=20)            # aspect 4: filtered
    assert choose_blob([small, bad, big], conf, None, p)[0] == 2
    assert choose_blob([small, small], conf, None, p)[0] == 0
    # the near boost can overturn the size: small near the prediction
    assert choose_blob([small, big], [[1.0] * 18 for _ in range(12)], (6, 6), p)[0] == 1
    assert choose_blob([blob(x=0, y=0, w=26, h=26), blob(x=100, y=100, w=30, h=30)],
                       conf, (13, 13), p)[0] == 0
    zero = [[0.0] * 18 for _ in range(12)]
    assert choose_blob([small, big], zero, None, p) == (-1, 0.0)
    assert choose_blob([], conf, None, p) == (-1, 0.0)


def test_highlight_stage_tries_candidates_from_the_best_score_down():
    p = unit_params(highlight_min=90)
    conf = [[0.5] * 18 for _ in range(12)]
    small, mid, big = (blob(x=0, y=0, w=13, h=13), blob(x=50, y=50, w=26, h=26),
                       blob(x=100, y=100, w=39, h=39))
    bad = blob(x=0, y=100, w=80, h=20)            # aspect 4: filtered, never asked
    asked = []

    def lit(boxes):
        def highlight(b):
            asked.append(b[0])
            return (98 if b[0] in boxes else 60, 40)
        return highlight

    # the biggest has no highlight: the next best wins, and nothing after it is asked
    got = choose_blob([small, bad, big, mid], conf, None, p, lit({0, 50}))
    assert got == (3, 26 * 26 * 0.5) and asked == [100, 50]
    # the best passes: one look only
    asked.clear()
    assert choose_blob([small, bad, big, mid], conf, None, p, lit({100}))[0] == 2
    assert asked == [100]
    # none passes: no target, every candidate asked once
    asked.clear()
    assert choose_blob([small, big], conf, None, p, lit(set())) == (-1, 0.0)
    assert sorted(asked) == [0, 100]
    # ties keep the first index, as without the stage
    assert choose_blob([small, small], conf, None, p, lit({0}))[0] == 0
    # the threshold is inclusive
    assert choose_blob([small], conf, None, unit_params(highlight_min=60), lit(set()))[0] == 0


def test_highlight_stage_is_off_at_zero_or_without_a_function():
    conf = [[0.5] * 18 for _ in range(12)]
    blobs = [blob(x=0, y=0, w=13, h=13), blob(x=100, y=100, w=39, h=39)]

    def never(b):
        raise AssertionError("asked although the stage is off")

    assert choose_blob(blobs, conf, None, unit_params(highlight_min=0), never)[0] == 1
    assert choose_blob(blobs, conf, None, unit_params(highlight_min=90), None)[0] == 1
    assert choose_blob(blobs, conf, None, unit_params(l_mean_max=60), None)[0] == 1


def test_l_ceiling_rejects_boxes_bright_all_over():
    """l_mean_max: a candidate whose box's mean L is above it is passed over (the bright
    window or curtain), inclusive at the ceiling; it works alone or with the highlight."""
    conf = [[0.5] * 18 for _ in range(12)]
    small, big = blob(x=0, y=0, w=13, h=13), blob(x=100, y=100, w=39, h=39)
    stats = {0: (95, 45), 100: (97, 80)}    # the big one is bright all over
    asked = []

    def box_l(b):
        asked.append(b[0])
        return stats[b[0]]

    assert choose_blob([small, big], conf, None, unit_params(l_mean_max=60), box_l)[0] == 0
    assert asked == [100, 0]
    assert choose_blob([small, big], conf, None, unit_params(l_mean_max=80), box_l)[0] == 1
    assert choose_blob([small, big], conf, None, unit_params(l_mean_max=44), box_l) == (-1, 0.0)
    # both halves: the highlight must be there and the box not bright all over
    p = unit_params(highlight_min=96, l_mean_max=60)
    assert choose_blob([small, big], conf, None, p, box_l) == (-1, 0.0)
    p = unit_params(highlight_min=90, l_mean_max=60)
    assert choose_blob([small, big], conf, None, p, box_l)[0] == 0


# ----------------------------------------------------------------------------- Kalman

def _np_predict(x, P, p):
    dt = p["dt"]
    A = np.array([[1, 0, dt, 0], [0, 1, 0, dt], [0, 0, 1, 0], [0, 0, 0, 1]], float)
    x = A @ x
    P = A @ P @ A.T + p["q"] * np.eye(4)
    x[2:] *= p["vel_decay"]
    return x, P


def _np_correct(x, P, z, p):
    H = np.eye(2, 4)
    S = H @ P @ H.T + p["r"] * np.eye(2)
    K = P @ H.T @ np.linalg.inv(S)
    prev = x[:2].copy()
    x = x + K @ (np.asarray(z, float) - H @ x)
    P = (np.eye(4) - K @ H) @ P
    v_obs = (x[:2] - prev) / p["dt"]
    x[2:] = p["vel_alpha"] * v_obs + (1 - p["vel_alpha"]) * x[2:]
    return x, P


def test_predict_and_correct_match_numpy():
    p = unit_params(legacy=True)
    s = kf_new(p)
    x, P = np.zeros(4), np.eye(4)
    for z in [(100, 50), (104, 52), (109, 55), None, (118, 60)]:
        s = predict(s, p)
        x, P = _np_predict(x, P, p)
        if z is not None:
            s = correct(s, z, p)
            x, P = _np_correct(x, P, z, p)
        np.testing.assert_allclose(s.x, x, rtol=1e-12, atol=1e-9)
        np.testing.assert_allclose(s.p, P, rtol=1e-12, atol=1e-12)


def test_first_correction_by_hand():
    # Legacy, from X = 0, P = I: predict gives P00 = 1 + dt^2 + 3; K00 = P00 / (P00 + 10).
    p = unit_params(legacy=True)
    s = predict(kf_new(p), p)
    p00 = 1 + 0.025 ** 2 + 3.0
    assert s.p[0][0] == pytest.approx(p00)
    s = correct(s, (100, 0), p)
    k = p00 / (p00 + 10.0)
    assert s.x[0] == pytest.approx(k * 100)       # only part of the way from 0 to 100
    assert s.tracking


def test_predict_does_not_modify_its_input():
    p = unit_params()
    s0 = correct(kf_new(p), (10, 20), p)
    before = (list(s0.x), [list(r) for r in s0.p])
    predict(s0, p)
    correct(s0, (30, 40), p)
    assert (s0.x, s0.p) == before


def test_reset_when_trace_exceeds_max():
    for legacy in (False, True):
        p = unit_params(legacy=legacy)
        s = predict(kf_new(p), p)
        s = correct(s, (100, 100), p)
        x, P = np.array(s.x), np.array(s.p)
        expected = 0
        while P[0, 0] + P[1, 1] <= 400:
            x, P = _np_predict(x, P, p)
            expected += 1
        n = 0
        while s.tracking:
            s = predict(s, p)
            n += 1
            assert n < 200
        assert n == expected and 30 < n < 80
        assert s.x == [0.0, 0.0, 0.0, 0.0] and s.p == kf_new(p).p


@settings(max_examples=60, deadline=None)
@given(st.lists(st.one_of(st.none(), st.tuples(st.floats(-50, 400), st.floats(-50, 300))),
                min_size=1, max_size=60),
       st.booleans())
def test_covariance_stays_symmetric_positive(measurements, legacy):
    p = unit_params(legacy=legacy)
    s = kf_new(p)
    for z in measurements:
        s = predict(s, p)
        if z is not None:
            s = correct(s, z, p)
        P = np.array(s.p)
        if legacy:
            np.testing.assert_allclose(P, P.T, rtol=1e-9, atol=1e-9)
        else:
            assert (P == P.T).all()
        assert np.linalg.eigvalsh((P + P.T) / 2).min() > 0
        assert kf_radius(s, p) >= 0


# ----------------------------------------------------------------------------- quirks

def test_fixed_state_starts_at_the_first_blob():
    p = unit_params()
    s = correct(predict(kf_new(p), p), (100, 60), p)
    assert s.x == [100.0, 60.0, 0.0, 0.0] and s.s == [100.0, 60.0]
    assert kf_position(s, p) == (100.0, 60.0)


def test_legacy_smooths_while_not_tracking_from_zero():
    p = unit_params(legacy=True)
    s = predict(kf_new(p), p)
    assert s.s == [0.0, 0.0] and not s.tracking   # smoothing runs before any blob
    f = unit_params()
    assert predict(kf_new(f), f).s is None
    assert smooth(predict(kf_new(f), f), f).s is None


def test_fixed_smoothing_follows_the_corrected_position():
    p = unit_params()
    s = correct(kf_new(p), (100, 60), p)
    s = smooth(predict(s, p), p)
    s = correct(predict(s, p), (110, 60), p)
    before = s.s
    s = smooth(s, p)
    assert s.s[0] == pytest.approx(0.8 * s.x[0] + 0.2 * before[0])


def _run(params, frames):
    """decide_frame over frames of blob lists; returns the outputs."""
    conf = [[1.0] * 18 for _ in range(12)]
    state = kf_new(params)
    outs = []
    for blobs in frames:
        state, out = decide_frame(conf, state, blobs, params)
        outs.append((out, [row[:] for row in conf]))
    return outs


def test_reported_position_legacy_lags_fixed_is_this_frame():
    b = blob(x=91, y=41, w=20, h=20)               # centroid (101, 51)
    legacy = _run(unit_params(legacy=True), [[b]])[0][0]
    fixed = _run(unit_params(), [[b]])[0][0]
    # legacy reports int(smoothed prediction before the correction): (0, 0)
    assert legacy[2:4] == (0, 0) and isinstance(legacy[4], int)
    assert fixed[2:4] == (101.0, 51.0)


def test_lock_boost_needs_a_blob_unless_legacy():
    b = blob(x=91, y=41, w=20, h=20)
    for legacy in (True, False):
        p = unit_params(legacy=legacy)
        conf = [[0.5] * 18 for _ in range(12)]
        state = kf_new(p)
        state, _ = decide_frame(conf, state, [b], p)
        conf = [[0.0] * 18 for _ in range(12)]
        state, out = decide_frame(conf, state, [], p)       # nothing seen this frame
        assert state.tracking and out[0] == -1
        boosted = sum(v == 1.0 for row in conf for v in row)
        if legacy:
            assert boosted > 0                    # keeps the lock alive on nothing
        else:
            assert boosted == 0


def test_near_boost_uses_the_prediction():
    p = unit_params()
    s = correct(kf_new(p), (100, 60), p)
    s = predict(s, p)
    assert kf_gate_point(s, p) == (s.x[0], s.x[1])
    assert kf_gate_point(kf_new(p), p) is None
    q = unit_params(legacy=True)
    t = predict(correct(predict(kf_new(q), q), (100, 60), q), q)
    assert kf_gate_point(t, q) == (int(t.s[0]), int(t.s[1]))


def test_not_tracking_reports_nothing():
    out = _run(unit_params(), [[]])[0][0]
    assert out == (-1, 0.0, None, None, None)


def test_state_class_is_plain():
    s = KalmanState([1.0, 2.0, 0.0, 0.0], [[1.0] * 4] * 4, None, False)
    assert s.x[1] == 2.0 and not s.tracking
    assert math.isclose(kf_radius(KalmanState([0] * 4, [[4.5, 0, 0, 0], [0, 4.5, 0, 0],
                                                          [0, 0, 1, 0], [0, 0, 0, 1]], [0, 0],
                                                         True), unit_params()), 3.0)
