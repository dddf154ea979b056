"""find_blobs on GRAYSCALE masks."""

from __future__ import annotations

import struct
from typing import Any

import numpy as np
import pytest

from balloon_cli.imlib import Blob, fill_rect, find_blobs

FLOAT_FIELDS = ("cxf", "cyf", "rotation", "roundness", "elongation", "density", "compactness", "solidity")
SOLIDITY_TOL = 1e-3  # vectors README: cosf/sinf may move solidity by ~2e-4


def _f32_bits(value: float) -> str:
    return struct.pack(">f", value).hex()


def _mask(h: int, w: int, *rects: tuple[int, int, int, int]) -> np.ndarray:
    m = np.zeros((h, w), np.uint8)
    for r in rects:
        fill_rect(m, *r, 255)
    return m


def test_single_rectangle_fields() -> None:
    blobs = find_blobs(_mask(160, 240, (91, 13, 26, 13)), 50, 50, merge=True)
    assert len(blobs) == 1
    b = blobs[0]
    assert (b.x, b.y, b.w, b.h, b.pixels, b.area, b.count, b.code) == (91, 13, 26, 13, 338, 338, 1, 1)
    assert (b.cx, b.cy, b.cxf, b.cyf) == (104, 19, 103.5, 19.0)
    assert b.perimeter == 98  # the firmware re-counts the top row when it resumes the seed span
    assert (b.density, b.solidity, b.rotation) == (1.0, 1.0, 0.0)
    assert _f32_bits(b.roundness) == "3e7dbc09" and _f32_bits(b.elongation) == "3f4090fe"
    assert _f32_bits(b.compactness) == "3ee26f79"
    assert b.min_corners == ((91, 13), (116, 13), (116, 25), (91, 25))
    assert [b.corners[i] for i in (0, 5, 10, 15)] == [(91, 13), (103, 13), (116, 13), (103, 25)]
    assert b.rect() == (91, 13, 26, 13)


def test_touching_boxes_do_not_merge_at_margin_zero() -> None:
    # Boxes touch at x = 10 and y = 10 (x1 = x0 + w0); the pixels meet only diagonally.
    mask = _mask(30, 30, (2, 2, 8, 8), (10, 10, 8, 8))
    assert len(find_blobs(mask, 1, 1, merge=False)) == 2
    assert len(find_blobs(mask, 1, 1, merge=True, margin=0)) == 2
    merged = find_blobs(mask, 1, 1, merge=True, margin=1)
    assert len(merged) == 1
    m = merged[0]
    assert (m.x, m.y, m.w, m.h, m.pixels, m.count) == (2, 2, 16, 16, 128, 2)
    assert m.area == 256 and m.density == 0.5


def test_filters_apply_before_merging() -> None:
    # A 7x7 square (49 px) overlapping the box of a big L shape is dropped before the merge.
    mask = _mask(40, 40, (0, 0, 30, 3), (0, 0, 3, 30), (15, 15, 7, 7))
    blobs = find_blobs(mask, pixels_threshold=50, area_threshold=50, merge=True)
    assert [(b.pixels, b.count) for b in blobs] == [(30 * 3 + 3 * 27, 1)]
    both = find_blobs(mask, pixels_threshold=49, area_threshold=49, merge=True)
    assert [(b.pixels, b.count) for b in both] == [(30 * 3 + 3 * 27 + 49, 2)]


def test_seed_checkerboard_and_raster_order() -> None:
    mask = np.zeros((6, 8), np.uint8)
    mask[0, 1] = 255  # row 0 seeds at even x only: missed with x_stride=2
    mask[1, 1] = 0
    mask[3, 5] = 255  # row 3 seeds at odd x: found
    mask[5, 0:2] = 255  # two pixels are always hit
    mask[2, 6:8] = 255
    found = find_blobs(mask, 1, 1, x_stride=2)
    assert [(b.x, b.y) for b in found] == [(6, 2), (5, 3), (0, 5)]
    assert [(b.x, b.y) for b in find_blobs(mask, 1, 1, x_stride=1)] == [(1, 0), (6, 2), (5, 3), (0, 5)]
    assert find_blobs(np.zeros((4, 4), np.uint8), 1, 1) == []


def test_threshold_range_and_invert() -> None:
    mask = np.zeros((10, 10), np.uint8)
    mask[1:4, 1:4] = 100
    mask[6:9, 6:9] = 200
    assert [b.x for b in find_blobs(mask, 1, 1, threshold=(50, 150))] == [1]
    assert [b.x for b in find_blobs(mask, 1, 1)] == [6]  # default (127, 255)
    inv = find_blobs(mask, 1, 1, threshold=(1, 255), invert=True)
    assert len(inv) == 1 and inv[0].pixels == 100 - 18


def _compare(blob: Blob, expected: dict[str, Any]) -> dict[str, Any]:
    """Mismatching fields of one blob: name -> (ours, expected)."""
    bad: dict[str, Any] = {}
    for key, value in expected.items():
        if key == "f32_bits":
            continue
        ours = getattr(blob, key)
        if key in FLOAT_FIELDS:
            equal = np.float32(ours) == np.float32(value) and _f32_bits(ours) == expected["f32_bits"][key]
        elif key in ("corners", "min_corners"):
            equal = [list(p) for p in ours] == value
        else:
            equal = ours == value
        if not equal:
            bad[key] = (ours, value)
    return bad


def _ulps(a: float, b: float) -> int:
    ia, ib = (np.float32(v).view(np.int32).item() for v in (a, b))
    return abs(ia - ib)


@pytest.mark.vectors
def test_blobs_match_firmware_vectors(blob_cases: list[dict[str, Any]], vector_counts) -> None:
    total = 0
    hard: list[Any] = []
    solidity_tol_used = 0
    min_corner_px = 0
    merged_rotation_ulp = 0
    for case in blob_cases:
        p = case["params"]
        assert p["invert"] is False and p["roi"] == [0, 0, case["w"], case["h"]] and len(p["thresholds"]) == 1
        got = find_blobs(
            case["mask"],
            p["pixels_threshold"],
            p["area_threshold"],
            p["merge"],
            p["margin"],
            p["x_stride"],
            p["y_stride"],
            tuple(p["thresholds"][0]),
        )
        assert len(got) == len(case["blobs"]), (case["id"], case["kind"])
        for blob, expected in zip(got, case["blobs"], strict=True):
            total += 1
            bad = _compare(blob, expected)
            if "solidity" in bad and abs(blob.solidity - expected["solidity"]) <= SOLIDITY_TOL:
                solidity_tol_used += 1
                del bad["solidity"]
            if "min_corners" in bad:
                ours, exp = bad["min_corners"]
                if all(abs(a - b) <= 1 for pa, pe in zip(ours, exp) for a, b in zip(pa, pe)):
                    min_corner_px += 1
                    del bad["min_corners"]
            # Merged rotation = fast_atan2f of sums of cosf/sinf(rotation) * pixels; we use
            # correctly rounded cos/sin instead of newlib's cosf/sinf: a few ulp at most.
            if "rotation" in bad and expected["count"] > 1 and _ulps(blob.rotation, expected["rotation"]) <= 2:
                merged_rotation_ulp += 1
                del bad["rotation"]
            if bad:
                hard.append((case["id"], case["kind"], bad))
    assert [len(blob_cases), total] == vector_counts("blobs.json")  # public set: 166, 1009
    assert hard == []
    assert solidity_tol_used <= 0.01 * total
    assert min_corner_px <= 0.01 * total
    assert merged_rotation_ulp <= 0.01 * total
