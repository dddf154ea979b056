"""The compiled find_blobs kernel (balloon_cli._native.blobs_native) equals the pure path.

``find_blobs`` runs the kernel when it is built; ``_find_blobs_py`` is the numpy/OpenCV
implementation it falls back to. Every field of every blob must be identical: same
types, float bits equal (NaN placeholders included). Skipped when the kernel is not
built (or ``BALLOON_NATIVE=0``).
"""

from __future__ import annotations

import dataclasses
import math
import struct
from typing import Any

import cv2
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from balloon_cli._native import native
from balloon_cli.imlib import Blob, close, fill_rect, find_blobs, open_
from balloon_cli.imlib import blobs as blobs_mod
from tests.imlib.test_blobs import SOLIDITY_TOL, _compare, _ulps

KERNEL = native("blobs_native")
pytestmark = pytest.mark.skipif(
    KERNEL is None,
    reason="balloon_cli._native.blobs_native is not built, is stale, or BALLOON_NATIVE=0 "
           "(run `.venv/bin/python hatch_build.py`)",
)

FLOAT_FIELDS = ("cxf", "cyf", "rotation", "roundness", "elongation", "density", "compactness", "solidity")
FIELD_SETS = (
    None,
    ("x", "y", "w", "h", "pixels", "cx", "cy", "area", "solidity", "elongation"),
    ("x", "y", "w", "h", "pixels", "cx", "cy", "cxf", "density", "count"),
    ("perimeter",),
    ("rotation", "corners"),
    ("roundness",),
)


def _value_key(v: Any) -> Any:
    if isinstance(v, float):
        return ("float", struct.pack(">d", v))  # bit-exact, NaN-aware
    if isinstance(v, tuple):
        return ("tuple", tuple(_value_key(x) for x in v))
    return (type(v).__name__, v)


def _diff(got: list[Blob], expected: list[Blob]) -> list[Any]:
    """Differences between two blob lists: [] when identical field by field."""
    if len(got) != len(expected):
        return [("count", len(got), len(expected))]
    out = []
    for i, (a, b) in enumerate(zip(got, expected)):
        if type(a) is not Blob or type(b) is not Blob:
            out.append((i, "type", type(a), type(b)))
            continue
        for f in dataclasses.fields(Blob):
            va, vb = getattr(a, f.name), getattr(b, f.name)
            if _value_key(va) != _value_key(vb):
                out.append((i, f.name, va, vb))
    return out


def _check(mask: np.ndarray, **params: Any) -> list[Blob]:
    """Native and pure agree on every field (and with every ``fields=`` subset)."""
    before = mask.copy()
    got = find_blobs(mask, **params)
    expected = blobs_mod._find_blobs_py(mask, **params)
    assert _diff(got, expected) == [], params
    assert np.array_equal(mask, before)  # input untouched
    for fields in FIELD_SETS[1:]:
        part = find_blobs(mask, **params, fields=fields)
        assert _diff(part, blobs_mod._find_blobs_py(mask, **params, fields=fields)) == [], (params, fields)
    return got


def test_kernel_is_used_and_tables_match() -> None:
    assert KERNEL.tables() == (blobs_mod._COS, blobs_mod._SIN)
    assert tuple(KERNEL.FIELDS) == tuple(f.name for f in dataclasses.fields(Blob))
    assert blobs_mod.plain_blob(KERNEL)


def test_dispatch_native_and_fallback(monkeypatch: pytest.MonkeyPatch) -> None:
    mask = np.zeros((30, 40), np.uint8)
    fill_rect(mask, 3, 4, 10, 7)
    calls: list[int] = []
    pure = blobs_mod._find_blobs_py

    def spy(*args: Any, **kwargs: Any) -> list[Blob]:
        calls.append(1)
        return pure(*args, **kwargs)

    monkeypatch.setattr(blobs_mod, "_find_blobs_py", spy)
    native_result = find_blobs(mask, 1, 1)
    assert calls == []  # the kernel ran
    monkeypatch.setenv("BALLOON_NATIVE", "0")
    assert find_blobs(mask, 1, 1) == native_result
    assert calls == [1]  # BALLOON_NATIVE=0: the pure path


