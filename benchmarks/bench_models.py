"""Per-cell cost of each colour model vs the seed's gaussian: op counts and host timing.

Counts (``balloon_cli.colour.mixture.op_counts``: + - * / and comparisons per cell, checked
by counting in tests/colour/test_mixture.py) for the fail / worst-case pass paths, the average
over the cells of the labelled real Nicla frames (if ../shared/data is there; else synthetic
cells), and the host time of ``update_confidence`` per frame (a proxy for the camera's
MicroPython loop). Target: every model's worst case <= 2x the gaussian's.
"""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path

import numpy as np

from balloon_cli import profile as P
from balloon_cli.colour import gaussian, samples
from balloon_cli.colour import mixture as cm
from balloon_cli.pipeline import params_from_profile
from balloon_cli.pipeline.measure import CellMeans, sensor_frame
from balloon_cli.pipeline.portable.confidence import new_confidence_grid, update_confidence
from balloon_cli.truth.boxes import load_boxes, load_frames

ROOT = Path(__file__).resolve().parents[1]
SHARED = ROOT.parent / "shared" / "data"
TARGET_RATIO = 2.0


def _cells(profile: P.Profile) -> list:
    w, h = profile.camera.resolution_wh
    rows, cols = profile.detector.grid_rows, profile.detector.grid_cols
    if (SHARED / "nicla_frames").exists():
        table = load_boxes(ROOT / "tests" / "data" / "nicla_boxes.csv")
        frames = load_frames(SHARED / "nicla_frames", table)
        means = CellMeans(rows, cols)
        return [means(sensor_frame(f.frame, (w, h), (rows, cols))[0]) for f in frames]
    rng = np.random.default_rng(0)
    return [rng.integers(-40, 40, size=(rows, cols, 2)).tolist() for _ in range(20)]


def main() -> bool:
    if (SHARED / "samples" / "green_center.txt").exists():
        ab = samples.read_samples(SHARED / "samples" / "green_center.txt").ab
    else:
        ab = np.random.default_rng(1).multivariate_normal([-23, 15], [[34, -32], [-32, 55]],
                                                          5000).round()
    fit = gaussian.fit_gaussian(ab, 0.2)
    gauss = P.Colour(mean=tuple(fit.mean), covariance=tuple(map(tuple, fit.covariance)))
    base = P.Profile.new("bench").with_colour(gauss)
    grids = _cells(base)
    flat = np.array([ab for g in grids for row in g for ab in row], dtype=np.float64)
    white = cm.fit_background(flat[(np.abs(flat[:, 0]) < 6) & (np.abs(flat[:, 1]) < 10)])
    models = {"gaussian": gauss}
    for k in (1, 2, 3):
        mix = cm.mixture_colour(ab, cm.fit_mixture(ab, k), epsilon=0.2)
        models[f"mixture K={k}" if k > 1 else "gaussian refit by EM"] = mix
        if k < 3:
            label = f"mixture K={k} + background 1" if k > 1 else "gaussian + background 1"
            models[label] = dataclasses.replace(mix, background=white)
    ok = True
    print(f"   {'model':28s} {'fail':>5s} {'pass':>5s} {'worst/gauss':>11s} {'pass %':>7s} "
          f"{'avg ops':>8s} {'avg/gauss':>9s} {'host ms/frame':>13s}")
    ref_avg = ref_ms = None
    for name, col in models.items():
        params = params_from_profile(base.with_colour(col))
        counts = cm.op_counts(params)
        share = float(cm.cell_pass(flat, params).mean())
        avg = counts.average(share)
        conf = new_confidence_grid(params)
        t = time.perf_counter()
        for _ in range(3):
            for g in grids:
                update_confidence(conf, g, params)
        ms = (time.perf_counter() - t) / (3 * len(grids)) * 1000
        if ref_avg is None:
            ref_avg, ref_ms = avg, ms
        ok &= counts.worst_ratio <= TARGET_RATIO
        print(f"   {name:28s} {counts.fail:5d} {counts.pass_max:5d} "
              f"{counts.worst_ratio:11.2f} {share * 100:6.1f}% {avg:8.1f} {avg / ref_avg:9.2f} "
              f"{ms:8.3f} ({ms / ref_ms:.2f}x)")
    print(f"   target: worst case <= {TARGET_RATIO}x the gaussian's per-cell operations: "
          f"{'met' if ok else 'MISSED'}")
    return ok


if __name__ == "__main__":
    main()
