"""Samples from a rectangle: the sampling-grid cells inside a pixel rectangle, as the camera
measured them, appended to a sample CSV (`balloon sample --cells X,Y,W,H`, and a drag on the
`balloon view` page; both go through :func:`write_cells`).

A cell is inside the rectangle when at least :data:`balloon_cli.colour.frames.DEFAULT_INSIDE`
(3/4) of its area is, the rule ``balloon fit --frames --boxes`` uses for labelled boxes. Rows
are the CSV of `balloon sample` (``a,b,frame,row,col,side,t``, side ``cells``), written by its
:class:`~balloon_cli.firmware.sample.CsvRecorder`: to ``FILE.part``, whole frames only, and
renamed into place on commit, so nothing received is lost and a half-written file never
replaces a good one.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

from balloon_cli.colour.frames import DEFAULT_INSIDE
from balloon_cli.device.session import StopStream
from balloon_cli.errors import Interrupted, OutputError, SampleError
from balloon_cli.firmware.sample import CsvRecorder
from balloon_cli.firmware.view import GridFrame, ViewFrame, ViewHeader, stream_view
from balloon_cli.profile import Profile

#: The ``side`` column of rows sampled from a rectangle.
CELLS_SIDE = "cells"


@dataclass(frozen=True)
class Rect:
    """A rectangle in frame pixels (the profile's resolution): top-left corner and size."""

    x: float
    y: float
    w: float
    h: float

    def __post_init__(self) -> None:
        if not (self.w > 0 and self.h > 0):
            raise SampleError(f"the rectangle {self.text()} is empty",
                              hint="give X,Y,W,H with W and H > 0 (frame pixels)")

    def text(self) -> str:
        return ",".join(f"{v:g}" for v in (self.x, self.y, self.w, self.h))

    @classmethod
    def parse(cls, text: str) -> Rect:
        """``"X,Y,W,H"`` (numbers, frame pixels) -> Rect.

        Raises:
            SampleError: not four numbers, or an empty rectangle.
        """
        parts = text.replace(" ", "").split(",")
        try:
            x, y, w, h = (float(p) for p in parts)
        except ValueError:
            raise SampleError(f"--cells {text!r} is not X,Y,W,H",
                              hint="give four numbers in frame pixels, e.g. --cells 96,60,48,40"
                              ) from None
        return cls(x, y, w, h)


def cells_in_rect(rect: Rect, header: ViewHeader, *, inside: float = DEFAULT_INSIDE
                  ) -> tuple[tuple[int, int], ...]:
    """The (row, col) grid cells with at least `inside` of their area in `rect`, row-major.

    Example:
        >>> h = ViewHeader(240, 160, (8, 7), 21, 28)
        >>> cells_in_rect(Rect(16, 14, 16, 7), h)
        ((2, 2), (2, 3))
    """
    cw, ch = header.cell_wh
    out = []
    for r in range(header.rows):
        oy = min(rect.y + rect.h, (r + 1) * ch) - max(rect.y, r * ch)
        if oy <= 0:
            continue
        for c in range(header.cols):
            ox = min(rect.x + rect.w, (c + 1) * cw) - max(rect.x, c * cw)
            if ox > 0 and ox * oy >= inside * cw * ch:
                out.append((r, c))
    return tuple(out)


class CellsRecorder(CsvRecorder):
    """:class:`~balloon_cli.firmware.sample.CsvRecorder` for any set of cells of a frame
    (its 3 x 3 block rows are one case of these)."""

    def write_cells(self, grid: GridFrame, cells: Sequence[tuple[int, int]],
                    side: str = CELLS_SIDE) -> int:
        """Append one row per cell of `grid` (whole, flushed); returns the rows written.

        Raises:
            OutputError: the write failed (a full disk); the file holds whole frames only.
        """
        return self.write_rows([(grid.ab[r][c][0], grid.ab[r][c][1], r, c) for r, c in cells],
                               grid.frame, grid.t_ms, side)


def write_cells(recorder: CellsRecorder, frame: ViewFrame, rect: Rect
                ) -> tuple[tuple[int, int], ...]:
    """Append the cells of `frame` inside `rect` to `recorder`: the one step of
    `balloon sample --cells` and of a drag on the `balloon view` page.

    Returns:
        the (row, col) cells written, one row each.

    Raises:
        SampleError: no whole cell is inside `rect` (it is smaller than a cell, or outside
            the frame).
    """
    cells = cells_in_rect(rect, frame.header)
    if not cells:
        cw, ch = frame.header.cell_wh
        raise SampleError(f"the rectangle {rect.text()} holds no grid cell ({cw}x{ch} pixels, "
                          f"at least {DEFAULT_INSIDE:.0%} inside)",
                          hint=f"make it larger, inside the {frame.header.width}x"
                               f"{frame.header.height} frame")
    recorder.write_cells(frame.grid, cells)
    return cells


@dataclass(frozen=True)
class CellsRun:
    """What `balloon sample --cells` produced: the CSV (None if no frame arrived), frames,
    rows written, lines dropped as garbled, how it stopped and the error that ended it."""

    path: Path | None
    frames: int
    rows: int
    garbled: int
    stopped: str
    error: Exception | None = None


def run_cell_sampling(transport, profile: Profile, rect: Rect, recorder: CellsRecorder, *,
                      frames: int = 0, duration_s: float = 0,
                      progress: Callable[[int, int], None] | None = None) -> CellsRun:
    """Stream the camera's cell means and append the cells inside `rect` of every frame.

    The CSV is committed whenever at least one row was written (done, Ctrl-C, unplugged,
    a full disk).

    Args:
        progress: called with (frames, rows) after every frame.

    Raises:
        SampleError: `rect` holds no cell (nothing is written).
        Interrupted: on Ctrl-C, after the CSV is committed (its ``result`` is the CellsRun).
    """
    failures: list[OutputError] = []
    count = {"frames": 0}

    def on_frame(frame: ViewFrame) -> None:
        try:
            write_cells(recorder, frame, rect)
        except OutputError as exc:
            failures.append(exc)
            raise StopStream() from None
        count["frames"] += 1
        if progress is not None:
            progress(count["frames"], recorder.rows)

    try:
        end = stream_view(transport, profile, on_frame, jpeg=False, frames=frames,
                          duration_s=duration_s)
    except SampleError:
        recorder.discard()
        raise
    path = recorder.finish()
    run = CellsRun(path=path, frames=count["frames"], rows=recorder.rows, garbled=end.garbled,
                   stopped=end.stopped, error=failures[0] if failures else end.error)
    if end.stopped == "interrupted":
        raise Interrupted(run)
    return run


def open_recorder(path: str | os.PathLike[str], *, append: bool = False,
                  overwrite: bool = False) -> CellsRecorder:
    """A :class:`CellsRecorder` for `path` (see :class:`CsvRecorder` for the flags)."""
    return CellsRecorder(path, append=append, overwrite=overwrite)
