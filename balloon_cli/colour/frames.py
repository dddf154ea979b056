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


#: :func:`l_mean_ceiling`'s rule: this percentile of the target boxes' mean L, plus the margin.
CEILING_PERCENTILE = 95
CEILING_MARGIN = 5


def box_l_means(frames: Sequence[LabelledFrame], profile: profiles.Profile, *,
                label: str = DEFAULT_LABEL, board: str = "nicla") -> NDArray[np.int64]:
    """The camera's ``get_statistics(roi=box).l_mean()`` of every `label` box of `frames`,
    each box mapped onto the frame at the profile's resolution (outward to whole pixels)."""
    import math

    from balloon_cli.pipeline.measure import box_l_stats, sensor_frame

    width, height = profile.camera.resolution_wh
    rows, cols = profile.detector.grid_rows, profile.detector.grid_cols
    out: list[int] = []
    for fr in frames:
        targets = [b for b in fr.boxes if b.label == label]
        if not targets:
            continue
        sensor, _ = sensor_frame(fr.frame, (width, height), (rows, cols))
        sx, sy = fr.size_wh[0] / width, fr.size_wh[1] / height
        for b in targets:
            x0, y0 = max(0, math.floor(b.x / sx)), max(0, math.floor(b.y / sy))
            x1 = min(width, math.ceil((b.x + b.w) / sx))
            y1 = min(height, math.ceil((b.y + b.h) / sy))
            if x1 > x0 and y1 > y0:
                out.append(box_l_stats(sensor, (x0, y0, x1 - x0, y1 - y0), board)[1])
    return np.asarray(out, dtype=np.int64)


def l_mean_ceiling(frames: Sequence[LabelledFrame], profile: profiles.Profile, *,
                   label: str = DEFAULT_LABEL, board: str = "nicla") -> int:
    """A colour target's ``l_mean_max`` fitted to a venue: :func:`ceiling_of` the mean L of
    the labelled `label` boxes (:func:`box_l_means`). Foil is darker than the bright
    patches this rejects, and how dark depends on the venue's light, so the ceiling comes
    from the venue's frames.

    Raises:
        FitError: no `label` box in `frames`.
    """
    means = box_l_means(frames, profile, label=label, board=board)
    if means.size == 0:
        from balloon_cli.errors import FitError

        raise FitError(f"no {label!r} boxes in the {len(frames)} frames: cannot set the "
                       f"L ceiling", hint="check --label and the boxes file")
    return ceiling_of(means)


def ceiling_of(means: NDArray[np.integer]) -> int:
    """The :data:`CEILING_PERCENTILE` th percentile of boxes' mean L, plus
    :data:`CEILING_MARGIN`, rounded up (at most 100)."""
    value = float(np.percentile(means, CEILING_PERCENTILE)) + CEILING_MARGIN
    return int(min(100, np.ceil(value)))
