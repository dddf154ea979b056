"""The host's fast measurement paths equal imlib's reference functions bit for bit."""

from __future__ import annotations

import dataclasses
import pickle
import struct

import numpy as np
import pytest

from balloon_cli._native import native
from balloon_cli.errors import VideoError
from balloon_cli.imlib.lab import bgr888_to_rgb565, rgb565_to_lab
from balloon_cli.imlib.morph import close, open_
from balloon_cli.imlib.stats import grid_means, statistics
from balloon_cli.pipeline.measure import (CellMeans, MaskBlobs, _build_mask_cv2, bgr_to_rgb565,
                                          box_l_stats,
                                          blob_tuple, build_mask, mask_blobs, morph_close,
                                          morph_open, to_rgb565)
from balloon_cli.pipeline import params_from_profile

from .conftest import make_profile

needs_cellmask = pytest.mark.skipif(
    native("cellmask") is None,
    reason="balloon_cli._native.cellmask is not built, is stale, or BALLOON_NATIVE=0")


def test_rgb565_truncation_equals_imlib():
    rng = np.random.default_rng(1)
    img = rng.integers(0, 256, (37, 53, 3), dtype=np.uint8)
    np.testing.assert_array_equal(bgr_to_rgb565(img), bgr888_to_rgb565(img))
    every = np.arange(256, dtype=np.uint8)
    bb, gg = np.meshgrid(every, every, indexing="ij")
    ramp = np.stack([bb, gg, np.full((256, 256), 7, np.uint8)], -1)
    np.testing.assert_array_equal(bgr_to_rgb565(ramp), bgr888_to_rgb565(ramp))


@pytest.mark.parametrize("rows, cols, size", [(12, 18, (160, 240)), (12, 18, (240, 320)),
                                              (5, 7, (50, 60))])