def test_known_rectangle_through_the_kernel() -> None:
    # The same expectations as test_blobs.test_single_rectangle_fields, on the native path.
    mask = np.zeros((160, 240), np.uint8)
    fill_rect(mask, 91, 13, 26, 13)
    (b,) = find_blobs(mask, 50, 50, merge=True)
    assert (b.x, b.y, b.w, b.h, b.pixels, b.area, b.count, b.code) == (91, 13, 26, 13, 338, 338, 1, 1)
    assert (b.cx, b.cy, b.cxf, b.cyf, b.perimeter) == (104, 19, 103.5, 19.0, 98)
    assert struct.pack(">f", b.roundness).hex() == "3e7dbc09"
    assert struct.pack(">f", b.compactness).hex() == "3ee26f79"
    assert b.min_corners == ((91, 13), (116, 13), (116, 25), (91, 25))


# --------------------------------------------------------------------------- golden vectors


@pytest.mark.vectors
def test_native_equals_pure_and_firmware_on_vectors(blob_cases: list[dict[str, Any]]) -> None:
    total = 0
    hard: list[Any] = []
    allowances = {"solidity": 0, "min_corners": 0, "rotation": 0}
    for case in blob_cases:
        p = case["params"]
        args = (case["mask"], p["pixels_threshold"], p["area_threshold"], p["merge"], p["margin"], p["x_stride"],
                p["y_stride"], tuple(p["thresholds"][0]))
        got = find_blobs(*args)
        assert _diff(got, blobs_mod._find_blobs_py(*args)) == [], (case["id"], case["kind"])
        assert len(got) == len(case["blobs"]), (case["id"], case["kind"])
        for blob, expected in zip(got, case["blobs"]):
            total += 1
            bad = _compare(blob, expected)
            if "solidity" in bad and abs(blob.solidity - expected["solidity"]) <= SOLIDITY_TOL:
                allowances["solidity"] += 1
                del bad["solidity"]
            if "min_corners" in bad:
                ours, exp = bad["min_corners"]
                if all(abs(a - b) <= 1 for pa, pe in zip(ours, exp) for a, b in zip(pa, pe)):
                    allowances["min_corners"] += 1
                    del bad["min_corners"]
            if "rotation" in bad and expected["count"] > 1 and _ulps(blob.rotation, expected["rotation"]) <= 2:
                allowances["rotation"] += 1
                del bad["rotation"]
            if bad:
                hard.append((case["id"], case["kind"], bad))
    assert total == sum(len(c["blobs"]) for c in blob_cases) and total > 0
    assert hard == []
    assert all(n <= 0.01 * total for n in allowances.values()), allowances


# --------------------------------------------------------------------------- random masks


