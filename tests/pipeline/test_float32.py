"""Single-precision decisions: the F32 number rounds as float32 arithmetic does, and
`Detector(float32=True)` / `balloon eval --float32` decide with it."""

from __future__ import annotations

import math
import operator

import numpy as np
import pytest

from balloon_cli import profile as profiles
from balloon_cli.pipeline import Detector
from balloon_cli.pipeline.float32 import F32, float32_modules, to_float32
from balloon_cli.pipeline.portable import blobs as real_blobs
from balloon_cli.scoring.eval import csv_row, evaluate
from balloon_cli.scoring.overlay import Scale
from balloon_cli.synth import Renderer, get_scene


def test_f32_rounds_every_operation_as_numpy_float32():
    rng = np.random.default_rng(7)
    xs = np.concatenate([rng.normal(0, 100, 3000), rng.uniform(-1, 1, 1000)]).astype(np.float32)
    ys = np.concatenate([rng.normal(0, 3, 3000), rng.uniform(0.1, 2, 1000)]).astype(np.float32)
    for name in ("add", "sub", "mul", "truediv"):
        op = getattr(operator, name)
        with np.errstate(all="ignore"):
            want = op(xs, ys)
        got = np.array([op(F32(float(a)), F32(float(b))).v for a, b in zip(xs, ys)])
        assert np.array_equal(got, want.astype(np.float64)), name
    # mixed with ints and Python floats: the other operand is made float32 first
    assert (F32(0.1) + 1).v == float(np.float32(np.float32(0.1) + np.float32(1)))
    assert (3 * F32(0.1)).v == float(np.float32(3) * np.float32(0.1))
    assert (1.0 / F32(3.0)).v == float(np.float32(1) / np.float32(3))
    assert F32(0.1).v != 0.1 and F32(0.1) == float(np.float32(0.1))
    assert F32(2.0) > 1 and F32(-1.5) < F32(1.5) and int(F32(2.7)) == 2
    assert abs(F32(-2.5)).v == 2.5 and (-F32(2.5)).v == -2.5 and format(F32(0.5), ".2f") == "0.50"


def test_float32_modules_are_copies_whose_sqrt_rounds():
    mods = float32_modules()
    assert mods.blobs is not real_blobs and mods.compiled is False
    x = F32(2.0)
    r = mods.kalman.math.sqrt(x)
    assert isinstance(r, F32) and r.v == float(np.sqrt(np.float32(2.0)))
    assert real_blobs.math is math   # the real modules keep float64 math
    assert float32_modules() is mods


@pytest.fixture(scope="module")
def clean():
    return [f for f, _ in Renderer(get_scene("clean"), frames=100)]


def test_the_float32_detector_decides_like_float64_here_but_in_float32(clean):
    seed = profiles.load_named("green-samples")
    a, b = Detector(seed), Detector(seed, float32=True)
    moved = 0
    for frame in clean:
        x, y = a.step(frame), b.step(frame)
        assert (x.blob is None) == (y.blob is None) and x.tracking == y.tracking
        if x.blob is not None:
            assert (x.blob.x, x.blob.y, x.blob.w, x.blob.h) == (y.blob.x, y.blob.y, y.blob.w,
                                                                y.blob.h)
        if y.track_x is not None:
            # every reported value is a float32, within a hair of float64's
            assert float(np.float32(y.track_x)) == y.track_x
            assert abs(x.track_x - y.track_x) < 1e-3 and abs(x.track_y - y.track_y) < 1e-3
            moved += (x.track_x, x.track_y) != (y.track_x, y.track_y)
    assert moved > 50      # the arithmetic really is single precision


def test_eval_float32_is_the_float32_detector(tmp_path, clean):
    import cv2

    d = tmp_path / "clip"
    d.mkdir()
    for i, frame in enumerate(clean):
        cv2.imwrite(str(d / f"f_{i:03d}.png"), frame)
    seed = profiles.load_named("green-samples")
    report = evaluate(d, seed, float32=True, csv_path=tmp_path / "e.csv")
    assert report.float32 and report.to_dict()["float32"] is True
    det, plain = Detector(seed, float32=True), Detector(seed)
    rows = (tmp_path / "e.csv").read_text().splitlines()[1:]
    paths = sorted(d.iterdir())
    assert len(rows) == len(paths) == 100
    differs = 0
    scale = Scale.between(det.resolution_wh, report.input_size_wh)  # CSV: input pixels
    for k, (row, path) in enumerate(zip(rows, paths)):
        frame = cv2.imread(str(path))
        assert row.split(",") == csv_row(det.step(frame, k), path.name, scale)
        differs += row.split(",") != csv_row(plain.step(frame, k), path.name, scale)
    assert differs > 0     # the CSV shows the float32 values, not float64's
    assert to_float32([1.5, (2, 0.1)]) == [F32(1.5), (2, F32(0.1))]
