"""Grid-cell samples from labelled still frames: the colour fit's positives and background.

The detector's grid is laid over each labelled frame (:mod:`balloon_cli.truth.boxes`) at the
profile's resolution; a cell whose area is at least ``inside`` (default 3/4) within one box of
the target label is a positive, a cell touching no such box is background (other balloons,
walls, curtains, floor), and the cells in between are left out. The (a, b) means are exactly
what the detector measures, so a model fitted from them sees what the camera will see.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from balloon_cli import profile as profiles
from balloon_cli.truth.boxes import DEFAULT_LABEL, LabelledFrame

# The detector's measuring code (OpenCV, imlib) is imported where it is used, so that
# importing this module stays cheap.

DEFAULT_INSIDE = 0.75


@dataclass(frozen=True, eq=False)
class CellSamples:
    """A/B means of grid cells: positives (inside target boxes) and background."""

    positive: NDArray[np.float64]
    background: NDArray[np.float64]
    frames: int


def cell_samples(frames: Sequence[LabelledFrame], profile: profiles.Profile, *,
                 label: str = DEFAULT_LABEL, inside: float = DEFAULT_INSIDE,
                 board: str = "nicla") -> CellSamples:
    """Grid-cell (a, b) means of `frames` at the profile's resolution and grid, split into
    positives (at least `inside` of the cell within one `label` box) and background (cells
    touching no `label` box). The means are exactly what the detector measures."""
    width, height = profile.camera.resolution_wh
    det = profile.detector
    rows, cols = det.grid_rows, det.grid_cols
    cw, ch = width // cols, height // rows
    from balloon_cli.pipeline.measure import CellMeans, sensor_frame

    means = CellMeans(rows, cols, board)
    pos: list[list[int]] = []
    bg: list[list[int]] = []
    for fr in frames:
        sensor, _ = sensor_frame(fr.frame, (width, height), (rows, cols))
        grid = means(sensor)
        sx, sy = fr.size_wh[0] / width, fr.size_wh[1] / height
        targets = [b for b in fr.boxes if b.label == label]
        for r in range(rows):
            for c in range(cols):
                x, y, w, h = c * cw * sx, r * ch * sy, cw * sx, ch * sy
                cover = max((b.overlap(x, y, w, h) for b in targets), default=0.0) / (w * h)
                if cover >= inside:
                    pos.append(grid[r][c])
                elif cover == 0.0 and not any(b.overlap(x, y, w, h) > 0 for b in targets):
                    bg.append(grid[r][c])
    return CellSamples(np.asarray(pos, dtype=np.float64).reshape(-1, 2),
                       np.asarray(bg, dtype=np.float64).reshape(-1, 2), len(frames))
