"""The compiled area shrink gives OpenCV's INTER_AREA bytes, and the detector uses it."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

import balloon_cli.pipeline.resize as resize
from balloon_cli._native import native
from balloon_cli.pipeline.detector import Detector
from balloon_cli.pipeline.resize import area_resize, area_table

from .synth import disc_frame, disc_profile

needs_resize = pytest.mark.skipif(
    native("resize") is None,
    reason="balloon_cli._native.resize is not built, is stale, or BALLOON_NATIVE=0")

#: (input (w, h), output (w, h)): the eval case (QVGA -> HQVGA) first, then scales with
#: other weights: whole in one axis only, odd sizes, barely shrinking, very uneven.
SHRINKS = [((320, 240), (240, 160)), ((640, 480), (240, 160)), ((321, 241), (240, 160)),
           ((320, 240), (319, 239)), ((320, 240), (100, 37)), ((1280, 720), (240, 160)),
           ((176, 144), (160, 120)), ((320, 240), (320, 160)), ((7, 5), (3, 2))]


_OPENCV_RESIZE = cv2.resize  # the tests below count the calls to cv2.resize


def _opencv(img, size_wh):
    return _OPENCV_RESIZE(img, size_wh, interpolation=cv2.INTER_AREA)


def _images(shape, seed):
    rng = np.random.default_rng(seed)
    noise = rng.integers(0, 256, shape, dtype=np.uint8)
    # Few levels make many sums fall on or near .5: the rounding is checked, not luck.
    coarse = (rng.integers(0, 9, shape) * 32).clip(0, 255).astype(np.uint8)
    flat = np.full(shape, 255, np.uint8)  # the top of the range: saturation
    return noise, coarse, flat


@needs_resize
@pytest.mark.parametrize("src_wh, dst_wh", SHRINKS)
@pytest.mark.parametrize("channels", [3, 1, 4])
def test_equals_opencv_byte_for_byte(src_wh, dst_wh, channels, monkeypatch):
    (w, h) = src_wh
    shape = (h, w, channels) if channels > 1 else (h, w)
    calls = []
    monkeypatch.setattr(resize.cv2, "resize",
                        lambda *a, **k: calls.append(a) or _OPENCV_RESIZE(*a, **k))
    for i, img in enumerate(_images(shape, seed=w * 7 + channels)):
        got = area_resize(img, dst_wh)
        want = _opencv(img, dst_wh)
        assert got.shape == want.shape and got.dtype == np.uint8
        np.testing.assert_array_equal(got, want, err_msg=f"image {i}")
    assert calls == []  # the kernel did the work, not OpenCV


@needs_resize
def test_equals_opencv_on_strided_and_real_looking_frames():
    """A crop of a bigger frame (not contiguous) and a smooth synthetic scene."""
    big = np.random.default_rng(3).integers(0, 256, (300, 400, 3), dtype=np.uint8)
    crop = big[10:250, 30:350]
    assert not crop.flags.c_contiguous
    np.testing.assert_array_equal(area_resize(crop, (240, 160)), _opencv(crop, (240, 160)))
    scene = disc_frame(7, (320, 240))
    scene = cv2.GaussianBlur(scene, (9, 9), 3)
    np.testing.assert_array_equal(area_resize(scene, (240, 160)), _opencv(scene, (240, 160)))


@pytest.mark.shared_data
@needs_resize
def test_equals_opencv_on_the_real_frames(shared_data):
    paths = sorted((shared_data / "nicla_frames").glob("*.jpg"))
    if not paths:
        pytest.skip("no nicla_frames")
    for p in paths:
        img = cv2.imread(str(p))
        np.testing.assert_array_equal(area_resize(img, (240, 160)), _opencv(img, (240, 160)),
                                      err_msg=p.name)


@pytest.mark.parametrize("src_wh, dst_wh", [((320, 240), (160, 120)), ((240, 160), (320, 240)),
                                            ((320, 240), (320, 240))])
def test_whole_scales_and_enlarging_are_left_to_opencv(src_wh, dst_wh, monkeypatch):
    """OpenCV takes other paths there (integer averaging, interpolation): area_resize
    hands them over instead of imitating them."""
    calls = []
    monkeypatch.setattr(resize.cv2, "resize",
                        lambda *a, **k: calls.append(a) or _OPENCV_RESIZE(*a, **k))
    img = _images((src_wh[1], src_wh[0], 3), seed=5)[0]
    np.testing.assert_array_equal(area_resize(img, dst_wh), _opencv(img, dst_wh))
    assert len(calls) == 1


def test_native_false_is_opencv(monkeypatch):
    monkeypatch.setattr(resize, "_native", lambda name: pytest.fail("looked up a kernel"))
    img = _images((240, 320, 3), seed=9)[0]
    np.testing.assert_array_equal(area_resize(img, (240, 160), native=False),
                                  _opencv(img, (240, 160)))


def test_area_table_weights():
    """QVGA -> HQVGA: 4 input columns make 3 output ones (3/4 + 1/4, 1/2 + 1/2, 1/4 + 3/4)
    and 3 rows make 2 (2/3 + 1/3, 1/3 + 2/3); every output's weights add up to 1."""
    d, s, w = area_table(320, 240)
    assert list(zip(d[:6], s[:6], w[:6])) == [(0, 0, 0.75), (0, 1, 0.25), (1, 1, 0.5),
                                              (1, 2, 0.5), (2, 2, 0.25), (2, 3, 0.75)]
    d, s, w = area_table(240, 160)
    assert list(zip(d[:4], s[:4])) == [(0, 0), (0, 1), (1, 1), (1, 2)]
    np.testing.assert_array_equal(w[:4], np.float32([2 / 3, 1 / 3, 1 / 3, 2 / 3]))
    for n, m in ((320, 240), (240, 160), (1280, 240), (321, 240)):
        d, s, w = area_table(n, m)
        assert np.all(np.diff(d) >= 0) and d[-1] == m - 1 and s.max() == n - 1
        np.testing.assert_allclose(np.bincount(d, weights=w), 1.0, atol=1e-6)


