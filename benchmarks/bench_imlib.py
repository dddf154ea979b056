"""Time the imlib hot path on a synthetic 320x240 frame (plain script, not a test).

Run: ``.venv/bin/python benchmarks/bench_imlib.py``
"""

from __future__ import annotations

import time
from typing import Callable

import numpy as np

from balloon_cli.imlib import close, find_blobs, grid_means, lab_table, open_, rgb565_to_lab, rgb888_to_rgb565


def _frame(h: int = 240, w: int = 320, seed: int = 0) -> np.ndarray:
    """A sky gradient with two red balloons and sensor noise, truncated to RGB565."""
    rng = np.random.default_rng(seed)
    yy, xx = np.mgrid[0:h, 0:w]
    rgb = np.stack([90 + 40 * yy / h, 140 + 50 * yy / h, 230 - 30 * xx / w], axis=-1)
    for cx, cy, r in ((80, 70, 25), (230, 150, 35)):
        disc = (xx - cx) ** 2 + ((yy - cy) * 1.2) ** 2 < r * r
        rgb[disc] = (200, 30, 40)
    rgb += rng.normal(0, 4, rgb.shape)
    return rgb888_to_rgb565(np.clip(rgb, 0, 255).astype(np.uint8))


def _time(fn: Callable[[], object], repeat: int) -> float:
    fn()
    t0 = time.perf_counter()
    for _ in range(repeat):
        fn()
    return (time.perf_counter() - t0) / repeat * 1e3


def main() -> None:
    """Print milliseconds per call for each stage."""
    t0 = time.perf_counter()
    lab_table("nicla")
    build_ms = (time.perf_counter() - t0) * 1e3
    frame = _frame()
    lab = rgb565_to_lab(frame)
    means = grid_means(lab, 12, 18)
    cells = (means[..., 1] > 30).astype(np.uint8) * 255  # "balloon" cells
    mask = np.zeros((240, 320), np.uint8)
    for r, c in zip(*np.nonzero(cells)):
        mask[r * 20 : (r + 1) * 20, c * 17 : (c + 1) * 17] = 255
    morphed = open_(close(mask, 2), 2)
    results = {
        "lab_table('nicla') build (first call)": build_ms,
        "rgb565_to_lab 320x240": _time(lambda: rgb565_to_lab(frame), 200),
        "grid_means 12x18, A/B only": _time(lambda: grid_means(lab, 12, 18, channels=(1, 2)), 200),
        "grid_means 12x18, L/A/B": _time(lambda: grid_means(lab, 12, 18), 200),
        "close(2) + open(2)": _time(lambda: open_(close(mask, 2), 2), 200),
        f"find_blobs ({len(find_blobs(morphed, 50, 50, merge=True))} blobs, merge)": _time(
            lambda: find_blobs(morphed, 50, 50, merge=True), 100
        ),
    }
    width = max(len(k) for k in results)
    for name, ms in results.items():
        print(f"{name:<{width}}  {ms:8.3f} ms")


if __name__ == "__main__":
    main()
