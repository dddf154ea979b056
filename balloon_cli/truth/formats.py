"""Ground-truth files: what annotation tools export, read into one per-frame table.

Three formats are read; :func:`load` picks one by the extension (``.xml`` is CVAT) and
otherwise by the content (``<`` first: CVAT XML; a header line with letters: plain CSV;
numbers only: MOTChallenge).

=============  ===========================================================================
``mot``        MOTChallenge ``gt.txt``: ``frame,id,x,y,w,h[,conf,class,visibility]`` with
               **1-based** frames and no header. The target is the rows of one id
               (``truth_id``, or the only id in the file). Rows with ``conf == 0`` are
               "ignore" rows: their frames are left out of scoring. ``visibility == 0``
               means fully occluded (not visible); a negative visibility (MOT15's ``-1``)
               means unknown and counts as visible. Frames 1..the file's last frame with no
               row for the target are frames where it is not visible.
``csv``        A plain CSV with a header naming ``frame,x,y,w,h`` and optionally
               ``visible`` (``0/1``, ``true/false``), **0-based** frames, extra columns
               ignored (the ``balloon synth`` truth CSV is one). Without ``visible``, a row
               is visible when ``w > 0`` and ``h > 0``. Box cells may be empty when the row
               is not visible. Only the frames listed are scored.
``cvat``       CVAT XML 1.1, "for images": ``<image id= name= width= height=>`` holding
               ``<box label= xtl= ytl= xbr= ybr= occluded=>``; the image ``id`` is the
               **0-based** frame. Every listed image is scored; one with no box of the target
               label is a frame where the target is not visible. The target is a label
               (``truth_label``, or the only label). The "for video" layout
               (``<track id= label=>`` holding ``<box frame= outside= ...>``) is read too:
               ``outside="1"`` means not visible, a label with several tracks needs
               ``truth_id`` (the track id), and frames 0..the last box frame are scored.
=============  ===========================================================================

Boxes are ``(x, y, w, h)`` in pixels: top-left corner and size, as written (CVAT:
``x = xtl``, ``w = xbr - xtl``). A box covers the pixels ``x .. x + w - 1``, so its centre in
pixel-index coordinates (pixel centres at integers, as ``find_blobs`` reports) is
``(x + (w - 1) / 2, y + (h - 1) / 2)``. An ``occluded`` CVAT box is still visible.

Every problem raises :class:`TruthError` with one line naming the file, the line and what is
wrong, e.g. ``gt.txt: line 7: w = -4 is invalid: must be a number >= 0``.

Example:
    >>> table = load("gt.txt", truth_id=2)          # doctest: +SKIP
    >>> table.format, len(table), table.visible.sum()  # doctest: +SKIP
    ('mot', 300, 281)
"""

from __future__ import annotations

import csv
import io
import math
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from xml.parsers import expat

import numpy as np
from numpy.typing import NDArray

from balloon_cli.errors import TruthError

FORMATS = ("mot", "csv", "cvat")
#: Largest frame index accepted (guards against a stray huge number allocating memory).
MAX_FRAME = 10_000_000


