"""The fast paths are equal to the straightforward (reference) implementations.

* ``ab_grid_means_bgr`` / ``ab_grid_means_rgb565`` versus ``grid_means(rgb565_to_lab(...))``
  and per-cell ``statistics`` (hypothesis, stats vectors, adversarial near-integer means).
* ``find_blobs`` versus a frozen copy of the original implementation
  (``_reference_blobs.py``, which replays the firmware's flood fill span by span),
  on hypothesis masks: unions of random rectangles (raw and after close/open),
  random ellipses and speckle, with random parameters, and masks with more
  components than the flood-fill labels (connectedComponents fallback).
* ``close`` / ``open_`` fast path versus the erode/dilate composition.
"""

from __future__ import annotations

import dataclasses
import importlib.util
import math
import sys
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from balloon_cli.imlib import (
    ab_grid_means_bgr,
    ab_grid_means_rgb565,
    bgr888_to_rgb565,
    close,
    dilate,
    erode,
    fill_rect,
    find_blobs,
    grid_channel_means,
    grid_means,
    lab_table,
    open_,
    rgb565_to_lab,
    statistics,
)
from balloon_cli.imlib import blobs as blobs_mod
from balloon_cli.imlib import stats as stats_mod


def _load_reference() -> Any:
    name = "balloon_imlib_reference_blobs"
    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.spec_from_file_location(name, Path(__file__).with_name("_reference_blobs.py"))
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module


REF = _load_reference()
PIPELINE_FIELDS = ("x", "y", "w", "h", "pixels", "cx", "cy", "area", "solidity", "elongation")


# --------------------------------------------------------------------------- A/B grid means


def _reference_ab(frame_rgb565: np.ndarray, rows: int, cols: int, board: str) -> np.ndarray:
    return grid_means(rgb565_to_lab(frame_rgb565, board), rows, cols)[..., 1:]


def _frame_from(seed: int, h: int, w: int, palette: int, noise: float, flat_frac: float) -> np.ndarray:
    """A BGR frame: palette colours, optional noise, some perfectly flat regions."""
    rng = np.random.default_rng(seed)
    colours = rng.integers(0, 256, (palette, 3))
    frame = colours[rng.integers(0, palette, (h, w))].astype(np.float64)
    frame += rng.normal(0, noise, frame.shape)
    flat = rng.random((h, w)) < flat_frac
    frame[flat] = colours[0]
    return np.clip(frame, 0, 255).astype(np.uint8)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    seed=st.integers(0, 2**32 - 1),
    rows=st.integers(1, 12),
    cols=st.integers(1, 18),
    cell=st.sampled_from([(1, 1), (1, 41), (5, 11), (13, 13), (20, 17), (20, 13), (4, 30), (3, 27), (30, 30)]),
    extra=st.tuples(st.integers(0, 12), st.integers(0, 16)),
    palette=st.integers(1, 5),
    noise=st.sampled_from([0.0, 0.0, 2.0, 10.0, 60.0]),
    flat_frac=st.sampled_from([0.0, 0.5, 1.0]),
    board=st.sampled_from(["nicla", "nicla", "lut"]),
)
def test_ab_grid_means_equal_the_generic_chain(seed: int, rows: int, cols: int, cell: tuple[int, int],
                                               extra: tuple[int, int], palette: int, noise: float,
                                               flat_frac: float, board: str) -> None:
    # Sizes not divisible by the grid: only the top-left rows*ch x cols*cw pixels count.
    h, w = rows * cell[0] + extra[0] % max(rows, 1), cols * cell[1] + extra[1] % max(cols, 1)
    bgr = _frame_from(seed, h, w, palette, noise, flat_frac)
    f565 = bgr888_to_rgb565(bgr)
    expected = _reference_ab(f565, rows, cols, board)
    assert np.array_equal(ab_grid_means_bgr(bgr, rows, cols, board), expected)
    assert np.array_equal(ab_grid_means_rgb565(f565, rows, cols, board), expected)
    assert ab_grid_means_bgr(bgr, rows, cols, board).dtype == np.int64


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), cell=st.sampled_from([(1, 41), (5, 11), (13, 13), (20, 17), (10, 34)]),
       palette=st.integers(1, 4))
