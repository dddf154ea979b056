"""Labelled frames: boxes files, grid-cell samples from them, and still-frame scoring.

A *boxes file* is a CSV with a header ``file,label,x,y,w,h`` (``tests/data/nicla_boxes.csv``):
one row per object, boxes in pixels of the source frames (top-left corner and size); a frame
with no object has one row with label ``none``. ``frame`` (0-based index) may stand in for
``file`` (videos).

Cell samples (:func:`cell_samples`): the detector's grid is laid over each labelled frame at
the profile's resolution; a cell whose area is at least ``inside`` (default 3/4) within one
box of the target label is a positive, a cell touching no such box is background (other
balloons, walls, curtains, floor), and the cells in between are left out.

Still-frame scoring (:func:`score_stills`): real Nicla frames are stills about 2 s apart,
so each frame is scored on its own. **The rule:** the detector is reset, fed the same frame
``repeats`` times (default 3, so the confidence grid builds up as over a still scene), and
the blob it chooses on the last step is taken. The frame is a *hit* when that blob's centre
lies inside a box of the target label, a *false lock* when a blob is chosen and its centre
lies inside none, and a *miss* when no blob is chosen. A frame labelled ``none`` can only be
a false lock or a correct rejection. ``success AUC`` is the mean over the frames of the IoU
of the chosen blob's box with the best-overlapping target box (0 for a miss or false lock),
which equals the area under the success curve over IoU thresholds in [0, 1].

Frames are split into fitting/tuning frames and held-out frames by :func:`split_names`:
in natural order of the labelled frames, every ``holdout_every``-th one (the 3rd, 6th, ...)
is held out, so each scene contributes to both sides.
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
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from balloon_cli import profile as profiles
from balloon_cli.errors import TruthError

if TYPE_CHECKING:
    from balloon_cli.pipeline import Detector

# The detector and the video readers (OpenCV, imlib) are imported where they are used, so
# that importing this module — and with it every `balloon` command — stays cheap.

DEFAULT_LABEL = "green"
DEFAULT_REPEATS = 3
DEFAULT_HOLDOUT_EVERY = 3
DEFAULT_INSIDE = 0.75
#: Outcomes of one still frame.
HIT, FALSE_LOCK, MISS, REJECT = "hit", "false_lock", "miss", "reject"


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
    cols = {c.strip().lower(): c for c in (reader.fieldnames or [])}
    key_col = cols.get("file") or cols.get("frame")
    missing = [c for c in ("label", "x", "y", "w", "h") if c not in cols]
    if key_col is None or missing:
        raise TruthError(f"{name}: a boxes file needs the columns file (or frame), label, x, y, "
                         f"w, h; missing {', '.join(missing or ['file'])}")
    frames: dict[str, list[Box]] = {}
    for line, row in enumerate(reader, start=2):
        key = (row.get(key_col) or "").strip()
        if not key:
            raise TruthError(f"{name}: line {line}: empty {key_col}")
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
                    {k: tuple(v) for k, v in frames.items()})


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


# ------------------------------------------------------------------------- still scoring

@dataclass(frozen=True)
class StillOutcome:
    """One frame's result: outcome, the chosen blob centre (source px) and IoU."""

    name: str
    outcome: str
    centre_xy: tuple[float, float] | None
    iou: float


@dataclass(frozen=True)
class StillScore:
    """Still-frame scores of one profile on some frames."""

    frames: int
    hits: int
    false_locks: int
    misses: int
    auc: float
    outcomes: tuple[StillOutcome, ...] = ()

    def objective(self, name: str = "hits-2fl") -> float:
        """``hits-2fl`` (hits − 2 × false locks, the default) or ``auc``."""
        if name == "auc":
            return self.auc
        return float(self.hits - 2 * self.false_locks)

    def to_dict(self) -> dict[str, Any]:
        return {"frames": self.frames, "hits": self.hits, "false_locks": self.false_locks,
                "misses": self.misses, "auc": self.auc}


def _iou(b: Box, x: float, y: float, w: float, h: float) -> float:
    inter = b.overlap(x, y, w, h)
    union = b.w * b.h + w * h - inter
    return inter / union if union > 0 else 0.0


def score_still(detector: Detector, fr: LabelledFrame, *, label: str = DEFAULT_LABEL,
                repeats: int = DEFAULT_REPEATS) -> StillOutcome:
    """Score one still with the module's rule (the detector is reset first)."""
    detector.reset()
    result = None
    for i in range(max(1, repeats)):
        result = detector.step(fr.frame, i)
    assert result is not None
    targets = [b for b in fr.boxes if b.label == label]
    if result.blob is None:
        return StillOutcome(fr.name, MISS if targets else REJECT, None, 0.0)
    width, height = detector.resolution_wh
    sx, sy = fr.size_wh[0] / width, fr.size_wh[1] / height
    b = result.blob
    cx, cy = (b.cx + 0.5) * sx - 0.5, (b.cy + 0.5) * sy - 0.5
    bx, by, bw, bh = b.x * sx, b.y * sy, b.w * sx, b.h * sy
    inside = [t for t in targets if t.contains(cx, cy)]
    iou = max((_iou(t, bx, by, bw, bh) for t in inside), default=0.0)
    return StillOutcome(fr.name, HIT if inside else FALSE_LOCK, (cx, cy), iou)


def score_stills(frames: Sequence[LabelledFrame], profile: profiles.Profile, *,
                 label: str = DEFAULT_LABEL, repeats: int = DEFAULT_REPEATS,
                 board: str = "nicla") -> StillScore:
    """Score `profile` on every frame of `frames` (see the module docstring for the rule)."""
    from balloon_cli.pipeline import Detector

    det = Detector(profile, board=board)
    outs = tuple(score_still(det, fr, label=label, repeats=repeats) for fr in frames)
    n = len(outs)
    return StillScore(
        frames=n, hits=sum(o.outcome == HIT for o in outs),
        false_locks=sum(o.outcome == FALSE_LOCK for o in outs),
        misses=sum(o.outcome == MISS for o in outs),
        auc=float(sum(o.iou for o in outs) / n) if n else 0.0, outcomes=outs)
