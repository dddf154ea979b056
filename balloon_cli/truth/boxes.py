"""Boxes files: labelled still frames, their boxes, and the split into fitting and held-out frames.

A *boxes file* is a CSV with a header ``file,label,x,y,w,h`` (``tests/data/nicla_boxes.csv``):
one row per object, boxes in pixels of the source frames (top-left corner and size); a frame
with no object has one row with label ``none``. ``frame`` (0-based index) may stand in for
``file`` (videos).

:func:`load_frames` decodes the labelled frames of an image folder, pattern or video.

**Scenes** (:func:`scenes`). Frames seconds apart at one spot of one venue look alike, so a
split that holds out every n-th frame (:func:`split_names`, ``--split interleaved``) tests
how well a profile interpolates between its own tuning frames, not how it does on a scene it
has not seen. Held-out scoring by scene (``--split scene``, leave one scene out) needs to
know which frames belong together. The rule, in this order:

1. an optional ``scene`` column names each frame's scene (every row of a frame must agree);
2. otherwise frames are taken in natural order and a new scene starts where the frame
   number (the last run of digits in the key) jumps by more than ``gap``
   (:data:`DEFAULT_SCENE_GAP`); a scene is named after its first and last frame numbers,
   e.g. ``0001-0035``. For ``../shared/data/nicla_frames`` this gives the three recorded
   scenes 0001-0035, 0071-0088 and 0121-0165 (the 0150 -> 0157 jump stays inside one).

What uses the labelled frames lives with its workflow and builds on this module: cell
samples for the colour fit in :mod:`balloon_cli.colour.frames`, still-frame scoring in
:mod:`balloon_cli.scoring.stills`.
"""

from __future__ import annotations

import csv
import hashlib
import math
import os
import re
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from balloon_cli.errors import TruthError

# The video readers (OpenCV, imlib) are imported where they are used, so
# that importing this module — and with it every `balloon` command — stays cheap.

#: The target label: what cell samples take as positives and still scoring as targets.
DEFAULT_LABEL = "green"
DEFAULT_HOLDOUT_EVERY = 3
#: A jump in the frame number larger than this starts a new scene (see :func:`scenes`).
DEFAULT_SCENE_GAP = 10


@dataclass(frozen=True)
class Box:
    """One labelled object: ``label`` and (x, y, w, h) in source pixels."""

    label: str
    x: float
    y: float
    w: float
    h: float

    def contains(self, px: float, py: float) -> bool:
        return self.x <= px <= self.x + self.w and self.y <= py <= self.y + self.h

    def overlap(self, x: float, y: float, w: float, h: float) -> float:
        """Area of the intersection with rectangle (x, y, w, h)."""
        iw = min(self.x + self.w, x + w) - max(self.x, x)
        ih = min(self.y + self.h, y + h) - max(self.y, y)
        return max(iw, 0.0) * max(ih, 0.0)


@dataclass(frozen=True)
class BoxTable:
    """A boxes file: frame key (file name, or the 0-based index as text) -> its boxes."""

    path: str
    sha256: str
    frames: dict[str, tuple[Box, ...]]
    #: frame key -> the ``scene`` column's value, when the file has that column.
    scene_column: dict[str, str] | None = None

    def names(self) -> list[str]:
        """The labelled frames' keys in natural order."""
        return sorted(self.frames, key=_natural_key)


def _natural_key(text: str) -> list[Any]:
    return [int(t) if t.isdigit() else t for t in re.split(r"(\d+)", text)]


def is_boxes_file(path: str | os.PathLike[str]) -> bool:
    """True when `path` is a CSV whose header has ``label`` and ``file`` (or ``frame``)."""
    try:
        with open(path, newline="", encoding="utf-8") as f:
            header = next(csv.reader(f), [])
    except (OSError, UnicodeDecodeError):
        return False
    cols = {h.strip().lower() for h in header}
    return "label" in cols and bool(cols & {"file", "frame"}) and {"x", "y", "w", "h"} <= cols


def load_boxes(path: str | os.PathLike[str]) -> BoxTable:
    """Read a boxes file.

    Raises:
        TruthError: naming the file, line and problem.
    """
    name = os.fspath(path)
    try:
        raw = Path(path).read_bytes()
    except OSError as exc:
        raise TruthError(f"cannot read boxes file {name}: {exc.strerror or exc}") from None
    text = raw.decode("utf-8", errors="replace")
    reader = csv.DictReader(text.splitlines())
    try:
        return _read_boxes(name, raw, reader)
    except csv.Error as exc:   # e.g. a field longer than the csv module's limit
        raise TruthError(f"{name}: line {reader.line_num}: not a readable CSV line ({exc})") \
            from None