@dataclass(frozen=True, eq=False)
class TruthTable:
    """The target's box per labelled frame.

    Attributes:
        path: the file it was read from.
        format: ``"mot"``, ``"csv"`` or ``"cvat"``.
        target: which target was chosen, for display (``"id 3"``, ``"label 'balloon'"``)
            or None when the format has only one.
        frame: (n,) int64 0-based frame indices, sorted and unique: the labelled frames.
        box_xywh_px: (n, 4) float64 box per frame in pixels; NaN rows where not visible.
        visible: (n,) bool: some of the target is visible in the frame.
        image_size_wh: (width, height) the boxes refer to, when the file says (CVAT).
    """

    path: str
    format: str
    target: str | None
    frame: NDArray[np.int64]
    box_xywh_px: NDArray[np.float64]
    visible: NDArray[np.bool_]
    image_size_wh: tuple[int, int] | None = None

    def __len__(self) -> int:
        return int(self.frame.size)

    def lookup(self, frames: Sequence[int] | NDArray[np.integer]
               ) -> tuple[NDArray[np.bool_], NDArray[np.float64], NDArray[np.bool_]]:
        """The truth for each of `frames`.

        Returns:
            ``(labelled, box_xywh_px, visible)``: (m,) bool, (m, 4) float64 (NaN where not
            labelled or not visible) and (m,) bool (False where not labelled).
        """
        f = np.asarray(frames, dtype=np.int64).reshape(-1)
        pos = np.searchsorted(self.frame, f)
        pos_c = np.minimum(pos, max(self.frame.size - 1, 0))
        labelled = (self.frame.size > 0) & (pos < self.frame.size)
        labelled = labelled & (self.frame[pos_c] == f) if self.frame.size else labelled
        box = np.full((f.size, 4), np.nan)
        visible = np.zeros(f.size, dtype=bool)
        box[labelled] = self.box_xywh_px[pos_c[labelled]]
        visible[labelled] = self.visible[pos_c[labelled]]
        return labelled, box, visible


def load(path: str | os.PathLike[str], *, truth_id: int | None = None,
         truth_label: str | None = None, format: str | None = None) -> TruthTable:
    """Read a ground-truth file (MOTChallenge, plain CSV or CVAT XML 1.1).

    Args:
        path: the file.
        truth_id: MOTChallenge object id (or CVAT-for-video track id) of the target.
        truth_label: CVAT label of the target.
        format: ``"mot"``, ``"csv"`` or ``"cvat"`` to skip detection.

    Returns:
        A :class:`TruthTable`.

    Raises:
        TruthError: missing or unreadable file, a bad row (named by line), no target or
            more than one candidate target.
    """
    p = Path(path)
    name = os.fspath(path)
    if format is not None and format not in FORMATS:
        raise TruthError(f"unknown truth format {format!r}", f"valid: {', '.join(FORMATS)}")
    try:
        data = p.read_bytes()
    except FileNotFoundError:
        raise TruthError(f"{name}: no such file or directory") from None
    except IsADirectoryError:
        raise TruthError(f"{name}: is a directory, not a truth file") from None
    except OSError as exc:
        raise TruthError(f"cannot read {name}: {exc.strerror or exc}") from None
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = data[:exc.start].count(b"\n") + 1
        raise TruthError(f"{name}: line {line}: not UTF-8 text") from None
    if not text.strip():
        raise TruthError(f"{name}: empty file",
                         "expected MOTChallenge gt.txt, a CSV frame,x,y,w,h or CVAT XML")
    fmt = format or detect_format(name, text)
    if fmt != "mot" and fmt != "cvat" and truth_id is not None:
        raise TruthError(f"{name}: --truth-id applies to MOTChallenge files and CVAT tracks, "
                         f"not to a plain CSV")
    if fmt != "cvat" and truth_label is not None:
        raise TruthError(f"{name}: --truth-label applies to CVAT XML files, not to "
                         f"{'a MOTChallenge file' if fmt == 'mot' else 'a plain CSV'}")
    if fmt == "mot":
        return _read_mot(name, text, truth_id)
    if fmt == "csv":
        return _read_csv(name, text)
    return _read_cvat(name, text, truth_id, truth_label)


def detect_format(name: str, text: str) -> str:
    """``"cvat"`` for ``.xml`` or text starting with ``<``; ``"mot"`` when the first line is
    all numbers; else ``"csv"`` (a header line)."""
    if name.lower().endswith(".xml"):
        return "cvat"
    first = next((ln.strip() for ln in text.splitlines() if ln.strip()), "")
    if first.startswith("<"):
        return "cvat"
    try:
        [float(c) for c in first.split(",")]
    except ValueError:
        return "csv"  # a header line
    return "mot"


# -- helpers -----------------------------------------------------------------------------------

def _where(name: str, line: int | None) -> str:
    return f"{name}: line {line}" if line is not None else name


