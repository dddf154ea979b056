"""Rendering: determinism, truth consistency, and each named scene's ingredients."""

from __future__ import annotations

import hashlib
import math

import cv2
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from balloon_cli.synth import SCENES, Renderer, get_scene


def _digest(scene, frames: int) -> str:
    h = hashlib.sha256()
    for frame, truth in Renderer(scene, frames):
        h.update(frame.tobytes())
        h.update(repr(truth).encode())
    return h.hexdigest()


@pytest.mark.parametrize("name", ["arena", "occlusion"])
def test_same_seed_same_frames_bit_for_bit(name):
    assert _digest(get_scene(name), 12) == _digest(get_scene(name), 12)


def test_different_seed_different_frames():
    assert _digest(get_scene("arena", seed=1), 3) != _digest(get_scene("arena", seed=2), 3)
    a, _ = Renderer(get_scene("clean", seed=1), 1).render(0)
    b, _ = Renderer(get_scene("clean", seed=2), 1).render(0)
    assert np.abs(a.astype(int) - b.astype(int)).mean() > 1.0


def test_frames_do_not_depend_on_clip_length_or_render_order():
    scene = get_scene("arena")
    short, long = Renderer(scene, 40), Renderer(scene, 300)
    for i in (39, 0, 17):  # out of order on purpose
        fs, ts = short.render(i)
        fl, tl = long.render(i)
        assert ts == tl and np.array_equal(fs, fl)


def test_frame_shape_and_type_per_size():
    frame, _ = Renderer(get_scene("clean"), 1).render(0)
    assert frame.shape == (240, 320, 3) and frame.dtype == np.uint8
    frame, truth = Renderer(get_scene("clean", size="HQVGA"), 1).render(0)
    assert frame.shape == (160, 240, 3) and truth.visible == 1


def test_render_outside_the_clip_is_an_error():
    with pytest.raises(IndexError):
        Renderer(get_scene("clean"), 5).render(5)


@pytest.mark.parametrize("name", list(SCENES))
def test_truth_invariants_in_every_scene(render_scene, name):
    truths, _, _ = render_scene(name)
    w, h = get_scene(name).resolution_wh
    assert [t.frame for t in truths] == list(range(len(truths)))
    for t in truths:
        assert 0.0 <= t.occluded_fraction <= 1.0
        if t.visible:
            assert t.w > 0 and t.h > 0
            assert 0 <= t.x and t.x + t.w <= w and 0 <= t.y and t.y + t.h <= h
            assert t.occluded_fraction < 1.0
        else:
            assert (t.x, t.y, t.w, t.h) == (0, 0, 0, 0) and t.occluded_fraction == 1.0


@pytest.mark.parametrize("name", list(SCENES))
def test_target_is_green_inside_its_truth_box(render_scene, green, name):
    truths, _, frames = render_scene(name)
    checked = 0
    for i, frame in frames.items():
        t = truths[i]
        if t.visible and t.occluded_fraction == 0:
            # A disc fills pi/4 of its box; shading and highlights take a little of that.
            assert green(frame, t) > 0.55, (name, i)
            box = cv2.cvtColor(frame[t.y:t.y + t.h, t.x:t.x + t.w], cv2.COLOR_BGR2LAB)
            assert np.median(box[..., 1]) < 128 - 8  # OpenCV LAB: a < 128 is green
            checked += 1
    assert checked >= 3


def test_box_is_exactly_where_the_target_changes_the_image():
    """Recolour only the target: the pixels that change are the truth box's visible ones."""
    base = get_scene("occlusion", crossings=0.0)
    green_r, red_r = Renderer(base, 120), Renderer(base.replace(target_colour="red"), 120)
    partial = 0
    for i in range(0, 120, 3):
        fg, tg = green_r.render(i)
        fr, tr = red_r.render(i)
        assert (tg.x, tg.y, tg.w, tg.h, tg.visible) == (tr.x, tr.y, tr.w, tr.h, tr.visible)
        changed = np.abs(fg.astype(int) - fr.astype(int)).max(axis=2) > 10
        if not tg.visible:
            assert not changed.any(), i
            continue
        ys, xs = np.nonzero(changed)
        # Strongly changed pixels lie inside the box (1 px slack for anti-aliasing) ...
        assert xs.min() >= tg.x - 1 and xs.max() <= tg.x + tg.w and ys.min() >= tg.y - 1
        assert ys.max() <= tg.y + tg.h
        # ... and reach (nearly) all four sides of it.
        assert xs.min() <= tg.x + 2 and xs.max() >= tg.x + tg.w - 3
        assert ys.min() <= tg.y + 2 and ys.max() >= tg.y + tg.h - 3
        partial += 0 < tg.occluded_fraction < 1
    assert partial >= 3


def test_clean_scene_keeps_the_target_whole_and_alone(render_scene):
    truths, objects, _ = render_scene("clean")
    assert all(t.visible for t in truths)
    assert max(t.occluded_fraction for t in truths) < 0.05
    assert all(len(o) == 1 and o[0].kind == "target" for o in objects)


@pytest.mark.parametrize("seed", [None, 1])
def test_occlusion_scene_hides_the_target(render_scene, seed):
    truths, objects, _ = render_scene("occlusion", seed=seed)
    heavy = [t for t in truths if not t.visible or t.occluded_fraction > 0.5]
    assert len(heavy) >= 5
    assert any(0.05 < t.occluded_fraction < 0.5 for t in truths)  # and partly, too
    kinds = {o.kind for frame in objects for o in frame}
    assert kinds & {"hand", "pole", "board", "balloon"}