def _read_boxes(name: str, raw: bytes, reader: csv.DictReader) -> BoxTable:
    cols = {c.strip().lower(): c for c in (reader.fieldnames or [])}
    key_col = cols.get("file") or cols.get("frame")
    missing = [c for c in ("label", "x", "y", "w", "h") if c not in cols]
    if key_col is None or missing:
        raise TruthError(f"{name}: a boxes file needs the columns file (or frame), label, x, y, "
                         f"w, h; missing {', '.join(missing or ['file'])}")
    frames: dict[str, list[Box]] = {}
    scene_col = cols.get("scene")
    scene_of: dict[str, str] = {}
    for line, row in enumerate(reader, start=2):
        key = (row.get(key_col) or "").strip()
        if not key:
            raise TruthError(f"{name}: line {line}: empty {key_col}")
        if scene_col is not None:
            scene = (row.get(scene_col) or "").strip()
            if not scene:
                raise TruthError(f"{name}: line {line}: empty scene")
            if scene_of.setdefault(key, scene) != scene:
                raise TruthError(f"{name}: line {line}: frame {key} is in scene "
                                 f"{scene_of[key]!r} on an earlier line, here {scene!r}")
        vals = []
        for c in ("x", "y", "w", "h"):
            try:
                v = float(row[cols[c]])
            except (TypeError, ValueError):
                raise TruthError(f"{name}: line {line}: {c} = {row.get(cols[c])!r} is invalid: "
                                 f"must be a number") from None
            if not math.isfinite(v) or (c in "wh" and v < 0):
                raise TruthError(f"{name}: line {line}: {c} = {v} is invalid: must be a "
                                 f"finite number{' >= 0' if c in 'wh' else ''}")
            vals.append(v)
        label = (row[cols["label"]] or "").strip()
        boxes = frames.setdefault(key, [])
        if label != "none":
            boxes.append(Box(label, *vals))
    if not frames:
        raise TruthError(f"{name}: no boxes")
    return BoxTable(name, hashlib.sha256(raw).hexdigest(),
                    {k: tuple(v) for k, v in frames.items()},
                    scene_of if scene_col is not None else None)


def _frame_number(key: str) -> int | None:
    digits = re.findall(r"\d+", key)
    return int(digits[-1]) if digits else None


def scenes(table: BoxTable, gap: int = DEFAULT_SCENE_GAP) -> dict[str, list[str]]:
    """The labelled frames grouped by scene (see the module docstring for the rule).

    Returns:
        scene name -> its frame keys in natural order; scenes in the order of their first
        frame.

    Raises:
        TruthError: without a ``scene`` column, for a frame key with no number in it.
    """
    out: dict[str, list[str]] = {}
    if table.scene_column is not None:
        for key in table.names():
            out.setdefault(table.scene_column[key], []).append(key)
        return out
    if gap < 1:
        raise TruthError(f"--scene-gap = {gap} is invalid: must be >= 1")
    runs: list[list[tuple[str, int]]] = []
    for key in table.names():
        number = _frame_number(key)
        if number is None:
            raise TruthError(f"{table.path}: frame {key!r} has no number to group scenes by",
                             hint="add a scene column to the boxes file")
        if not runs or number - runs[-1][-1][1] > gap:
            runs.append([])
        runs[-1].append((key, number))
    for run in runs:
        first, last = run[0][0], run[-1][0]
        width = max(len(re.findall(r"\d+", first)[-1]), len(re.findall(r"\d+", last)[-1]))
        label = f"{run[0][1]:0{width}d}-{run[-1][1]:0{width}d}"
        out[label] = [k for k, _ in run]
    return out


def split_names(names: Sequence[str], holdout_every: int = DEFAULT_HOLDOUT_EVERY
                ) -> tuple[list[str], list[str]]:
    """(fitting/tuning frames, held-out frames): every `holdout_every`-th name is held out.

    ``holdout_every = 0`` holds nothing out.
    """
    ordered = sorted(names, key=_natural_key)
    if holdout_every <= 0:
        return ordered, []
    held = [n for i, n in enumerate(ordered) if i % holdout_every == holdout_every - 1]
    return [n for n in ordered if n not in set(held)], held


@dataclass(frozen=True, eq=False)
class LabelledFrame:
    """One labelled still: its key, source size, boxes and the decoded BGR frame."""

    name: str
    size_wh: tuple[int, int]
    boxes: tuple[Box, ...]
    frame: NDArray[np.uint8] = field(repr=False)


def load_frames(source: str | os.PathLike[str], table: BoxTable,
                names: Iterable[str] | None = None) -> list[LabelledFrame]:
    """Decode the labelled frames of `source` (an image folder, pattern or video).

    Args:
        names: keys to keep (default: all labelled frames).

    Raises:
        TruthError: a labelled frame is not in the source.
    """
    want = set(table.frames if names is None else names)
    from balloon_cli.video import open_source

    src = open_source(source)
    out: dict[str, LabelledFrame] = {}
    for index, name, frame in src:
        key = name if name in want else (str(index) if str(index) in want else None)
        if key is None:
            continue
        h, w = frame.shape[:2]
        out[key] = LabelledFrame(key, (int(w), int(h)), table.frames[key], frame)
    lost = sorted(want - set(out), key=_natural_key)
    if lost:
        raise TruthError(f"{table.path}: frame {lost[0]} is not in {source}"
                         + (f" (and {len(lost) - 1} more)" if len(lost) > 1 else ""))
    return [out[k] for k in sorted(out, key=_natural_key)]