def test_ab_grid_means_equal_per_cell_statistics(seed: int, cell: tuple[int, int], palette: int) -> None:
    rng = np.random.default_rng(seed)
    colours = rng.integers(0, 65536, palette, dtype=np.uint16)
    rows, cols = 3, 4
    f565 = colours[rng.integers(0, palette, (rows * cell[0] + 2, cols * cell[1] + 1))]
    lab = rgb565_to_lab(f565)
    got = ab_grid_means_rgb565(f565, rows, cols)
    ch, cw = cell
    for r in range(rows):
        for c in range(cols):
            s = statistics(lab, (c * cw, r * ch, cw, ch))
            assert got[r, c].tolist() == [s.a_mean, s.b_mean]


@pytest.mark.parametrize("n", [41, 47, 55, 61, 82, 83, 94, 97, 107, 109, 110, 115, 121, 169, 260, 340, 507, 508, 520])
def test_near_integer_means_are_exact(n: int) -> None:
    """Cells whose exact mean is an integer or 1/N away from one, with wide value spreads."""
    rng = np.random.default_rng(n)
    table = lab_table("nicla").astype(np.int64)
    a_vals = table[:, 1]
    cells = []
    for target_rem in (0, 1, n - 1, 2, n - 2):
        for _ in range(6):
            px = rng.integers(0, 65536, n).astype(np.uint16)
            # Nudge single pixels until sum(A) % n == target_rem (wide spread kept).
            for _ in range(200):
                rem = int(a_vals[px].sum()) % n
                if rem == target_rem:
                    break
                need = (target_rem - rem) % n
                if need > n // 2:
                    need -= n
                i = int(rng.integers(0, n))
                want = a_vals[px[i]] + max(-20, min(20, need))
                cand = np.flatnonzero(a_vals == want)
                if cand.size:
                    px[i] = cand[rng.integers(0, cand.size)]
            cells.append(px)
    frame = np.stack(cells)  # one cell per row
    lab = rgb565_to_lab(frame)
    got = ab_grid_means_rgb565(frame, len(cells), 1)
    gm = grid_means(lab, len(cells), 1)
    for r in range(len(cells)):
        s = statistics(lab, (0, r, n, 1))
        assert got[r, 0].tolist() == [s.a_mean, s.b_mean]
        assert gm[r, 0].tolist() == [s.l_mean, s.a_mean, s.b_mean]


def test_risky_distance_bound() -> None:
    # Below 508 pixels only exact-integer means need the float32 emulation.
    assert stats_mod._RISKY_ONLY_EXACT_N == 507
    assert stats_mod._risky_distance(340) < 1 <= stats_mod._risky_distance(520)


@pytest.mark.vectors
def test_ab_grid_means_match_firmware_vectors(stats_vectors: dict[str, np.ndarray]) -> None:
    pixels, offsets = stats_vectors["pixels"], stats_vectors["offsets"]
    mismatches = []
    for i in range(len(stats_vectors["w"])):
        px = pixels[offsets[i] : offsets[i + 1]].reshape(int(stats_vectors["h"][i]), int(stats_vectors["w"][i]))
        got = ab_grid_means_rgb565(px, 1, 1)[0, 0].tolist()
        expected = [int(stats_vectors["a_mean"][i]), int(stats_vectors["b_mean"][i])]
        if got != expected:
            mismatches.append((i, str(stats_vectors["kind"][i]), got, expected))
        # The BGR path on the same pixels (bit replication is undone by the truncation).
        r5, g6, b5 = (px >> 11) & 31, (px >> 5) & 63, px & 31
        bgr = np.stack([b5 << 3, g6 << 2, r5 << 3], axis=-1).astype(np.uint8)
        assert ab_grid_means_bgr(bgr, 1, 1)[0, 0].tolist() == got
    assert mismatches == []


@pytest.mark.vectors
def test_ab_grid_means_on_vector_frames_match_generic_chain(stats_vectors: dict[str, np.ndarray]) -> None:
    """Whole 240x160 vector frames on the detector's 12x18 grid (13x13 cells)."""
    pixels, offsets = stats_vectors["pixels"], stats_vectors["offsets"]
    for i in np.flatnonzero(stats_vectors["w"] == 240):
        px = pixels[offsets[i] : offsets[i + 1]].reshape(160, 240)
        assert np.array_equal(ab_grid_means_rgb565(px, 12, 18), _reference_ab(px, 12, 18, "nicla"))


