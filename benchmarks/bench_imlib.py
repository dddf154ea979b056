"""Time the imlib hot path of the detector (plain script, not a test).

Run: ``.venv/bin/python benchmarks/bench_imlib.py [--repeat N]``

Prints the median (and min) milliseconds per call over N repeats (default 100) of:

* the per-frame A/B grid means, QVGA (320x240, 12x18 grid of 17x20 cells) and HQVGA
  (240x160, 13x13 cells): the fused ``ab_grid_means_bgr`` versus the unfused chain
  ``bgr888_to_rgb565 -> rgb565_to_lab -> grid_means`` it replaces;
* ``close(2)`` + ``open(2)`` of a 0/255 detector mask;
* ``find_blobs(50, 50, merge=True)`` on a realistic detector mask (a blob-like cluster
  of grid cells plus two single-cell distractors, after close/open): default (every
  field exact), with the pipeline's ``fields=``, and the original implementation kept
  as the test reference (``tests/imlib/_reference_blobs.py``) when it is present;
* the whole per-frame chain (BGR frame -> cell means -> mask -> morphology -> blobs).
"""

from __future__ import annotations

import argparse
import dataclasses
import importlib.util
import sys
import time
from pathlib import Path
from typing import Any, Callable

import cv2
import numpy as np

from balloon_cli.imlib import (
    ab_grid_means_bgr,
    bgr888_to_rgb565,
    close,
    fill_rect,
    find_blobs,
    grid_means,
    lab_table,
    open_,
    rgb565_to_lab,
)

ROWS, COLS = 12, 18
PIPELINE_FIELDS = ("x", "y", "w", "h", "pixels", "cx", "cy", "area", "solidity", "elongation")
REFERENCE = Path(__file__).resolve().parents[1] / "tests" / "imlib" / "_reference_blobs.py"


def _frame(h: int, w: int, seed: int = 0) -> np.ndarray:
    """A BGR sky gradient with two red balloons and sensor noise."""
    rng = np.random.default_rng(seed)
    yy, xx = np.mgrid[0:h, 0:w]
    bgr = np.stack([230 - 30 * xx / w, 140 + 50 * yy / h, 90 + 40 * yy / h], axis=-1)
    for cx, cy, r in ((0.25, 0.3, 0.08), (0.72, 0.62, 0.11)):
        disc = (xx - cx * w) ** 2 + ((yy - cy * h) * 1.2) ** 2 < (r * w) ** 2
        bgr[disc] = (40, 30, 200)
    bgr += rng.normal(0, 4, bgr.shape)
    return np.clip(bgr, 0, 255).astype(np.uint8)


def _detector_mask(h: int, w: int) -> np.ndarray:
    """Cells of a blob-like cluster plus two single-cell distractors, then close(2), open(2)."""
    ch, cw = h // ROWS, w // COLS
    cluster = [(4, 6), (4, 7), (5, 5), (5, 6), (5, 7), (5, 8), (6, 5), (6, 6), (6, 7), (6, 8), (7, 6), (7, 7), (7, 8)]
    distractors = [(1, 14), (10, 2)]
    mask = np.zeros((h, w), np.uint8)
    for r, c in cluster + distractors:
        fill_rect(mask, c * cw, r * ch, cw, ch, 255)
    return open_(close(mask, 2), 2)


def _chain(frame: np.ndarray, fields: Any = None) -> list[Any]:
    """The detector's per-frame measurement: means -> mask -> close/open -> blobs."""
    h, w = frame.shape[:2]
    ch, cw = h // ROWS, w // COLS
    means = ab_grid_means_bgr(frame, ROWS, COLS)
    mask = np.zeros((h, w), np.uint8)
    for r, c in zip(*np.nonzero(means[..., 0] > 30)):  # "balloon" cells: high A
        fill_rect(mask, int(c) * cw, int(r) * ch, cw, ch, 255)
    mask = open_(close(mask, 2), 2)
    return find_blobs(mask, 50, 50, merge=True, fields=fields)


