"""What one frame of the host detector produced (small frozen dataclasses)."""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import TypeVar

import numpy as np
from numpy.typing import NDArray

_T = TypeVar("_T")


@dataclass(frozen=True)
class ChosenBlob:
    """The blob the detector chose as the target, in frame pixels.

    Attributes:
        x, y, w, h: bounding box (top-left corner, width, height).
        cx, cy: centroid as ``find_blobs`` rounds it.
        pixels: member pixel count.
        score: area x avg_conf, with the near-prediction boost if it applied.
    """

    x: int
    y: int
    w: int
    h: int
    cx: int
    cy: int
    pixels: int
    score: float


@dataclass(frozen=True, eq=False)
class FrameResult:
    """One frame through the detector.

    Attributes:
        index: frame number as given to :meth:`Detector.step` (or counted from 0).
        detected: True when a blob was chosen this frame.
        blob: the chosen blob, or None.
        tracking: the tracker holds a lock after this frame.
        track_x, track_y: reported track position in pixels (None when not tracking;
            ints under ``legacy``, as the camera draws them).
        radius: uncertainty radius sqrt(P00 + P11) in pixels (None when not tracking).
        filled: the (row, col) cells confident this frame (filled in the mask), in
            raster order.
        confidence_rows: the persistent confidence grid after this frame (lock boost
            included), one tuple of floats per row.
        n_blobs: how many blobs ``find_blobs`` returned.
        resized_from: the input frame's (width, height) if it was resized to the
            profile's resolution, else None.

    :attr:`cells` and :attr:`confidence` give the two grids as read-only arrays, built
    on first use (most frames of a long run never need them).
    """

    index: int
    detected: bool
    blob: ChosenBlob | None
    tracking: bool
    track_x: float | None
    track_y: float | None
    radius: float | None
    filled: tuple[tuple[int, int], ...]
    confidence_rows: tuple[tuple[float, ...], ...]
    n_blobs: int
    resized_from: tuple[int, int] | None = None

    @functools.cached_property
    def cells(self) -> NDArray[np.bool_]:
        """(grid_rows, grid_cols) bool array: True for the :attr:`filled` cells."""
        rows = self.confidence_rows
        out = np.zeros((len(rows), len(rows[0]) if rows else 0), dtype=bool)
        for r, c in self.filled:
            out[r, c] = True
        out.setflags(write=False)
        return out

    @functools.cached_property
    def confidence(self) -> NDArray[np.float64]:
        """(grid_rows, grid_cols) float64 array of :attr:`confidence_rows`."""
        out = np.array(self.confidence_rows, dtype=np.float64)
        out.setflags(write=False)
        return out

    @property
    def track_xy(self) -> tuple[float, float] | None:
        """(track_x, track_y), or None when not tracking."""
        if self.track_x is None or self.track_y is None:
            return None
        return (self.track_x, self.track_y)


def build(cls: type[_T], **fields: object) -> _T:
    """``cls(**fields)`` for a frozen dataclass of this module, without its generated
    ``__init__``, which sets each field through ``object.__setattr__`` (several times
    slower, once per frame of ``balloon eval``; README, Speed). Every field must be given.

    Raises:
        TypeError: for missing or unknown fields.
    """
    names = cls.__dataclass_fields__.keys()  # type: ignore[attr-defined]
    if fields.keys() != names:
        missing = sorted(set(names) - set(fields))
        unknown = sorted(set(fields) - set(names))
        raise TypeError(f"{cls.__name__}: missing {missing}, unknown {unknown}")
    obj = object.__new__(cls)
    obj.__dict__.update(fields)
    return obj