def test_bgr565_packing_is_the_truncation_for_every_colour() -> None:
    """OpenCV's BGR2BGR565 (used by ab_grid_means_bgr) == bgr888_to_rgb565 on all 2**24 colours."""
    v = np.arange(256, dtype=np.uint8)
    for b in range(0, 256, 64):
        bgr = np.empty((64, 256, 256, 3), np.uint8)
        bgr[..., 0] = np.arange(b, b + 64, dtype=np.uint8)[:, None, None]
        bgr[..., 1] = v[None, :, None]
        bgr[..., 2] = v[None, None, :]
        flat = bgr.reshape(64 * 256, 256, 3)
        packed = cv2.cvtColor(flat, cv2.COLOR_BGR2BGR565).view(np.uint16)[..., 0]
        assert np.array_equal(packed, bgr888_to_rgb565(flat))


def test_ab_grid_means_errors_and_channel_means() -> None:
    with pytest.raises(ValueError):
        ab_grid_means_bgr(np.zeros((10, 10), np.uint8), 2, 2)
    with pytest.raises(ValueError):
        ab_grid_means_rgb565(np.zeros((10, 10), np.uint16), 20, 2)
    with pytest.raises(ValueError, match="nicla"):
        ab_grid_means_rgb565(np.zeros((10, 10), np.uint16), 2, 2, board="cam")
    rng = np.random.default_rng(5)
    f565 = rng.integers(0, 65536, (48, 52), dtype=np.uint16)
    lab = rgb565_to_lab(f565)
    for ch in range(3):
        assert np.array_equal(grid_channel_means(lab[..., ch], 4, 6, ch), grid_means(lab, 4, 6)[..., ch])


# --------------------------------------------------------------------------- find_blobs


def _compare_blobs(got: list[Any], expected: list[Any]) -> None:
    assert len(got) == len(expected)
    for a, b in zip(got, expected):
        da, db = dataclasses.asdict(a), dataclasses.asdict(b)
        assert da == db