def _time(fn: Callable[[], object], repeat: int) -> tuple[float, float]:
    """(median, min) milliseconds per call."""
    fn()
    samples = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        samples.append(time.perf_counter() - t0)
    return float(np.median(samples)) * 1e3, float(np.min(samples)) * 1e3


def _reference_find_blobs() -> Callable[..., Any] | None:
    if not REFERENCE.is_file():
        return None
    spec = importlib.util.spec_from_file_location("bench_reference_blobs", REFERENCE)
    if spec is None or spec.loader is None:
        return None
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module.find_blobs


def main(argv: list[str] | None = None) -> str:
    """Print milliseconds per call for each stage (no target: returns "report")."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=100, help="timed calls per entry (>= 50 recommended)")
    args, _ = parser.parse_known_args(argv)  # tolerate `python -m benchmarks imlib`
    rep = args.repeat
    lab_table("nicla")
    ab_grid_means_bgr(np.zeros((ROWS, COLS, 3), np.uint8), ROWS, COLS)  # build the cached tables
    reference = _reference_find_blobs()
    rows: list[tuple[str, tuple[float, float]]] = []
    for name, (h, w) in (("QVGA 320x240", (240, 320)), ("HQVGA 240x160", (160, 240))):
        frame = _frame(h, w)
        unfused = grid_means(rgb565_to_lab(bgr888_to_rgb565(frame)), ROWS, COLS, channels=(1, 2))[..., 1:]
        assert np.array_equal(ab_grid_means_bgr(frame, ROWS, COLS), unfused)
        rows.append((f"[{name}] A/B grid means, unfused chain (before)",
                     _time(lambda: grid_means(rgb565_to_lab(bgr888_to_rgb565(frame)), ROWS, COLS, channels=(1, 2)), rep)))
        rows.append((f"[{name}] A/B grid means, ab_grid_means_bgr (after)", _time(lambda: ab_grid_means_bgr(frame, ROWS, COLS), rep)))
        cells = np.zeros((h, w), np.uint8)
        ch, cw = h // ROWS, w // COLS
        for r, c in [(4, 6), (4, 7), (5, 5), (5, 6), (5, 7), (6, 6), (1, 14), (10, 2)]:
            fill_rect(cells, c * cw, r * ch, cw, ch, 255)
        k5 = np.ones((5, 5), np.uint8)
        rows.append((f"[{name}] close(2)+open(2)", _time(lambda: open_(close(cells, 2), 2), rep)))
        rows.append((f"[{name}]   (cv2.morphologyEx floor)",
                     _time(lambda: cv2.morphologyEx(cv2.morphologyEx(cells, cv2.MORPH_CLOSE, k5), cv2.MORPH_OPEN, k5), rep)))
        mask = _detector_mask(h, w)
        blobs = find_blobs(mask, 50, 50, merge=True)
        label = f"[{name}] find_blobs ({len(blobs)} blobs)"
        if reference is not None:
            assert [dataclasses.asdict(b) for b in reference(mask, 50, 50, merge=True)] == [dataclasses.asdict(b) for b in blobs]
            rows.append((f"{label}, original (before)", _time(lambda: reference(mask, 50, 50, merge=True), max(10, rep // 5))))
        rows.append((f"{label}, all fields (after)", _time(lambda: find_blobs(mask, 50, 50, merge=True), rep)))
        rows.append((f"{label}, pipeline fields=", _time(lambda: find_blobs(mask, 50, 50, merge=True, fields=PIPELINE_FIELDS), rep)))
        n_chain = len(_chain(frame))
        rows.append((f"[{name}] whole chain ({n_chain} blobs), all fields", _time(lambda: _chain(frame), rep)))
        rows.append((f"[{name}] whole chain, pipeline fields=", _time(lambda: _chain(frame, PIPELINE_FIELDS), rep)))
    width = max(len(k) for k, _ in rows)
    print(f"{'stage':<{width}}  {'median':>9}  {'min':>9}   ({rep} repeats)")
    for name, (med, best) in rows:
        print(f"{name:<{width}}  {med:6.3f} ms  {best:6.3f} ms")
    return "report"  # benchmarks.REPORT (this file also runs as a plain script)


if __name__ == "__main__":
    main()