def _number(name: str, line: int | None, key: str, text: str, *, lo: float | None = None,
            integer: bool = False) -> float:
    t = text.strip()
    try:
        v = float(t)
    except ValueError:
        shown = repr(t) if t else "empty"
        raise TruthError(f"{_where(name, line)}: {key} = {shown} is invalid: must be "
                         f"{'an integer' if integer else 'a number'}") from None
    if not math.isfinite(v) or (integer and not v.is_integer()):
        raise TruthError(f"{_where(name, line)}: {key} = {t} is invalid: must be "
                         f"{'an integer' if integer else 'a finite number'}")
    if lo is not None and v < lo:
        raise TruthError(f"{_where(name, line)}: {key} = {t} is invalid: must be "
                         f"{'an integer' if integer else 'a number'} >= {lo:g}")
    if integer and v > MAX_FRAME:
        raise TruthError(f"{_where(name, line)}: {key} = {t} is invalid: must be <= {MAX_FRAME}")
    return v


def _listing(values: Sequence[object], limit: int = 10) -> str:
    shown = ", ".join(str(v) for v in values[:limit])
    return shown + (", …" if len(values) > limit else "")


def _table(name: str, fmt: str, target: str | None, rows: dict[int, tuple | None],
           image_size_wh: tuple[int, int] | None = None) -> TruthTable:
    frames = np.array(sorted(rows), dtype=np.int64)
    box = np.full((frames.size, 4), np.nan)
    visible = np.zeros(frames.size, dtype=bool)
    for k, f in enumerate(frames.tolist()):
        b = rows[f]
        if b is not None:
            box[k] = b
            visible[k] = True
    if frames.size == 0:
        raise TruthError(f"{name}: no labelled frames")
    return TruthTable(name, fmt, target, frames, box, visible, image_size_wh)


# -- MOTChallenge ------------------------------------------------------------------------------

def _read_mot(name: str, text: str, truth_id: int | None) -> TruthTable:
    # frame -> {id: (line, box or None)}; ignored (conf 0) frames per id
    by_id: dict[int, dict[int, tuple[int, tuple | None]]] = {}
    ignored: dict[int, set[int]] = {}
    last_frame = -1
    for line, raw in enumerate(text.splitlines(), start=1):
        s = raw.strip()
        if not s:
            continue
        cells = [c.strip() for c in s.split(",")]
        if len(cells) < 6:
            raise TruthError(f"{name}: line {line}: expected at least 6 comma-separated values "
                             f"frame,id,x,y,w,h[,conf,class,visibility], got {len(cells)}",
                             "a plain CSV needs a header line frame,x,y,w,h")
        f1 = int(_number(name, line, "frame", cells[0], integer=True))
        if f1 < 1:
            raise TruthError(f"{name}: line {line}: frame = {cells[0]} is invalid: "
                             f"MOTChallenge frames start at 1")
        oid = int(_number(name, line, "id", cells[1], integer=True, lo=-MAX_FRAME))
        x = _number(name, line, "x", cells[2])
        y = _number(name, line, "y", cells[3])
        w = _number(name, line, "w", cells[4], lo=0)
        h = _number(name, line, "h", cells[5], lo=0)
        conf = _number(name, line, "conf", cells[6]) if len(cells) > 6 and cells[6] else 1.0
        vis = 1.0
        if len(cells) > 8 and cells[8]:
            vis = _number(name, line, "visibility", cells[8])
            if vis > 1:
                raise TruthError(f"{name}: line {line}: visibility = {cells[8]} is invalid: "
                                 f"must be in [0, 1] (or -1 for unknown)")
        frame = f1 - 1
        last_frame = max(last_frame, frame)
        if conf == 0:
            ignored.setdefault(oid, set()).add(frame)
            continue
        rows = by_id.setdefault(oid, {})
        if frame in rows:
            raise TruthError(f"{name}: line {line}: id {oid} already has a box in frame {f1} "
                             f"(line {rows[frame][0]})")
        shown = vis != 0 and w > 0 and h > 0
        rows[frame] = (line, (x, y, w, h) if shown else None)
    ids = sorted(set(by_id) | set(ignored))
    if not ids:
        raise TruthError(f"{name}: no rows")
    if truth_id is None:
        if len(ids) > 1:
            raise TruthError(f"{name}: holds {len(ids)} ids ({_listing(ids)})",
                             "choose the target with --truth-id N")
        truth_id = ids[0]
    elif truth_id not in ids:
        raise TruthError(f"{name}: no rows with id {truth_id} (ids: {_listing(ids)})")
    rows = by_id.get(truth_id, {})
    table: dict[int, tuple | None] = {f: None for f in range(last_frame + 1)}
    for f, (_, box) in rows.items():
        table[f] = box
    for f in ignored.get(truth_id, ()):
        if f not in rows:
            table.pop(f, None)
    return _table(name, "mot", f"id {truth_id}" if len(ids) > 1 else None, table)