def _rect_mask(data: st.DataObject, h: int, w: int) -> np.ndarray:
    mask = np.zeros((h, w), np.uint8)
    for _ in range(data.draw(st.integers(0, 8))):
        x, y = data.draw(st.integers(-5, w)), data.draw(st.integers(-5, h))
        rw, rh = data.draw(st.integers(1, max(1, w // 2))), data.draw(st.integers(1, max(1, h // 2)))
        fill_rect(mask, x, y, rw, rh, data.draw(st.sampled_from([255, 255, 255, 200, 128, 60])))
    return mask


def _cell_mask(data: st.DataObject) -> np.ndarray:
    """A detector-like mask: grid cells in a random cluster plus a few loose cells."""
    w, h, cw, ch = data.draw(st.sampled_from([(240, 160, 13, 13), (320, 240, 17, 20), (320, 240, 26, 20)]))
    cols, rows = w // cw, h // ch
    mask = np.zeros((h, w), np.uint8)
    r0, c0 = data.draw(st.integers(0, rows - 1)), data.draw(st.integers(0, cols - 1))
    cells = {(r0, c0)}
    for _ in range(data.draw(st.integers(0, 14))):
        r, c = sorted(cells)[data.draw(st.integers(0, len(cells) - 1))]
        dr, dc = data.draw(st.sampled_from([(0, 1), (1, 0), (0, -1), (-1, 0), (1, 1)]))
        cells.add((min(max(r + dr, 0), rows - 1), min(max(c + dc, 0), cols - 1)))
    for _ in range(data.draw(st.integers(0, 4))):
        cells.add((data.draw(st.integers(0, rows - 1)), data.draw(st.integers(0, cols - 1))))
    for r, c in cells:
        fill_rect(mask, c * cw, r * ch, cw, ch, 255)
    if data.draw(st.booleans()):
        mask = open_(close(mask, 2), 2)
    return mask


def _shape_mask(data: st.DataObject, h: int, w: int) -> np.ndarray:
    seed = data.draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    mask = np.zeros((h, w), np.uint8)
    for _ in range(int(rng.integers(0, 6))):
        centre = (int(rng.integers(0, w)), int(rng.integers(0, h)))
        axes = (int(rng.integers(1, max(2, w // 3))), int(rng.integers(1, max(2, h // 3))))
        cv2.ellipse(mask, centre, axes, float(rng.uniform(0, 180)), 0, 360, 255, -1)
        if rng.random() < 0.3:  # a hole
            cv2.ellipse(mask, centre, (max(1, axes[0] // 3), max(1, axes[1] // 3)), 0, 0, 360, 0, -1)
    density = float(rng.choice([0.0, 0.0, 0.02, 0.3]))
    mask[rng.random((h, w)) < density] ^= 255
    return mask


_PARAMS = st.fixed_dictionaries({
    "pixels_threshold": st.sampled_from([1, 2, 10, 50, 100]),
    "area_threshold": st.sampled_from([1, 2, 10, 50, 100]),
    "merge": st.booleans(),
    "margin": st.sampled_from([0, 0, 1, 2, 5]),
    "x_stride": st.sampled_from([1, 2, 2, 3]),
    "y_stride": st.sampled_from([1, 1, 2]),
    "threshold": st.sampled_from([(127, 255), (127, 255), (1, 255), (50, 150), (200, 255)]),
    "invert": st.sampled_from([False, False, False, True]),
})


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(data=st.data(), params=_PARAMS)
def test_find_blobs_equals_reference_on_random_masks(data: st.DataObject, params: dict[str, Any]) -> None:
    kind = data.draw(st.sampled_from(["rects", "cells", "shapes"]))
    if kind == "cells":
        mask = _cell_mask(data)
        if data.draw(st.booleans()):
            params = dict(params, pixels_threshold=50, area_threshold=50, merge=True, margin=0,
                          x_stride=2, y_stride=1, threshold=(127, 255), invert=False)
    else:
        h, w = data.draw(st.integers(1, 90)), data.draw(st.integers(1, 120))
        mask = _rect_mask(data, h, w) if kind == "rects" else _shape_mask(data, h, w)
        if data.draw(st.booleans()):
            mask = open_(close(mask, data.draw(st.integers(1, 2))), data.draw(st.integers(1, 2)))
    before = mask.copy()
    got = find_blobs(mask, **params)
    expected = REF.find_blobs(mask, **params)
    _compare_blobs(got, expected)
    assert np.array_equal(mask, before)  # input untouched
    # Pure: the same call again (after another mask) gives the same answer.
    find_blobs(np.full_like(mask, 255), **params)
    _compare_blobs(find_blobs(mask, **params), got)
    # fields=: the requested fields are exact.
    for fields in (PIPELINE_FIELDS, ("x", "y", "w", "h", "pixels", "cx", "cy", "cxf", "density", "count")):
        part = find_blobs(mask, **params, fields=fields)
        assert [[getattr(b, f) for f in fields] for b in part] == [[getattr(b, f) for f in fields] for b in got]


def test_find_blobs_many_components_uses_the_fallback_exactly() -> None:
    rng = np.random.default_rng(11)
    mask = np.where(rng.random((120, 160)) < 0.35, 255, 0).astype(np.uint8)
    count = cv2.connectedComponents(mask, connectivity=4)[0] - 1
    assert count > blobs_mod._MAX_FLOOD_LABELS
    for params in ({"pixels_threshold": 1, "area_threshold": 1}, {"pixels_threshold": 4, "area_threshold": 4, "merge": True}):
        _compare_blobs(find_blobs(mask, **params), REF.find_blobs(mask, **params))


def test_find_blobs_several_runs_per_row_use_the_general_span_order() -> None:
    # A U shape, a ring and a comb: rows with several runs of one component.
    mask = np.zeros((60, 90), np.uint8)
    fill_rect(mask, 5, 5, 6, 40)
    fill_rect(mask, 25, 5, 6, 40)
    fill_rect(mask, 5, 40, 26, 6)
    cv2.circle(mask, (60, 25), 15, 255, -1)
    cv2.circle(mask, (60, 25), 7, 0, -1)
    for x in range(36, 50, 3):
        fill_rect(mask, x, 48, 2, 10)
    fill_rect(mask, 36, 56, 14, 2)
    for xs in (1, 2, 3):
        params = {"pixels_threshold": 1, "area_threshold": 1, "x_stride": xs}
        _compare_blobs(find_blobs(mask, **params), REF.find_blobs(mask, **params))
    _compare_blobs(find_blobs(mask, 1, 1, merge=True, margin=3), REF.find_blobs(mask, 1, 1, merge=True, margin=3))


@pytest.mark.vectors
def test_find_blobs_equals_reference_on_vector_masks(blob_cases: list[dict[str, Any]]) -> None:
    for case in blob_cases:
        p = case["params"]
        args = (case["mask"], p["pixels_threshold"], p["area_threshold"], p["merge"], p["margin"], p["x_stride"],
                p["y_stride"], tuple(p["thresholds"][0]))
        _compare_blobs(find_blobs(*args), REF.find_blobs(*args))


def test_edge_angles_keep_the_long_double_fma_exact() -> None:
    """cos/sin of -fast_atan2f(dy, dx) are 0 or >= 2**-26 in magnitude (see blobs._LD_EXACT)."""
    ks = list(range(-64, 65)) + [-2047, -2046, -1025, -1024, -1023, 1023, 1024, 1025, 2046, 2047]
    smallest = 1.0
    for dy in ks:
        for dx in ks:
            for v in blobs_mod._edge_rotation(dy, dx)[1:]:
                if v != 0:
                    smallest = min(smallest, abs(v))
    assert smallest >= 2.0**-26


def test_axis_angle_tables_are_exact() -> None:
    # The list-based tie replay at 0 and 180 degrees relies on z = l and z = -r exactly.
    assert (blobs_mod._COS[0], blobs_mod._SIN[0], blobs_mod._COS[10], blobs_mod._SIN[10]) == (1.0, 0.0, -1.0, 0.0)


def test_fields_placeholders_and_validation() -> None:
    mask = np.zeros((40, 50), np.uint8)
    fill_rect(mask, 5, 5, 20, 12)
    full = find_blobs(mask, 1, 1)[0]
    part = find_blobs(mask, 1, 1, fields=("x", "cx", "elongation"))[0]
    assert (part.x, part.cx, part.elongation, part.pixels, part.density) == (full.x, full.cx, full.elongation,
                                                                              full.pixels, full.density)
    assert part.perimeter == -1 and math.isnan(part.compactness) and math.isnan(part.rotation)
    assert math.isnan(part.solidity) and part.corners == () and part.min_corners == ()
    only_solidity = find_blobs(mask, 1, 1, fields=["solidity"])[0]
    assert only_solidity.solidity == full.solidity and only_solidity.min_corners == full.min_corners
    assert find_blobs(mask, 1, 1, fields=None) == [full]
    with pytest.raises(ValueError, match="unknown blob field"):
        find_blobs(mask, 1, 1, fields=("x", "colour"))


# --------------------------------------------------------------------------- morphology


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), h=st.integers(1, 40), w=st.integers(1, 50), k=st.integers(0, 3),
       kind=st.sampled_from(["binary", "binary", "values"]))
def test_close_open_fast_path_equals_composition(seed: int, h: int, w: int, k: int, kind: str) -> None:
    rng = np.random.default_rng(seed)
    if kind == "binary":
        mask = np.where(rng.random((h, w)) < rng.random(), 255, 0).astype(np.uint8)
    else:
        mask = rng.choice(np.array([0, 1, 128, 255], np.uint8), (h, w))
    assert np.array_equal(close(mask, k), erode(dilate(mask, k), k))
    assert np.array_equal(open_(mask, k), dilate(erode(mask, k), k))
    # The generic threshold path (t > 0 is count based; t = 0 via counts must agree too).
    n = (2 * k + 1) ** 2
    counts_keep = erode(mask, k, threshold=0)
    set_mask = (mask > 0).astype(np.uint8)
    padded = np.pad(set_mask, k, mode="edge")
    windows = np.lib.stride_tricks.sliding_window_view(padded, (2 * k + 1, 2 * k + 1)).sum(axis=(2, 3))
    assert np.array_equal(counts_keep, np.where(windows >= n, mask, 0).astype(np.uint8))
    assert np.array_equal(dilate(mask, k), np.where(windows > 0, 255, mask).astype(np.uint8))


@settings(max_examples=80, deadline=None)
@given(st.integers(1, 40), st.integers(1, 40), st.integers(0, 2**32 - 1), st.booleans())
def test_ab_cell_means_equal_the_one_cell_grid(h, w, seed, flat):
    from balloon_cli.imlib import ab_cell_means_rgb565, ab_grid_means_rgb565

    rng = np.random.default_rng(seed)
    if flat:  # uniform and near-uniform cells: where the float32 mean can differ from floor
        block = np.full((h, w), rng.integers(0, 65536), np.uint16)
        block.flat[: rng.integers(0, h * w + 1)] = rng.integers(0, 65536)
    else:
        block = rng.integers(0, 65536, (h, w), dtype=np.uint16)
    for board in ("nicla", "lut"):
        assert ab_cell_means_rgb565(block, board) == tuple(ab_grid_means_rgb565(block, 1, 1, board)[0, 0])