def _random_mask(rng: np.random.Generator, kind: str) -> np.ndarray:
    h, w = int(rng.integers(1, 80)), int(rng.integers(1, 110))
    mask = np.zeros((h, w), np.uint8)
    if kind == "rects":
        for _ in range(int(rng.integers(0, 9))):
            fill_rect(mask, int(rng.integers(-5, w)), int(rng.integers(-5, h)), int(rng.integers(1, max(2, w // 2))),
                      int(rng.integers(1, max(2, h // 2))), int(rng.choice([255, 255, 200, 128, 60])))
    elif kind == "noise":
        mask[rng.random((h, w)) < float(rng.choice([0.02, 0.2, 0.45, 0.6, 0.9]))] = 255
    elif kind == "values":
        mask = rng.integers(0, 256, (h, w), dtype=np.uint8)
    elif kind == "lines":
        for _ in range(int(rng.integers(1, 8))):
            p0 = (int(rng.integers(-3, w + 3)), int(rng.integers(-3, h + 3)))
            p1 = (int(rng.integers(-3, w + 3)), int(rng.integers(-3, h + 3)))
            cv2.line(mask, p0, p1, 255, 1)
    elif kind == "pixels":
        n = int(rng.integers(1, 30))
        mask[rng.integers(0, h, n), rng.integers(0, w, n)] = 255
    elif kind == "border":
        mask[:, :] = 255
        fill_rect(mask, 1, 1, max(w - 2, 0), max(h - 2, 0), 0)  # a frame on the image border
        for _ in range(int(rng.integers(0, 4))):
            fill_rect(mask, int(rng.integers(0, w)), int(rng.integers(0, h)), int(rng.integers(1, 6)),
                      int(rng.integers(1, 6)), 255)
    elif kind == "shapes":
        for _ in range(int(rng.integers(1, 6))):
            centre = (int(rng.integers(0, w)), int(rng.integers(0, h)))
            axes = (int(rng.integers(1, max(2, w // 3))), int(rng.integers(1, max(2, h // 3))))
            cv2.ellipse(mask, centre, axes, float(rng.uniform(0, 180)), 0, 360, 255, -1)
            if rng.random() < 0.4:
                cv2.ellipse(mask, centre, (max(1, axes[0] // 3), max(1, axes[1] // 3)), 0, 0, 360, 0, -1)
    elif kind == "full":
        mask[:, :] = 255
    if kind != "values" and rng.random() < 0.35:
        mask = open_(close(mask, int(rng.integers(1, 3))), int(rng.integers(1, 3)))
    return mask


def _cell_mask(rng: np.random.Generator) -> np.ndarray:
    """A detector-like mask: grid cells (a cluster and loose cells), usually closed/opened."""
    w, h, cw, ch = [(240, 160, 13, 13), (320, 240, 17, 20), (320, 240, 26, 20)][int(rng.integers(0, 3))]
    rows, cols = h // ch, w // cw
    mask = np.zeros((h, w), np.uint8)
    cells = {(int(rng.integers(0, rows)), int(rng.integers(0, cols)))}
    for _ in range(int(rng.integers(0, 14))):
        r, c = sorted(cells)[int(rng.integers(0, len(cells)))]
        dr, dc = [(0, 1), (1, 0), (0, -1), (-1, 0), (1, 1)][int(rng.integers(0, 5))]
        cells.add((min(max(r + dr, 0), rows - 1), min(max(c + dc, 0), cols - 1)))
    for _ in range(int(rng.integers(0, 5))):
        cells.add((int(rng.integers(0, rows)), int(rng.integers(0, cols))))
    for r, c in cells:
        fill_rect(mask, c * cw, r * ch, cw, ch, 255)
    if rng.random() < 0.8:
        mask = open_(close(mask, 2), 2)
    return mask


def _random_params(rng: np.random.Generator) -> dict[str, Any]:
    return {
        "pixels_threshold": int(rng.choice([1, 2, 10, 50, 100])),
        "area_threshold": int(rng.choice([1, 2, 10, 50, 100])),
        "merge": bool(rng.random() < 0.5),
        "margin": int(rng.choice([0, 0, 1, 2, 5, -1])),
        "x_stride": int(rng.choice([1, 2, 2, 3, 5])),
        "y_stride": int(rng.choice([1, 1, 2, 3])),
        "threshold": [(127, 255), (127, 255), (1, 255), (50, 150), (200, 255), (0, 0), (-5, 300)][int(rng.integers(0, 7))],
        "invert": bool(rng.random() < 0.2),
    }


KINDS = ("rects", "noise", "values", "lines", "pixels", "border", "shapes", "full", "cells")


@pytest.mark.parametrize("kind", KINDS)
def test_native_equals_pure_on_seeded_random_masks(kind: str) -> None:
    rng = np.random.default_rng(20240 + KINDS.index(kind))
    blobs_seen = 0
    for _ in range(40):
        mask = _cell_mask(rng) if kind == "cells" else _random_mask(rng, kind)
        params = _random_params(rng)
        if kind == "cells" and rng.random() < 0.5:
            params = {"pixels_threshold": 50, "area_threshold": 50, "merge": True, "margin": 0}
        if kind in ("lines", "pixels"):  # thin or tiny components: keep most of them
            params.update(pixels_threshold=min(params["pixels_threshold"], 2), area_threshold=1)
        blobs_seen += len(_check(mask, **params))
    assert blobs_seen > 20  # the comparison is not vacuous


@settings(max_examples=120, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**32 - 1), kind=st.sampled_from(KINDS), params=st.fixed_dictionaries({
    "pixels_threshold": st.integers(0, 60),
    "area_threshold": st.integers(0, 60),
    "merge": st.booleans(),
    "margin": st.integers(-3, 8),
    "x_stride": st.integers(1, 4),
    "y_stride": st.integers(1, 3),
    "threshold": st.tuples(st.integers(-2, 256), st.integers(-2, 257)),
    "invert": st.booleans(),
}))
def test_native_equals_pure_hypothesis(seed: int, kind: str, params: dict[str, Any]) -> None:
    rng = np.random.default_rng(seed)
    mask = _cell_mask(rng) if kind == "cells" else _random_mask(rng, kind)
    _check(mask, **params)


def test_many_components_large_image_and_deep_fills() -> None:
    rng = np.random.default_rng(7)
    # More components than the pure path's flood-fill labels (its connectedComponents fallback).
    noise = np.where(rng.random((240, 320)) < 0.35, 255, 0).astype(np.uint8)
    assert len(_check(noise, pixels_threshold=1, area_threshold=1)) > blobs_mod._MAX_FLOOD_LABELS
    _check(noise, pixels_threshold=2, area_threshold=2, merge=True, margin=1)
    # A comb and a serpentine: many spans per row and a deep span stack.
    comb = np.zeros((200, 300), np.uint8)
    comb[0:4, :] = 255
    comb[:, 0:300:2] = 255
    _check(comb, pixels_threshold=1, area_threshold=1)
    snake = np.zeros((101, 120), np.uint8)
    snake[0::2, 1:-1] = 255
    for y in range(1, 101, 2):
        snake[y, 1 if (y // 2) % 2 else 118] = 255
    (blob,) = _check(snake, pixels_threshold=1, area_threshold=1, x_stride=1)
    assert blob.pixels == int((snake > 0).sum())
    # A larger frame (VGA) of detector-like rectangles.
    big = np.zeros((480, 640), np.uint8)
    for _ in range(12):
        fill_rect(big, int(rng.integers(0, 600)), int(rng.integers(0, 440)), int(rng.integers(5, 90)),
                  int(rng.integers(5, 60)), 255)
    _check(big, pixels_threshold=50, area_threshold=50, merge=True, margin=2)


def test_argument_forms_and_layouts() -> None:
    rng = np.random.default_rng(3)
    mask = _cell_mask(rng)
    fill_rect(mask, 0, 0, 30, 25, 255)
    base = _check(mask, pixels_threshold=50, area_threshold=50, merge=True)
    assert base
    # numpy integers, floats and huge values: the pure semantics (int() / "count >= t").
    _check(mask, pixels_threshold=np.int64(50), area_threshold=np.int32(50), merge=np.bool_(True),
           margin=np.int16(2), x_stride=np.int64(2), y_stride=np.uint8(1), threshold=(np.uint8(127), np.int64(255)))
    for t in (49.5, 50.0, 340.0, 340.5, math.inf, -math.inf, math.nan, 10**30, -10**30):
        _check(mask, pixels_threshold=t, area_threshold=10)
        _check(mask, pixels_threshold=1, area_threshold=t)
    _check(mask, pixels_threshold=1, area_threshold=1, merge=True, margin=10**20)
    _check(mask, pixels_threshold=1, area_threshold=1, merge=True, margin=-10**20)
    _check(mask, pixels_threshold=1, area_threshold=1, margin=2.7, x_stride=2.5, y_stride=1.9, merge=True)
    _check(mask, pixels_threshold=1, area_threshold=1, x_stride=10**12, y_stride=10**12)
    _check(mask, pixels_threshold=1, area_threshold=1, threshold=(126.6, 300.2))
    _check(mask, pixels_threshold=1, area_threshold=1, threshold=(10**20, -10**20))
    # Non-contiguous, Fortran-ordered and read-only masks.
    wide = np.zeros((mask.shape[0], mask.shape[1] * 2), np.uint8)
    wide[:, ::2] = mask
    assert _diff(find_blobs(wide[:, ::2], 50, 50, True), base) == []
    assert _diff(find_blobs(np.asfortranarray(mask), 50, 50, True), base) == []
    ro = mask.copy()
    ro.setflags(write=False)
    assert _diff(find_blobs(ro, 50, 50, True), base) == []
    # Tiny and empty masks, and the errors.
    for shape in ((1, 1), (1, 7), (7, 1), (2, 2)):
        for v in (0, 255):
            _check(np.full(shape, v, np.uint8), pixels_threshold=1, area_threshold=1, x_stride=1)
    for empty in (np.zeros((0, 5), np.uint8), np.zeros((4, 0), np.uint8)):  # whatever the pure path does
        outcomes = []
        for fn in (find_blobs, blobs_mod._find_blobs_py):
            try:
                outcomes.append(fn(empty, 1, 1))
            except Exception as exc:  # noqa: BLE001 - compared, not hidden
                outcomes.append(type(exc))
        assert outcomes[0] == outcomes[1]
    with pytest.raises(ValueError, match="uint8"):
        find_blobs(mask.astype(np.uint16))
    with pytest.raises(ValueError, match="stride"):
        find_blobs(mask, x_stride=0)
    with pytest.raises(ValueError, match="unknown blob field"):
        find_blobs(mask, fields=("x", "colour"))


def test_fields_placeholders_equal_pure() -> None:
    mask = np.zeros((40, 50), np.uint8)
    fill_rect(mask, 5, 5, 20, 12)
    fill_rect(mask, 30, 20, 9, 15)
    full = find_blobs(mask, 1, 1)
    part = find_blobs(mask, 1, 1, fields=("x", "cx", "elongation"))
    assert _diff(part, blobs_mod._find_blobs_py(mask, 1, 1, fields=("x", "cx", "elongation"))) == []
    assert part[0].perimeter == -1 and math.isnan(part[0].compactness) and math.isnan(part[0].rotation)
    assert math.isnan(part[0].solidity) and part[0].corners == () and part[0].min_corners == ()
    assert (part[0].x, part[0].cx, part[0].elongation) == (full[0].x, full[0].cx, full[0].elongation)
    for fields in FIELD_SETS:
        assert _diff(find_blobs(mask, 1, 1, merge=True, margin=20, fields=fields),
                     blobs_mod._find_blobs_py(mask, 1, 1, merge=True, margin=20, fields=fields)) == []


# --------------------------------------------------------------------------- scan window


def _kernel_call(mask: np.ndarray, window: Any = None, **params: Any) -> list[Blob]:
    """KERNEL.find_blobs as the public wrapper calls it (every field), with `window`."""
    p = {"pixels_threshold": 10, "area_threshold": 10, "merge": False, "margin": 0, "x_stride": 2,
         "y_stride": 1, "threshold": (127, 255), "invert": False, **params}
    lo, hi = p["threshold"]
    return KERNEL.find_blobs(np.ascontiguousarray(mask), blobs_mod.at_least(p["pixels_threshold"]),
                             blobs_mod.at_least(p["area_threshold"]), bool(p["merge"]), int(p["margin"]),
                             int(p["x_stride"]), int(p["y_stride"]), int(lo), int(hi), bool(p["invert"]),
                             KERNEL.NEED_ALL, Blob, blobs_mod.plain_blob(KERNEL), window)


def _members(mask: np.ndarray, threshold: tuple[int, int], invert: bool) -> np.ndarray:
    lo, hi = max(int(threshold[0]), 0), min(int(threshold[1]), 255)
    member = (mask >= lo) & (mask <= hi) if lo <= hi else np.zeros(mask.shape, bool)
    return ~member if invert else member


def _windows(rng: np.random.Generator, member: np.ndarray) -> list[tuple[int, int, int, int]]:
    """Windows holding every member: the tight box, random boxes around it (clipped or
    reaching past the image), the whole image."""
    h, w = member.shape
    ys, xs = np.nonzero(member)
    tight = (int(xs.min()), int(ys.min()), int(xs.max()) + 1, int(ys.max()) + 1) if len(xs) else (0, 0, 0, 0)
    grown = [(tight[0] - int(rng.integers(0, 4)), tight[1] - int(rng.integers(0, 4)),
              tight[2] + int(rng.integers(0, 4)), tight[3] + int(rng.integers(0, 4))) for _ in range(2)]
    return [tight, *grown, (0, 0, w, h), (-10**6, -5, w + 10**9, h + 1)]


@pytest.mark.parametrize("kind", KINDS)
def test_windowed_scan_equals_the_whole_image(kind: str) -> None:
    """find_blobs(window=) of any window holding every member pixel gives the whole image's
    blobs, field by field, which are the pure path's."""
    rng = np.random.default_rng(777 + KINDS.index(kind))
    blobs_seen = 0
    for _ in range(40):
        mask = _cell_mask(rng) if kind == "cells" else _random_mask(rng, kind)
        params = _random_params(rng)
        if kind in ("lines", "pixels"):
            params.update(pixels_threshold=min(params["pixels_threshold"], 2), area_threshold=1)
        whole = find_blobs(mask, **params)
        assert _diff(whole, blobs_mod._find_blobs_py(mask, **params)) == [], params
        for window in _windows(rng, _members(mask, params["threshold"], params["invert"])):
            assert _diff(_kernel_call(mask, window, **params), whole) == [], (kind, window, params)
        blobs_seen += len(whole)
    assert blobs_seen > 10


def test_windowed_scan_reads_nothing_outside_the_window() -> None:
    """Pixels outside the window count as non-members whatever they are: the result is the
    one of the mask cleared outside it (so a stale buffer there does no harm)."""
    rng = np.random.default_rng(5)
    for _ in range(60):
        mask = _cell_mask(rng)
        h, w = mask.shape
        x0, x1 = sorted(int(v) for v in rng.integers(0, w + 1, 2))
        y0, y1 = sorted(int(v) for v in rng.integers(0, h + 1, 2))
        inside = np.zeros_like(mask)
        inside[y0:y1, x0:x1] = mask[y0:y1, x0:x1]
        noisy = np.where(rng.random(mask.shape) < 0.5, 255, 0).astype(np.uint8)
        noisy[y0:y1, x0:x1] = mask[y0:y1, x0:x1]
        want = find_blobs(inside, 1, 1, merge=True)
        assert _diff(_kernel_call(noisy, (x0, y0, x1, y1), pixels_threshold=1, area_threshold=1, merge=True),
                     want) == []


def test_windowed_scan_edges() -> None:
    """Windows on the image's border (the top row's perimeter, the clamped initial corners),
    one-pixel and empty windows, blobs touching the window's edge, every stride."""
    mask = np.zeros((30, 40), np.uint8)
    fill_rect(mask, 0, 0, 7, 5)        # the top-left corner of the image
    fill_rect(mask, 33, 22, 7, 8)      # the bottom-right corner
    fill_rect(mask, 15, 10, 1, 1)      # a single pixel
    fill_rect(mask, 18, 12, 9, 4)
    mask[12:16, 20] = 0                # a notch: several spans per row
    for xs, ys in [(1, 1), (2, 1), (3, 2), (5, 3)]:
        params = {"pixels_threshold": 1, "area_threshold": 1, "x_stride": xs, "y_stride": ys}
        whole = find_blobs(mask, **params)
        assert _diff(whole, blobs_mod._find_blobs_py(mask, **params)) == []
        for window in [(0, 0, 40, 30), (0, 0, 41, 31), (-1, -1, 40, 30)]:
            assert _diff(_kernel_call(mask, window, **params), whole) == []
        for x0, y0, x1, y1 in [(15, 10, 27, 16), (15, 10, 16, 11), (0, 0, 7, 5), (33, 22, 40, 30)]:
            part = np.zeros_like(mask)  # the blobs inside the window, touching its edges
            part[y0:y1, x0:x1] = mask[y0:y1, x0:x1]
            assert _diff(_kernel_call(mask, (x0, y0, x1, y1), **params), find_blobs(part, **params)) == []
    for empty in [(0, 0, 0, 0), (5, 5, 5, 9), (7, 3, 2, 9), (50, 50, 60, 60), (-9, -9, 0, 30)]:
        assert _kernel_call(mask, empty, pixels_threshold=1, area_threshold=1) == []
    with pytest.raises(ValueError, match="stride"):
        KERNEL.find_blobs(mask, 1, 1, False, 0, 0, 1, 127, 255, False, KERNEL.NEED_ALL, Blob, False, (0, 0, 0, 0))