# -- plain CSV ---------------------------------------------------------------------------------

_TRUE = {"1", "true", "yes", "y", "t"}
_FALSE = {"0", "false", "no", "n", "f"}


def _csv_lines(name: str, reader):
    """The rows of a csv reader; a line the csv module cannot read is a TruthError."""
    try:
        yield from reader
    except csv.Error as exc:
        raise TruthError(f"{name}: line {reader.line_num}: not a readable CSV line ({exc})") \
            from None


def _read_csv(name: str, text: str) -> TruthTable:
    # newline="": lines end at \n, \r\n or \r alike (a CR-only file, or a CR in a line,
    # is not an error of the csv module)
    reader = csv.reader(io.StringIO(text, newline=""))
    header: list[str] | None = None
    rows: dict[int, tuple | None] = {}
    seen: dict[int, int] = {}
    col: dict[str, int] = {}
    for cells in _csv_lines(name, reader):
        line = reader.line_num
        if not any(c.strip() for c in cells):
            continue
        if header is None:
            header = [c.strip().lower() for c in cells]
            missing = [k for k in ("frame", "x", "y", "w", "h") if k not in header]
            if missing:
                raise TruthError(f"{name}: line {line}: the header has no "
                                 f"{', '.join(missing)} column{'s' if len(missing) > 1 else ''}",
                                 "a plain CSV needs the columns frame,x,y,w,h[,visible]")
            col = {k: header.index(k) for k in ("frame", "x", "y", "w", "h", "visible")
                   if k in header}
            continue
        if len(cells) < len(header):
            raise TruthError(f"{name}: line {line}: expected {len(header)} values, "
                             f"got {len(cells)}")
        frame = int(_number(name, line, "frame", cells[col["frame"]], integer=True, lo=0))
        if frame in seen:
            raise TruthError(f"{name}: line {line}: frame {frame} is listed twice "
                             f"(line {seen[frame]})")
        seen[frame] = line
        box_cells = [cells[col[k]].strip() for k in ("x", "y", "w", "h")]
        flag: bool | None = None
        if "visible" in col:
            v = cells[col["visible"]].strip().lower()
            if v in _TRUE:
                flag = True
            elif v in _FALSE:
                flag = False
            else:
                raise TruthError(f"{name}: line {line}: visible = "
                                 f"{repr(v) if v else 'empty'} is invalid: must be 0 or 1")
        if flag is False or (flag is None and not any(box_cells)):
            rows[frame] = None
            continue
        x = _number(name, line, "x", box_cells[0])
        y = _number(name, line, "y", box_cells[1])
        w = _number(name, line, "w", box_cells[2], lo=0)
        h = _number(name, line, "h", box_cells[3], lo=0)
        if w == 0 or h == 0:
            if flag:
                raise TruthError(f"{name}: line {line}: visible = 1 but the box is "
                                 f"{w:g}x{h:g} pixels", "a visible target needs w > 0 and h > 0")
            rows[frame] = None
            continue
        rows[frame] = (x, y, w, h)
    if header is None:
        raise TruthError(f"{name}: no header line")
    if not rows:
        raise TruthError(f"{name}: no rows after the header")
    return _table(name, "csv", None, rows)


