"""Bit-exact host re-implementation of the OpenMV imlib operations the tracker uses.

* :mod:`.lab`: RGB888/RGB565 packing and RGB565 -> L, A, B (``"nicla"`` float path, ``"lut"`` table).
* :mod:`.stats`: ``get_statistics`` (one ROI), exact per-cell grid means, and the fused
  frame -> A/B grid means of the detector (``ab_grid_means_bgr`` / ``ab_grid_means_rgb565``).
* :mod:`.morph`: GRAYSCALE ``binary / erode / dilate / open / close`` and filled rectangles.
* :mod:`.blobs`: ``find_blobs`` on a GRAYSCALE mask, with every v4.x blob field.
"""

from .blobs import Blob, find_blobs
from .lab import BOARDS, bgr888_to_rgb565, lab_table, rgb565_to_lab, rgb888_to_rgb565
from .morph import binary, close, dilate, erode, fill_rect, open_
from .stats import Statistics, ab_cell_means_rgb565, ab_grid_means_bgr, ab_grid_means_rgb565, grid_channel_means, grid_means, statistics

__all__ = [
    "BOARDS",
    "Blob",
    "Statistics",
    "ab_grid_means_bgr",
    "ab_cell_means_rgb565",
    "ab_grid_means_rgb565",
    "bgr888_to_rgb565",
    "binary",
    "close",
    "dilate",
    "erode",
    "fill_rect",
    "find_blobs",
    "grid_channel_means",
    "grid_means",
    "lab_table",
    "open_",
    "rgb565_to_lab",
    "rgb888_to_rgb565",
    "statistics",
]