def test_occlusion_scene_hides_it_fully_at_some_frame(render_scene):
    truths, _, _ = render_scene("occlusion")
    hidden = [t for t in truths if not t.visible]
    assert hidden and all(0 <= t.cx < 320 and 0 <= t.cy < 240 for t in hidden)  # occluded,
    # not out of frame: the centre is in the picture


def test_crossing_scene_has_a_same_coloured_balloon_over_the_targets_path(render_scene):
    truths, objects, frames = render_scene("crossing")
    overlaps = []
    for i, objs in enumerate(objects):
        target = objs[0]
        for o in objs[1:]:
            if o.kind == "crosser":
                assert o.colour == target.colour == "green"
                if math.hypot(o.cx - target.cx, o.cy - target.cy) < target.size + o.size:
                    overlaps.append(i)
    assert overlaps
    # The other balloon is really drawn: green pixels outside the target's box.
    i = next(k for k in frames if any(o.kind == "crosser" and 0 < o.cx < 320 and 0 < o.cy < 240
                                      for o in objects[k]))
    hsv = cv2.cvtColor(frames[i], cv2.COLOR_BGR2HSV)
    green = (hsv[..., 0] >= 25) & (hsv[..., 0] <= 90) & (hsv[..., 1] >= 60)
    t = truths[i]
    green[t.y:t.y + t.h, t.x:t.x + t.w] = False
    assert green.sum() > 300
    # Distractors of other colours are there as well.
    assert {o.colour for o in objects[0] if o.kind == "distractor"} >= {"purple", "red"}


def test_white_wall_scene_has_a_large_bright_low_saturation_region(render_scene):
    _, _, frames = render_scene("white-wall")
    frame = frames[0]
    hsv = cv2.cvtColor(frame, cv2.COLOR_BGR2HSV)
    white = (hsv[..., 2] > 170) & (hsv[..., 1] < 50)
    assert white.mean() > 0.45
    b, g, r = (frame[..., k][white].mean() for k in range(3))
    assert g > r > b  # the sensor's green cast on white


def test_green_cast_is_the_knob_for_white_surfaces():
    plain = get_scene("white-wall", noise=0.0, exposure_drift=0.0, distractors=0)
    none, _ = Renderer(plain.replace(green_cast=0.0), 1).render(0)
    strong, _ = Renderer(plain.replace(green_cast=0.2), 1).render(0)
    y, x = 20, 20  # curtain
    assert abs(int(none[y, x, 1]) - int(none[y, x, 0])) <= 2
    assert int(strong[y, x, 1]) - int(strong[y, x, 0]) > 30


def test_fast_scene_dashes_and_leaves_the_frame(render_scene):
    truths, _, _ = render_scene("fast")
    steps = [math.hypot(b.cx - a.cx, b.cy - a.cy) for a, b in zip(truths, truths[1:])]
    assert max(steps) > 10.0  # px per frame
    assert any(not t.visible for t in truths) and any(t.visible for t in truths[-50:])


def test_exposure_drift_and_noise_knobs():
    scene = get_scene("white-wall")
    r = Renderer(scene, 300)
    gains = [r.exposure(i) for i in range(300)]
    assert max(gains) - min(gains) > 0.1
    means = [r.render(i)[0].mean() for i in (int(np.argmin(gains)), int(np.argmax(gains)))]
    assert means[1] > means[0] * 1.08
    assert {Renderer(scene.replace(exposure_drift=0.0), 300).exposure(i) for i in (0, 99)} == {1.0}
    quiet, _ = Renderer(scene.replace(noise=0.0), 1).render(0)
    noisy, _ = Renderer(scene.replace(noise=6.0), 1).render(0)
    diff = noisy.astype(float) - quiet.astype(float)
    assert 4.5 < diff[30:60, 10:60].std() < 7.5


def test_switching_an_ingredient_off_keeps_the_others():
    scene = get_scene("arena")
    without = Renderer(scene.replace(occluders=0.0), 50)
    assert not any(e.kind in ("hand", "pole", "board", "balloon") for e in without.events)
    assert any(e.kind == "crosser" for e in without.events)
    full = Renderer(scene, 50)
    assert [d.home for d in without.drifters] == [d.home for d in full.drifters]
    assert without.target.pose(30) == full.target.pose(30)
    assert Renderer(scene.replace(distractors=0), 5).drifters == ()


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(name=st.sampled_from(list(SCENES)), seed=st.integers(0, 2**31 - 1),
       frame=st.integers(0, 199), size=st.sampled_from(["QVGA", "HQVGA"]))
def test_truth_invariants_hold_for_any_seed(name, seed, frame, size):
    scene = get_scene(name, seed=seed, size=size)
    img, t = Renderer(scene, 200).render(frame)
    w, h = scene.resolution_wh
    assert img.shape == (h, w, 3)
    if t.visible:
        assert 0 <= t.x < t.x + t.w <= w and 0 <= t.y < t.y + t.h <= h
        assert 0.0 <= t.occluded_fraction < 1.0
    else:
        assert (t.w, t.h, t.occluded_fraction) == (0, 0, 1.0)