# -- CVAT XML 1.1 ------------------------------------------------------------------------------

class _Cvat:
    """Collects images, tracks and boxes with their line numbers (expat, no DTD/entities)."""

    def __init__(self, name: str, parser: expat.XMLParserType) -> None:
        self.name = name
        self.parser = parser
        self.depth: list[str] = []
        self.images: dict[int, tuple[int, tuple[int, int] | None]] = {}  # id -> line, size
        # (kind, key, label, frame, line, box or None); kind 'image' (key = image id) or
        # 'track' (key = track id)
        self.boxes: list[tuple[str, int, str, int, int, tuple | None]] = []
        self.image: int | None = None
        self.track: tuple[int, str] | None = None
        self.track_lines: dict[int, int] = {}

    def line(self) -> int:
        return self.parser.CurrentLineNumber

    def _attr(self, attrs: dict[str, str], key: str, tag: str) -> str:
        if key not in attrs:
            raise TruthError(f"{self.name}: line {self.line()}: <{tag}> has no {key}=")
        return attrs[key]

    def start(self, tag: str, attrs: dict[str, str]) -> None:
        self.depth.append(tag)
        n, ln = self.name, self.line()
        if len(self.depth) == 1 and tag != "annotations":
            raise TruthError(f"{n}: line {ln}: the root element is <{tag}>, not <annotations>",
                             "export the task as 'CVAT for images 1.1'")
        if tag == "image" and len(self.depth) == 2:
            iid = int(_number(n, ln, "image id", self._attr(attrs, "id", tag), integer=True,
                              lo=0))
            if iid in self.images:
                raise TruthError(f"{n}: line {ln}: image id {iid} appears twice "
                                 f"(line {self.images[iid][0]})")
            size = None
            if "width" in attrs and "height" in attrs:
                size = (int(_number(n, ln, "width", attrs["width"], integer=True, lo=1)),
                        int(_number(n, ln, "height", attrs["height"], integer=True, lo=1)))
            self.images[iid] = (ln, size)
            self.image = iid
        elif tag == "track" and len(self.depth) == 2:
            tid = int(_number(n, ln, "track id", self._attr(attrs, "id", tag), integer=True))
            if tid in self.track_lines:
                raise TruthError(f"{n}: line {ln}: track id {tid} appears twice "
                                 f"(line {self.track_lines[tid]})")
            self.track_lines[tid] = ln
            self.track = (tid, self._attr(attrs, "label", tag))
        elif tag == "box" and len(self.depth) == 3:
            parent = self.depth[-2]
            if parent == "image" and self.image is not None:
                label = self._attr(attrs, "label", tag)
                self.boxes.append(("image", self.image, label, self.image, ln,
                                   self._box(attrs)))
            elif parent == "track" and self.track is not None:
                frame = int(_number(n, ln, "frame", self._attr(attrs, "frame", tag),
                                    integer=True, lo=0))
                outside = attrs.get("outside", "0").strip() == "1"
                self.boxes.append(("track", self.track[0], self.track[1], frame, ln,
                                   None if outside else self._box(attrs)))

    def _box(self, attrs: dict[str, str]) -> tuple | None:
        n, ln = self.name, self.line()
        xtl, ytl, xbr, ybr = (_number(n, ln, k, self._attr(attrs, k, "box"))
                              for k in ("xtl", "ytl", "xbr", "ybr"))
        if xbr < xtl or ybr < ytl:
            raise TruthError(f"{n}: line {ln}: box corners are swapped (xtl={xtl:g}, "
                             f"ytl={ytl:g}, xbr={xbr:g}, ybr={ybr:g})")
        if xbr == xtl or ybr == ytl:
            return None
        return (xtl, ytl, xbr - xtl, ybr - ytl)

    def end(self, tag: str) -> None:
        self.depth.pop()
        if tag == "image":
            self.image = None
        elif tag == "track":
            self.track = None


