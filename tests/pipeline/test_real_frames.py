"""Real Nicla frames: a profile fitted from the seed's green samples locks onto the balloon.

Labels: tests/data/nicla_labels.csv (hand-drawn boxes around the big green balloon in
12 of frames 0001-0035, 320x240 pixels; see tests/data/README.md).
"""

from __future__ import annotations

import csv
import dataclasses
from pathlib import Path

import pytest

from balloon_cli import profile as profiles
from balloon_cli.colour import gaussian, samples
from balloon_cli.scoring.eval import evaluate

LABELS = Path(__file__).resolve().parents[1] / "data" / "nicla_labels.csv"
pytestmark = pytest.mark.shared_data


def _labels() -> dict[str, tuple[int, int, int, int]]:
    with open(LABELS, newline="") as f:
        return {r["file"]: (int(r["x"]), int(r["y"]), int(r["w"]), int(r["h"]))
                for r in csv.DictReader(f)}


def _green_profile(shared_data: Path, *, legacy: bool, framesize: str) -> profiles.Profile:
    ab = samples.read_samples(shared_data / "samples" / "green_center.txt").ab
    fit = gaussian.fit_gaussian(ab, 0.2)
    c = profiles.Colour(mean=tuple(fit.mean), covariance=tuple(map(tuple, fit.covariance)),
                        epsilon=0.2, n_samples=fit.n_samples)
    p = profiles.Profile.new("green", legacy=legacy).with_colour(c)
    return dataclasses.replace(p, camera=dataclasses.replace(p.camera, framesize=framesize))


@pytest.fixture(scope="module")
def runs(shared_data: Path, tmp_path_factory):
    """evaluate() on frames 0001-0035 for each (legacy, framesize): CSV rows by file."""
    out = {}
    tmp = tmp_path_factory.mktemp("real")
    for legacy, framesize in [(False, "QVGA"), (False, "HQVGA"), (True, "QVGA")]:
        path = tmp / f"{legacy}-{framesize}.csv"
        report = evaluate(shared_data / "nicla_frames" / "image_%04d.jpg",
                          _green_profile(shared_data, legacy=legacy, framesize=framesize),
                          end=35, csv_path=path)
        with open(path, newline="") as f:
            rows = {r["file"]: r for r in csv.DictReader(f)}
        out[(legacy, framesize)] = (report, rows)
    return out


def _locks(rows, scale: float, margin: float = 10.0) -> tuple[int, int]:
    """(frames whose chosen blob centre is in the box, frames whose track is in box+margin)."""
    blob_ok = track_ok = 0
    for name, (x, y, w, h) in _labels().items():
        x, y, w, h = (v * scale for v in (x, y, w, h))
        r = rows[name]
        if r["detected"] == "1":
            cx, cy = float(r["det_blob_cx"]), float(r["det_blob_cy"])  # detector pixels
            blob_ok += x <= cx <= x + w and y <= cy <= y + h
        if r["tracking"] == "1":
            tx, ty = float(r["det_track_x"]), float(r["det_track_y"])
            track_ok += x - margin <= tx <= x + w + margin and y - margin <= ty <= y + h + margin
    return blob_ok, track_ok


def test_labels_are_small_and_inside_the_frames():
    labels = _labels()
    assert 8 <= len(labels) <= 20
    for x, y, w, h in labels.values():
        assert 0 <= x and 0 <= y and x + w <= 320 and y + h <= 240 and w > 20 and h > 20


@pytest.mark.parametrize("framesize, scale", [("QVGA", 1.0), ("HQVGA", 0.75)])
def test_fixed_detector_locks_onto_the_balloon(runs, framesize, scale):
    report, rows = runs[(False, framesize)]
    assert report.frames == 35 and report.resized == (framesize != "QVGA")
    assert report.frames_tracking >= 30
    blob_ok, track_ok = _locks(rows, scale)
    n = len(_labels())
    # measured: 11/12 and 11/12 (QVGA), 10/12 and 11/12 (HQVGA); 0008 is missed (the
    # model picks the small balloons: the big one is lit yellow-green there)
    assert blob_ok >= n - 3, (blob_ok, n)
    assert track_ok >= n - 3, (track_ok, n)


def test_legacy_track_lags_behind_the_fixed_one(runs):
    _, fixed = runs[(False, "QVGA")]
    _, legacy = runs[(True, "QVGA")]
    f_blob, f_track = _locks(fixed, 1.0)
    l_blob, l_track = _locks(legacy, 1.0)
    assert l_blob >= len(_labels()) - 3          # the same target choices...
    assert l_track < f_track                      # ...but the reported point lags a frame