def test_cell_means_equal_imlib(rows, cols, size):
    rng = np.random.default_rng(rows * cols)
    img = rng.integers(0, 256, size + (3,), dtype=np.uint8)
    img[: size[0] // 2] = (60, 170, 50)                  # flat area: exact integer means
    rgb = bgr888_to_rgb565(img)
    got = np.array(CellMeans(rows, cols)(rgb))
    ref = grid_means(rgb565_to_lab(rgb), rows, cols)[..., 1:3]
    np.testing.assert_array_equal(got, ref)


@pytest.mark.parametrize("k", [1, 2, 3])
@pytest.mark.parametrize("seed", range(4))
def test_morphology_equals_imlib(k, seed):
    rng = np.random.default_rng(seed)
    cells = rng.random((12, 18)) < 0.35
    mask = np.kron(cells, np.ones((13, 13), dtype=bool)).astype(np.uint8) * 255
    mask = np.pad(mask, ((0, 4), (0, 6)))                  # 160 x 240 with the uncovered edge
    noise = (rng.random(mask.shape) < 0.05).astype(np.uint8) * 255
    for m in (mask, noise, mask | noise):
        np.testing.assert_array_equal(morph_close(m, k), close(m, k))
        np.testing.assert_array_equal(morph_open(m, k), open_(m, k))
        np.testing.assert_array_equal(morph_open(morph_close(m, k), k), open_(close(m, k), k))
    assert morph_close(mask, 0) is mask


def test_build_mask_fills_cells():
    params = params_from_profile(make_profile())
    mask = build_mask([(0, 0), (5, 6), (5, 7)], {**params, "close": 0, "open": 0})
    assert mask.shape == (160, 240) and mask.dtype == np.uint8
    assert mask[:13, :13].all() and mask[65:78, 78:104].all()
    assert mask.sum() == 255 * 13 * 13 * 3


def _firmware_mask(filled, w, h, cw, ch, k_close, k_open):
    """The firmware's mask, on the whole frame: draw_rectangle(fill=True), close, open."""
    full = np.zeros((h, w), np.uint8)
    for r, c in filled:
        full[max(0, r * ch):max(0, (r + 1) * ch), max(0, c * cw):max(0, (c + 1) * cw)] = 255
    if k_close > 0:
        full = close(full, k_close)
    if k_open > 0:
        full = open_(full, k_open)
    return full


def _cell_mask_native(filled, params, grow=-1):
    return native("cellmask").cell_mask(filled, params["cell_w"], params["cell_h"], params["width"],
                                        params["height"], params["close"], params["open"],
                                        grow=grow)[0]


#: The two implementations of build_mask: the compiled kernel and numpy + cv2.
MASK_PATHS = {
    "native": pytest.param(_cell_mask_native, marks=needs_cellmask, id="native"),
    "cv2": pytest.param(lambda filled, params, grow=None: _build_mask_cv2(
        filled, params, None if grow is None or grow < 0 else grow), id="cv2"),
}


@pytest.mark.parametrize("path", MASK_PATHS.values())
@pytest.mark.parametrize("framesize, k_close, k_open", [("HQVGA", 2, 2), ("QVGA", 2, 2),
                                                        ("QVGA", 1, 3), ("HQVGA", 4, 0),
                                                        ("HQVGA", 0, 5), ("QVGA", 8, 8)])
def test_build_mask_equals_firmware_morphology_on_the_whole_frame(path, framesize, k_close, k_open):
    """The cropped morphology of both build_mask paths is the firmware's close/open of the
    full mask."""
    params = {**params_from_profile(make_profile(framesize=framesize)),
              "close": k_close, "open": k_open}
    rows, cols, ch, cw = (params[k] for k in ("grid_rows", "grid_cols", "cell_h", "cell_w"))
    rng = np.random.default_rng(k_close * 10 + k_open)
    patterns = [[], [(0, 0)], [(rows - 1, cols - 1)], [(0, cols - 1), (rows - 1, 0)],
                [(3, 3), (4, 4)], [(r, c) for r in range(rows) for c in range(cols)]]
    patterns += [[(r, c) for r in range(rows) for c in range(cols) if rng.random() < p]
                 for p in (0.05, 0.2, 0.5, 0.8) for _ in range(4)]
    for filled in patterns:
        want = _firmware_mask(filled, params["width"], params["height"], cw, ch, k_close, k_open)
        np.testing.assert_array_equal(path(filled, params), want, err_msg=str(filled))
    got = build_mask(patterns[-1], params)  # the dispatching function, whichever path it takes
    assert got.shape == (params["height"], params["width"]) and got.dtype == np.uint8


@pytest.mark.parametrize("path", MASK_PATHS.values())
@pytest.mark.parametrize("k_close, k_open", [(2, 2), (1, 3), (3, 1), (2, 0), (0, 2)])
def test_a_cut_crop_margin_is_caught(path, k_close, k_open):
    """The whole-frame comparison fails when the crop's margin is too small. The least
    exact margin: close needs kc + 1 (its dilate reaches kc beyond the cells' box, and its
    erode must see the 0 beyond that), open 1 (its erode must see a 0 next to the box).
    One pixel less breaks interior cells (open restores cells larger than its window, so
    these are small); the default, 2 * max(kc, ko) + 1, is ample."""
    params = {**params_from_profile(make_profile(framesize="QVGA")), "close": k_close, "open": k_open,
              "cell_w": 4, "cell_h": 3}
    w, h, cw, ch = params["width"], params["height"], params["cell_w"], params["cell_h"]
    least = max(k_close + 1 if k_close > 0 else 0, 1 if k_open > 0 else 0)
    patterns = [[(30, 30)], [(30, 30), (30, 31), (31, 30)], [(20, 30), (20, 32)],
                [(40, 40), (41, 41), (50, 20)]]
    wrong = 0
    for filled in patterns:
        want = _firmware_mask(filled, w, h, cw, ch, k_close, k_open)
        np.testing.assert_array_equal(path(filled, params, least), want)  # tight, still exact
        wrong += not np.array_equal(path(filled, params, least - 1), want)
    assert wrong == len(patterns)


def _cell_patterns(rng, rows, cols):
    """Cell patterns: empty, single cells (corners, edges, inside), all, random densities,
    clusters with gaps and diagonal touches."""
    every = [(r, c) for r in range(rows) for c in range(cols)]
    out = [[], every, [(0, 0)], [(rows - 1, cols - 1)], [(0, cols - 1)], [(rows - 1, 0)],
           [(rows // 2, cols // 2)], [(0, c) for c in range(cols)], [(r, 0) for r in range(rows)]]
    out += [[rc for rc in every if rng.random() < p] for p in (0.03, 0.1, 0.3, 0.6, 0.9)]
    r0, c0 = int(rng.integers(0, rows)), int(rng.integers(0, cols))
    cluster = {(r0, c0)}
    for _ in range(12):
        r, c = sorted(cluster)[int(rng.integers(0, len(cluster)))]
        dr, dc = [(0, 1), (1, 0), (0, -1), (-1, 0), (1, 1), (0, 2)][int(rng.integers(0, 6))]
        cluster.add((min(max(r + dr, 0), rows - 1), min(max(c + dc, 0), cols - 1)))
    out.append(sorted(cluster))
    return out


#: (width, height, cell_w, cell_h): the profiles' grids, grids that leave an uncovered
#: edge, cells smaller than a (2k + 1) window, one-pixel cells, cells wider than a word.
GEOMETRIES = [(240, 160, 13, 13), (320, 240, 17, 20), (320, 240, 26, 20), (100, 70, 9, 7),
              (131, 61, 64, 3), (200, 50, 70, 25), (23, 17, 2, 3), (7, 5, 1, 1), (150, 150, 150, 150),
              (300, 40, 3, 40)]


@needs_cellmask
@pytest.mark.parametrize("w, h, cw, ch", GEOMETRIES)
def test_cell_mask_kernel_equals_firmware_morphology(w, h, cw, ch):
    """The kernel's mask is the firmware's on the whole frame, its window the tight box of
    the set pixels; with `out`, the window's pixels are the same whatever `out` held."""
    kernel = native("cellmask")
    rng = np.random.default_rng(w * h + cw)
    rows, cols = h // ch, w // cw
    stale = rng.integers(0, 256, (h, w), dtype=np.uint8)
    checked = 0
    for k_close, k_open in [(0, 0), (1, 1), (2, 2), (3, 3), (1, 3), (3, 1), (2, 0), (0, 2), (5, 1)]:
        for filled in _cell_patterns(rng, rows, cols):
            want = _firmware_mask(filled, w, h, cw, ch, k_close, k_open)
            got, window = kernel.cell_mask(filled, cw, ch, w, h, k_close, k_open)
            np.testing.assert_array_equal(got, want, err_msg=f"{k_close, k_open} {filled}")
            ys, xs = np.nonzero(want)
            tight = (int(xs.min()), int(ys.min()), int(xs.max()) + 1, int(ys.max()) + 1) if len(xs) else (0, 0, 0, 0)
            assert window == tight
            buf = stale.copy()
            same, window2 = kernel.cell_mask(filled, cw, ch, w, h, k_close, k_open, buf)
            x0, y0, x1, y1 = window
            assert same is buf and window2 == window
            np.testing.assert_array_equal(buf[y0:y1, x0:x1], want[y0:y1, x0:x1])
            checked += 1
    assert checked > 100


@needs_cellmask
def test_cell_mask_kernel_arguments():
    kernel = native("cellmask")
    # Cells outside the frame draw nothing (as draw_rectangle clips); negative k is a no-op;
    # a huge k covers the frame.
    mask, window = kernel.cell_mask([(50, 50), (-3, 0)], 10, 10, 40, 30, 2, 2)
    assert not mask.any() and window == (0, 0, 0, 0)
    mask, window = kernel.cell_mask([(1, 1)], 10, 10, 40, 30, -1, -5)
    assert mask.sum() == 255 * 100 and window == (10, 10, 20, 20)
    np.testing.assert_array_equal(kernel.cell_mask([(1, 1), (2, 3)], 10, 10, 40, 30, 10**6, 0)[0],
                                  close(kernel.cell_mask([(1, 1), (2, 3)], 10, 10, 40, 30, 0, 0)[0], 40))
    assert kernel.cell_mask([], 10, 10, 40, 30, 2, 2)[1] == (0, 0, 0, 0)
    assert kernel.cell_mask([[1, 1]], 10, 10, 40, 30, 0, 0)[1] == (10, 10, 20, 20)  # lists too
    with pytest.raises(ValueError, match="expected 30x40"):
        kernel.cell_mask([(1, 1)], 10, 10, 40, 30, 2, 2, np.zeros((30, 41), np.uint8))
    with pytest.raises(ValueError):
        kernel.cell_mask([(1, 1)], 10, 10, 40, 30, 2, 2, np.zeros((30, 40), np.uint16))


def _blob_key(b):
    """A blob's fields, floats by their bits (so that -0.0 != 0.0 and NaN == NaN)."""
    return tuple(struct.pack(">d", v) if isinstance(v, float) else v for v in dataclasses.astuple(b))


def _pure_mask_blobs(params, monkeypatch):
    monkeypatch.setenv("BALLOON_NATIVE", "0")
    try:
        mb = MaskBlobs(params)
        assert mb._cellmask is None
        return mb
    finally:
        monkeypatch.delenv("BALLOON_NATIVE")


VARIATIONS = [{}, {"close": 1, "open": 3}, {"close": 3, "open": 0}, {"close": 0, "open": 0},
              {"merge": False}, {"margin": 5}, {"pixels_threshold": 1, "area_threshold": 1},
              {"pixels_threshold": 400, "area_threshold": 900, "merge": True, "margin": 0}]


@needs_cellmask
@pytest.mark.parametrize("framesize", ["HQVGA", "QVGA"])
@pytest.mark.parametrize("change", VARIATIONS, ids=[str(v) or "profile" for v in VARIATIONS])
def test_mask_blobs_native_path_equals_the_pure_path(framesize, change, monkeypatch):
    """MaskBlobs with both kernels (cell_mask into a reused buffer, windowed find_blobs)
    gives the blobs and tuples of build_mask + mask_blobs on the pure path, field by field."""
    params = {**params_from_profile(make_profile(framesize=framesize)), **change}
    fast = MaskBlobs(params)
    assert fast._cellmask is not None  # the kernels run
    pure = _pure_mask_blobs(params, monkeypatch)
    rng = np.random.default_rng(len(str(change)) + len(framesize))
    found = 0
    for filled in _cell_patterns(rng, params["grid_rows"], params["grid_cols"]) * 2:
        blobs, tuples = fast.blobs_and_tuples(filled)
        monkeypatch.setenv("BALLOON_NATIVE", "0")
        want = pure.blobs_and_tuples(filled)
        assert want[0] == mask_blobs(build_mask(filled, params), params)
        monkeypatch.delenv("BALLOON_NATIVE")
        assert [_blob_key(b) for b in blobs] == [_blob_key(b) for b in want[0]], filled
        assert tuples == want[1] == [blob_tuple(b) for b in blobs]
        assert fast(filled) == blobs
        found += len(blobs)
    assert found > 5 or change.get("pixels_threshold", 0) >= 400


def test_mask_blobs_memo_returns_fresh_lists_and_survives_pickling():
    params = params_from_profile(make_profile())
    mb = MaskBlobs(params, size=2)
    filled = [(3, 3), (3, 4), (4, 3), (4, 4)]
    blobs, tuples = mb.blobs_and_tuples(filled)
    assert blobs and tuples == [blob_tuple(b) for b in blobs]
    blobs.clear()
    tuples.append("junk")
    again = mb.blobs_and_tuples(filled)  # a memo hit: the same contents, new lists
    assert again[0] == mb(filled) and len(again[1]) == len(again[0])
    assert again[0][0] is mb(filled)[0]
    assert mb.blobs_and_tuples([list(rc) for rc in filled]) == again  # cells as lists
    for other in ([(0, 0)], [(9, 9)], [(1, 1)]):
        mb(other)
    assert len(mb._memo) == 2
    copy = pickle.loads(pickle.dumps(mb))
    assert copy.blobs_and_tuples(filled) == again and copy.size == 2
    assert mb.blobs_and_tuples([]) == ([], [])


def test_to_rgb565_resizes_and_says_so():
    frame = np.zeros((480, 640, 3), np.uint8)
    rgb, resized = to_rgb565(frame, (320, 240))
    assert rgb.shape == (240, 320) and rgb.dtype == np.uint16 and resized == (640, 480)
    rgb, resized = to_rgb565(np.zeros((240, 320), np.uint16), (320, 240))
    assert resized is None


@pytest.mark.parametrize("frame, match", [
    (np.zeros((100, 100), np.uint16), "RGB565 frame is 100x100"),
    (np.zeros((160, 240, 4), np.uint8), "expected a BGR uint8"),
    (np.zeros((4, 60, 3), np.uint8), "frame is 60x4 pixels: the 12x18 grid cannot divide it"),
])
def test_to_rgb565_refuses(frame, match):
    with pytest.raises(VideoError, match=match):
        to_rgb565(frame, (240, 160), (12, 18))


@pytest.mark.parametrize("native_on", [True, False], ids=["kernel", "numpy"])
def test_box_l_stats_are_the_firmwares_l_max_and_l_mean(native_on):
    """The second stage's l_max() and l_mean(): imlib's get_statistics of the box (the
    firmware's float32 histogram mean, floored); for BGR and RGB565 frames, boxes at the
    frame's edges, one pixel, a whole frame, a view of a bigger frame, flat boxes whose
    mean is an exact integer (where float32 can come out one lower), both LAB variants."""
    if native_on and native("means") is None:
        pytest.skip("balloon_cli._native.means is not built, is stale, or BALLOON_NATIVE=0")
    rng = np.random.default_rng(11)
    big = rng.integers(0, 256, (200, 300, 3), dtype=np.uint8)
    flat = np.zeros((160, 240, 3), np.uint8)
    flat[:, :120] = (40, 200, 90)
    flat[:, 120:] = (200, 60, 180)
    frames = [rng.integers(0, 256, (160, 240, 3), dtype=np.uint8), big[20:180, 30:270], flat]
    boxes = [(0, 0, 1, 1), (0, 0, 240, 160), (239, 159, 1, 1), (200, 100, 40, 60),
             (110, 10, 41, 2), (100, 0, 41, 83), (119, 5, 2, 47),
             *[(int(x), int(y), int(w), int(h)) for x, y, w, h in
               zip(rng.integers(0, 200, 40), rng.integers(0, 120, 40),
                   rng.integers(1, 41, 40), rng.integers(1, 41, 40))]]
    inexact = 0
    for frame in frames:
        for board in ("nicla", "lut"):
            lab = rgb565_to_lab(bgr888_to_rgb565(frame), board)
            f565 = bgr888_to_rgb565(frame)
            for box in boxes:
                want = statistics(lab, box)
                got = box_l_stats(frame, box, board, native=native_on)
                assert got == (want.l_max, want.l_mean), (box, board)
                assert box_l_stats(f565, box, board, native=native_on) == got
                x, y, w, h = box
                inexact += want.l_mean != int(np.floor(lab[y:y + h, x:x + w, 0].mean()))
    assert inexact > 0  # the float32 mean differed from the exact one somewhere: checked


def test_the_box_kernel_refuses_a_box_outside_the_frame():
    kernel = native("means")
    if kernel is None:
        pytest.skip("balloon_cli._native.means is not built, is stale, or BALLOON_NATIVE=0")
    from balloon_cli.imlib.lab import l_table

    frame = np.zeros((160, 240, 3), np.uint8)
    assert kernel.box_l_stats(frame, 230, 150, 10, 10, l_table("nicla")) == (0, 0)
    for box in ((231, 150, 10, 10), (-1, 0, 5, 5), (0, 0, 0, 5), (0, 155, 5, 6)):
        with pytest.raises(ValueError, match="box_l_stats"):
            kernel.box_l_stats(frame, *box, l_table("nicla"))
    # the host function reads such boxes as the firmware clips them, without the kernel
    frame[150:, 231:] = 255
    frame[:5, :4] = (40, 200, 90)
    lab = rgb565_to_lab(bgr888_to_rgb565(frame))
    for box in ((231, 150, 10, 10), (-1, -1, 5, 6)):
        want = statistics(lab, box)   # imlib clips the ROI as the firmware does
        assert box_l_stats(frame, box) == (want.l_max, want.l_mean) != (0, 0)