def _read_cvat(name: str, text: str, truth_id: int | None,
               truth_label: str | None) -> TruthTable:
    parser = expat.ParserCreate()
    cv = _Cvat(name, parser)
    parser.StartElementHandler = cv.start
    parser.EndElementHandler = cv.end

    def no_entities(*_: object) -> None:
        raise TruthError(f"{name}: line {parser.CurrentLineNumber}: DTDs and entity "
                         f"declarations are not allowed")

    parser.StartDoctypeDeclHandler = no_entities
    parser.EntityDeclHandler = no_entities
    try:
        parser.Parse(text, True)
    except expat.ExpatError as exc:
        raise TruthError(f"{name}: line {exc.lineno}: not well-formed XML "
                         f"({expat.ErrorString(exc.code)})") from None
    labels = sorted({b[2] for b in cv.boxes})
    if not cv.images and not cv.track_lines:
        raise TruthError(f"{name}: no <image> or <track> elements",
                         "export the task as 'CVAT for images 1.1'")
    if not labels:
        raise TruthError(f"{name}: no <box> elements (only boxes are read)")
    if truth_label is None:
        if len(labels) > 1:
            raise TruthError(f"{name}: holds {len(labels)} box labels "
                             f"({_listing([repr(x) for x in labels])})",
                             "choose the target with --truth-label NAME")
        truth_label = labels[0]
    elif truth_label not in labels:
        raise TruthError(f"{name}: no boxes labelled {truth_label!r} "
                         f"(labels: {_listing([repr(x) for x in labels])})")
    mine = [b for b in cv.boxes if b[2] == truth_label]
    target = f"label {truth_label!r}" if len(labels) > 1 else None
    if any(b[0] == "track" for b in mine):
        return _cvat_tracks(name, cv, mine, truth_id, truth_label, target)
    if truth_id is not None:
        raise TruthError(f"{name}: --truth-id chooses a CVAT track, but the "
                         f"{truth_label!r} boxes are per image",
                         "use --truth-label, or drop --truth-id")
    rows: dict[int, tuple | None] = {iid: None for iid in cv.images}
    first: dict[int, int] = {}
    for _, iid, _, frame, ln, box in mine:
        if iid in first:
            raise TruthError(f"{name}: line {ln}: image id {iid} has a second "
                             f"{truth_label!r} box (line {first[iid]})",
                             "one target per image: give the other object another label")
        first[iid] = ln
        rows[frame] = box
    sizes = {s for _, s in cv.images.values() if s is not None}
    size = sizes.pop() if len(sizes) == 1 else None
    return _table(name, "cvat", target, rows, size)


def _cvat_tracks(name: str, cv: _Cvat, mine: list, truth_id: int | None, label: str,
                 target: str | None) -> TruthTable:
    tracks = sorted({b[1] for b in mine if b[0] == "track"})
    if truth_id is None:
        if len(tracks) > 1:
            raise TruthError(f"{name}: {len(tracks)} tracks are labelled {label!r} "
                             f"(track ids: {_listing(tracks)})",
                             "choose the target with --truth-id N")
        truth_id = tracks[0]
    elif truth_id not in tracks:
        raise TruthError(f"{name}: no {label!r} track with id {truth_id} "
                         f"(track ids: {_listing(tracks)})")
    last = max(b[3] for b in cv.boxes)
    rows: dict[int, tuple | None] = {f: None for f in range(last + 1)}
    first: dict[int, int] = {}
    for kind, key, _, frame, ln, box in mine:
        if kind != "track" or key != truth_id:
            continue
        if frame in first:
            raise TruthError(f"{name}: line {ln}: track {truth_id} has a second box in frame "
                             f"{frame} (line {first[frame]})")
        first[frame] = ln
        rows[frame] = box
    shown = target if len(tracks) == 1 else f"track {truth_id}" + (
        f" ({target})" if target else "")
    return _table(name, "cvat", shown, rows)
