"""GRAYSCALE morphology and drawing."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from balloon_cli.imlib import binary, close, dilate, erode, fill_rect, open_

from .conftest import check_packed

OPS = {0: erode, 1: dilate, 2: open_, 3: close}


def test_dilate_single_pixel_grows_a_square_and_keeps_other_values() -> None:
    img = np.zeros((7, 7), np.uint8)
    img[3, 3] = 5
    img[0, 0] = 0
    out = dilate(img, 1)
    assert out[2:5, 2:5].tolist() == [[255] * 3] * 3
    assert int(out.sum()) == 9 * 255 and img[3, 3] == 5  # input untouched


def test_erode_keeps_original_values_and_replicates_borders() -> None:
    img = np.full((5, 6), 7, np.uint8)
    assert np.array_equal(erode(img, 2), img)  # borders replicate: the full image stays set
    img[2, 3] = 0
    out = erode(img, 1)
    assert out[1:4, 2:5].sum() == 0 and out[0, 0] == 7


def test_threshold_count_rule_with_replicated_border() -> None:
    img = np.zeros((3, 3), np.uint8)
    img[0, 0] = 255
    # Corner pixel of a 3x3 window at (0, 0) sees (0,0) four times (clamped coordinates).
    assert dilate(img, 1, threshold=3)[0, 0] == 255
    assert dilate(img, 1, threshold=4)[0, 0] == 255  # original value kept
    assert dilate(img, 1, threshold=3)[1, 1] == 0  # centre sees it once: 1 > 3 is false
    assert dilate(img, 1, threshold=0)[1, 1] == 255
    # erode with t: cleared when fewer than n - t window pixels are set.
    full = np.full((3, 3), 255, np.uint8)
    full[1, 1] = 255
    full[0, 1] = 0
    assert erode(full, 1, threshold=0)[1, 1] == 0
    assert erode(full, 1, threshold=1)[1, 1] == 255


def test_threshold_zero_matches_opencv_on_binary_masks() -> None:
    rng = np.random.default_rng(0)
    mask = np.where(rng.random((40, 50)) < 0.3, 255, 0).astype(np.uint8)
    kernel = np.ones((5, 5), np.uint8)
    assert np.array_equal(close(mask, 2), cv2.morphologyEx(mask, cv2.MORPH_CLOSE, kernel, borderType=cv2.BORDER_REPLICATE))
    assert np.array_equal(open_(mask, 2), cv2.morphologyEx(mask, cv2.MORPH_OPEN, kernel, borderType=cv2.BORDER_REPLICATE))


def test_binary_and_fill_rect_clipping() -> None:
    img = np.array([[0, 126, 127, 200, 255]], np.uint8)
    assert binary(img, 127, 255).tolist() == [[0, 0, 255, 255, 255]]
    canvas = np.zeros((4, 5), np.uint8)
    fill_rect(canvas, -2, 2, 4, 10, 255)
    assert canvas.tolist() == [[0] * 5, [0] * 5, [255, 255, 0, 0, 0], [255, 255, 0, 0, 0]]
    assert fill_rect(canvas, 10, 10, 3, 3) is canvas and int(canvas.sum()) == 4 * 255
    with pytest.raises(ValueError):
        erode(np.zeros((3, 3, 3), np.uint8), 1)


@pytest.mark.vectors
def test_morphology_matches_firmware_vectors(morph_vectors: dict[str, np.ndarray], vector_counts) -> None:
    v = morph_vectors
    assert [len(v["h"])] == vector_counts("morph.npz")  # public set: 298 cases
    check_packed(v, "inputs", len(v["h"]))  # every input and output pixel belongs to a case
    mismatches = []
    for i in range(len(v["h"])):
        shape = (int(v["h"][i]), int(v["w"][i]))
        src = v["inputs"][v["offsets"][i] : v["offsets"][i + 1]].reshape(shape)
        expected = v["outputs"][v["offsets"][i] : v["offsets"][i + 1]].reshape(shape)
        k, t, op = int(v["ksize"][i]), int(v["threshold"][i]), int(v["op"][i])
        got = OPS[op](src, k, t) if op in OPS else open_(close(src, k, t), k, t)
        if not np.array_equal(got, expected):
            mismatches.append((i, str(v["kind"][i]), op, k, t))
        assert np.array_equal(src, v["inputs"][v["offsets"][i] : v["offsets"][i + 1]].reshape(shape))
    assert mismatches == []