@needs_resize
def test_detector_on_resized_frames_is_the_same_compiled_or_pure():
    """eval's case: 320x240 frames, an HQVGA profile. The pure detector resizes with
    OpenCV, the compiled one with the kernel: every frame's result is the same."""
    profile = disc_profile()
    frames = [cv2.GaussianBlur(disc_frame(i, (320, 240)), (5, 5), 2) for i in range(24)]
    fast, pure = Detector(profile, kernels="compiled"), Detector(profile, kernels="pure")
    detected = 0
    for f in frames:
        a, b = fast.step(f), pure.step(f)
        assert a.resized_from == b.resized_from == (320, 240)
        assert (a.blob, a.track_x, a.track_y, a.radius) == (b.blob, b.track_x, b.track_y,
                                                            b.radius)
        np.testing.assert_array_equal(a.cells, b.cells)
        detected += a.detected
    assert detected > 10


@needs_resize
def test_the_kernel_refuses_tables_that_point_outside_the_frames():
    """It indexes without bounds checks, so it checks its tables first: a ValueError, never
    a read or write outside the arrays."""
    kernel = native("resize")
    src = np.zeros((240, 320, 3), np.uint8)
    dst = np.empty((160, 240, 3), np.uint8)
    xo, xs, xa = resize._row_table(320, 240, 3)
    yd, ys, ya = area_table(240, 160)
    kernel.area_shrink(src, dst, xo, xs, xa, yd, ys, ya)   # the right tables: fine
    far = xs.copy()
    far[-1] = 320 * 3
    late = ys.copy()
    late[-1] = 240
    low = yd.copy()
    low[5] = 0
    for bad in ((xo, far, xa, yd, ys, ya), (xo, xs, xa, yd, late, ya),
                (xo, xs, xa, low, ys, ya), (xo[:-1], xs, xa, yd, ys, ya),
                (xo, xs, xa, yd, ys[:-1], ya)):
        with pytest.raises(ValueError, match="area_shrink"):
            kernel.area_shrink(src, dst, *bad)
