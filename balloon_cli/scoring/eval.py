"""`balloon eval`: run the offline detector over a clip, summarise it, and score it when a
ground-truth file is given.

Without truth the report counts detections, lock time, lock switches and jitter. With
``truth=`` every labelled frame is scored (:mod:`balloon_cli.scoring.metrics`).

Coordinates: everything this module reports is in the input's pixels (the truth file's):
when the input is resized to the profile's resolution, the detector's values are scaled
back to the input size (:class:`~balloon_cli.scoring.overlay.Scale`: point ``p`` ->
``(p + 0.5) * s - 0.5``, box ``b`` -> ``b * s``, uncertainty radius ``r`` ->
``r * sqrt((sx^2 + sy^2) / 2)``). The CSV's ``det_*`` columns and the JSON's ``detector``
keep the detector's own values (the camera's, at the profile's resolution); lock switches
are decided there. ``compare_legacy=True`` runs the clip a second time with the profile's
``legacy`` switch on (and the seed's ``detector.elongation_max = 2.0``), in ``report.compare``.

Example:
    >>> report = evaluate("clip.mp4", "green", csv_path="out.csv")   # doctest: +SKIP
    >>> report.frames_tracking, report.lock_switches                  # doctest: +SKIP
    (412, 1)
    >>> scored = evaluate("clip.mp4", "green", truth="gt.txt")       # doctest: +SKIP
    >>> scored.scores.precision20                                     # doctest: +SKIP
    0.93
"""

from __future__ import annotations

import array
import contextlib
import csv
import dataclasses
import math
import os
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

import cv2
import numpy as np

from balloon_cli import profile as profiles
from balloon_cli.errors import OutputError
from balloon_cli.fsio import atomic_write_bytes, atomic_writer
from balloon_cli.pipeline import Detector, FrameResult
from balloon_cli.scoring import metrics
from balloon_cli.scoring.overlay import Scale, annotate, blob_mean_confidence, compose
from balloon_cli.truth import formats as truths
from balloon_cli.video import AnnotatedWriter, open_source

#: The per-frame CSV's chosen blob and track: positions and sizes in the input's pixels
#: (scaled when resized); ``score`` is the detector's.
INPUT_COLUMNS = ("blob_x", "blob_y", "blob_w", "blob_h", "blob_cx", "blob_cy", "score",
                 "tracking", "track_x", "track_y", "radius")
#: The detector's own values (the profile's resolution, as the camera reports them);
#: equal to the input columns when the input was not resized.
DETECTOR_COLUMNS = ("det_blob_x", "det_blob_y", "det_blob_w", "det_blob_h", "det_blob_cx",
                    "det_blob_cy", "det_track_x", "det_track_y", "det_radius")
#: Columns of the per-frame CSV.
CSV_COLUMNS = ("frame", "file", "detected", *INPUT_COLUMNS, *DETECTOR_COLUMNS)
#: ``--frames-out`` file names: the frame's 0-based index in the source.
FRAME_PNG = "frame_{:05d}.png"

#: progress(frames_done, frames_total_or_None)
ProgressCallback = Callable[[int, "int | None"], None]


@dataclass(frozen=True)
class EvalReport:
    """Summary of one evaluation run.

    Attributes:
        source: the input that was read.
        profile: the profile's name; ``legacy`` its quirk switch.
        resolution_wh: the detector's (width, height).
        input_size_wh: the input frames' (width, height) (resized when they differ).
        frames: frames processed.
        frames_detected: frames where a blob was chosen.
        frames_tracking: frames ending with a lock.
        lock_switches: steps between consecutive tracking frames longer than
            ``switch_distance`` pixels (the lock jumped to something else without a loss).
        switch_distance: that distance in the detector's pixels (twice ``near_radius``).
        jitter_median, jitter_p95: median and 95th percentile of the track's step (input
            pixels) between consecutive tracking frames, switches excluded (None if no step).
        detector_jitter_median, detector_jitter_p95: the same in the detector's pixels.
        seconds: wall time of the loop (decode + detect + writing).
        fps: frames / seconds.
        csv_path, out_path: files written, or None.
        out_codec: the FourCC of the annotated video (``"avc1"``: H.264, ``"mp4v"``:
            MPEG-4 Part 2), or None.
        frames_out_path, frames_out_count: the ``--frames-out`` directory and how many
            PNGs were written there.
        scores: the :class:`~balloon_cli.scoring.metrics.Scores` when a truth file was given.
        truth: that :class:`~balloon_cli.truth.formats.TruthTable`.
        frames_unlabelled: evaluated frames the truth file does not label (not scored).
        compare: the same clip with the legacy profile (``compare_legacy=True``), or None.
        plot_paths: PNG files written by ``plot_dir``.
        compiled: the compiled kernels ran (:mod:`balloon_cli._native`); False means the
            pure-Python path (same results, slower).
    """

    source: str
    profile: str
    legacy: bool
    resolution_wh: tuple[int, int]
    input_size_wh: tuple[int, int]
    frames: int
    frames_detected: int
    frames_tracking: int
    lock_switches: int
    switch_distance: float
    jitter_median: float | None
    jitter_p95: float | None
    seconds: float
    fps: float
    csv_path: str | None = None
    out_path: str | None = None
    scores: metrics.Scores | None = None
    truth: truths.TruthTable | None = None
    frames_unlabelled: int = 0
    compare: EvalReport | None = None
    plot_paths: tuple[str, ...] = ()
    compiled: bool = False
    float32: bool = False
    #: frames the container declares for the selection (None: unknown); more than
    #: ``frames`` means the file ended early (truncated or damaged).
    frames_declared: int | None = None
    #: labelled frames of the truth file inside the selection that were not evaluated.
    truth_unscored: int = 0
    #: the colour target that was looked for (the profile's active one unless chosen).
    target: str | None = None
    out_codec: str | None = None
    frames_out_path: str | None = None
    frames_out_count: int = 0
    detector_jitter_median: float | None = None
    detector_jitter_p95: float | None = None

    @property
    def resized(self) -> bool:
        """True when the input frames were resized to the profile's resolution."""
        return tuple(self.input_size_wh) != tuple(self.resolution_wh)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary; ``scores``, ``truth``, ``compare`` and ``plots`` only when
        they apply. ``"coordinates": "input"``: pixel values are the input's; ``detector``
        holds the detector's own (its resolution, the switch distance, the jitter)."""
        d: dict[str, Any] = {
            "source": self.source, "profile": self.profile, "target": self.target,
            "legacy": self.legacy, "coordinates": "input",
            "resolution": list(self.resolution_wh), "input_size": list(self.input_size_wh),
            "resized": self.resized, "frames": self.frames,
            "frames_detected": self.frames_detected, "frames_tracking": self.frames_tracking,
            "lock_switches": self.lock_switches,
            "jitter_median": self.jitter_median, "jitter_p95": self.jitter_p95,
            "detector": {"resolution": list(self.resolution_wh),
                         "switch_distance": self.switch_distance,
                         "jitter_median": self.detector_jitter_median,
                         "jitter_p95": self.detector_jitter_p95},
            "seconds": self.seconds, "fps": self.fps, "compiled": self.compiled,
            "float32": self.float32, "frames_declared": self.frames_declared,
            "csv": self.csv_path,
            "out": self.out_path, "out_codec": self.out_codec,
            "frames_out": self.frames_out_path, "frames_out_count": self.frames_out_count,
        }
        if self.truth is not None:
            d["truth"] = {"file": self.truth.path, "format": self.truth.format,
                          "target": self.truth.target, "frames": len(self.truth),
                          "frames_unlabelled": self.frames_unlabelled,
                          "frames_unscored": self.truth_unscored}
        if self.scores is not None:
            d["scores"] = self.scores.to_dict()
        if self.compare is not None:
            d["compare"] = {"legacy": self.compare.to_dict()}
        if self.plot_paths:
            d["plots"] = list(self.plot_paths)
        return d


def _num(v: float | None) -> str:
    if v is None:
        return ""
    if isinstance(v, int) or float(v).is_integer():
        return str(int(v))
    return f"{v:.3f}"


def csv_row(result: FrameResult, name: str | None, scale: Scale | None = None) -> list[str]:
    """The CSV cells of one frame (empty cells for what does not apply): the input-pixel
    columns (the detector's values mapped by `scale`; as they are without it), then the
    detector's own (:data:`CSV_COLUMNS`)."""
    b = result.blob
    det_blob = [str(b.x), str(b.y), str(b.w), str(b.h), str(b.cx), str(b.cy)] \
        if b is not None else [""] * 6
    det_track = [_num(result.track_x), _num(result.track_y), _num(result.radius)]
    if scale is None or scale.identity:
        blob, track = det_blob, det_track
    else:
        blob = [""] * 6
        if b is not None:
            x, y, w, h = scale.box(b.x, b.y, b.w, b.h)
            cx, cy = scale.point(b.cx, b.cy)
            blob = [_num(round(v, 3)) for v in (x, y, w, h, cx, cy)]
        track = [""] * 3
        if result.track_x is not None and result.track_y is not None:
            tx, ty = scale.point(result.track_x, result.track_y)
            radius = None if result.radius is None else round(scale.radius(result.radius), 3)
            track = [_num(round(tx, 3)), _num(round(ty, 3)), _num(radius)]
    score = [f"{b.score:.3f}"] if b is not None else [""]
    return [str(result.index), name or "", str(int(result.detected)), *blob, *score,
            str(int(result.tracking)), *track, *det_blob, *det_track]


class _Summary:
    """Running counts; memory is 8 bytes per tracked frame (the jitter steps, in the
    detector's and the input's pixels). Switches are decided in the detector's pixels."""

    def __init__(self, switch_distance: float, scale: Scale = Scale()) -> None:
        self.switch_distance = switch_distance
        self.frames = self.detected = self.tracking = self.switches = 0
        self.steps = array.array("f")
        self.input_steps = array.array("f")
        self.sx, self.sy = scale.sx, scale.sy
        self.switched = False  # the last frame added was a lock switch
        self._last: tuple[float, float] | None = None

    def add(self, r: FrameResult) -> None:
        self.frames += 1
        self.detected += r.detected
        self.switched = False
        xy = r.track_xy if r.tracking else None
        if xy is None:
            self._last = None
            return
        self.tracking += 1
        if self._last is not None:
            dx, dy = xy[0] - self._last[0], xy[1] - self._last[1]
            step = math.hypot(dx, dy)
            if step > self.switch_distance:
                self.switches += 1
                self.switched = True
            else:
                self.steps.append(step)
                self.input_steps.append(math.hypot(dx * self.sx, dy * self.sy))
        self._last = (float(xy[0]), float(xy[1]))

    def jitter(self, steps: array.array | None = None) -> tuple[float | None, float | None]:
        """Median and 95th percentile of the detector-pixel steps (or of `steps`)."""
        steps = self.steps if steps is None else steps
        if not steps:
            return None, None
        s = np.frombuffer(steps, dtype=np.float32).astype(np.float64)
        return float(np.median(s)), float(np.percentile(s, 95))


class _Track:
    """Per-frame predictions for scoring: 7 doubles and 2 flags per frame."""

    def __init__(self) -> None:
        self.frame = array.array("q")
        self.blob = array.array("d")
        self.track = array.array("d")
        self.flags = array.array("b")

    def add(self, r: FrameResult) -> None:
        nan = math.nan
        self.frame.append(int(r.index))
        b = r.blob
        self.blob.extend((b.x, b.y, b.w, b.h) if b is not None else (nan, nan, nan, nan))
        xy = r.track_xy if r.tracking else None
        self.track.extend((float(xy[0]), float(xy[1])) if xy is not None else (nan, nan))
        self.flags.extend((int(r.detected and b is not None), int(xy is not None)))

    def predictions(self, scale_xy: tuple[float, float]) -> metrics.Predictions:
        """In input pixels, by :class:`Scale`'s rules (vectorised)."""
        sx, sy = scale_xy
        blob = np.frombuffer(self.blob, dtype=np.float64).reshape(-1, 4) * [sx, sy, sx, sy]
        track = np.frombuffer(self.track, dtype=np.float64).reshape(-1, 2)
        track = (track + 0.5) * [sx, sy] - 0.5
        flags = np.frombuffer(self.flags, dtype=np.int8).reshape(-1, 2).astype(bool)
        return metrics.Predictions(np.frombuffer(self.frame, dtype=np.int64).copy(), blob,
                                   flags[:, 0], flags[:, 1], track)


def legacy_profile(p: profiles.Profile) -> profiles.Profile:
    """`p` with ``legacy = true`` and the seed's ``detector.elongation_max = 2.0``."""
    return dataclasses.replace(
        p, profile=dataclasses.replace(p.profile, legacy=True),
        detector=dataclasses.replace(p.detector,
                                     elongation_max=profiles.LEGACY_ELONGATION_MAX))


#: File names ``plot_dir`` writes with a truth file, in this order.
PLOT_FILES = ("error.png", "trajectory.png", "precision.png", "success.png", "timeline.png")
#: ... and without one.
PLOT_FILES_NO_TRUTH = ("trajectory.png", "timeline.png")


def plot_files(with_truth: bool) -> tuple[str, ...]:
    """The files ``plot_dir`` writes, with or without a truth file."""
    return PLOT_FILES if with_truth else PLOT_FILES_NO_TRUTH


@dataclass(frozen=True, eq=False)
class Timeline:
    """Per-frame values of one run for the plots, in input pixels.

    Attributes:
        frame: (n,) frame numbers.
        detected, tracking, switch: (n,) bool: a blob chosen, a lock after the frame, a
            lock switch at the frame (a step longer than the switch distance).
        track_xy: (n, 2) track position (NaN when not tracking).
        radius: (n,) uncertainty radius (NaN when not tracking).
        peak_confidence: (n,) the largest cell of the confidence grid after the frame.
        blob_confidence: (n,) the chosen blob's mean cell confidence (NaN without a blob).
        filled: (n,) cells filled in the mask.
        background: a frame of the selection (its middle one), BGR at the input's size,
            with its number ``background_frame``; None when it could not be read.
    """

    frame: np.ndarray
    detected: np.ndarray
    tracking: np.ndarray
    switch: np.ndarray
    track_xy: np.ndarray
    radius: np.ndarray
    peak_confidence: np.ndarray
    blob_confidence: np.ndarray
    filled: np.ndarray
    background: np.ndarray | None = None
    background_frame: int | None = None


class _TimelineRows:
    """Collects :class:`Timeline` rows: 5 doubles and 5 integers (80 bytes) per frame."""

    def __init__(self, scale: Scale, params: dict[str, Any]) -> None:
        self.scale, self.params = scale, params
        self.values = array.array("d")
        self.ints = array.array("q")

    def add(self, r: FrameResult, switched: bool) -> None:
        nan = math.nan
        if r.tracking and r.track_x is not None and r.track_y is not None:
            tx, ty = self.scale.point(r.track_x, r.track_y)
            rad = self.scale.radius(r.radius) if r.radius is not None else nan
        else:
            tx = ty = rad = nan
        rows = r.confidence_rows
        peak = max((max(row) for row in rows), default=0.0) if rows else 0.0
        blob = blob_mean_confidence(r, self.params)
        self.values.extend((tx, ty, rad, float(peak), nan if blob is None else blob))
        self.ints.extend((int(r.index), int(r.detected), int(r.tracking), int(switched),
                          len(r.filled)))

    def timeline(self, background: np.ndarray | None, background_frame: int | None
                 ) -> Timeline:
        v = np.frombuffer(self.values, dtype=np.float64).reshape(-1, 5)
        i = np.frombuffer(self.ints, dtype=np.int64).reshape(-1, 5)
        return Timeline(frame=i[:, 0].copy(), detected=i[:, 1].astype(bool),
                        tracking=i[:, 2].astype(bool), switch=i[:, 3].astype(bool),
                        track_xy=v[:, :2].copy(), radius=v[:, 2].copy(),
                        peak_confidence=v[:, 3].copy(), blob_confidence=v[:, 4].copy(),
                        filled=i[:, 4].copy(), background=background,
                        background_frame=background_frame)


def evaluate(source: str | os.PathLike[str], profile: profiles.Profile | str | os.PathLike[str],
             *, start: int = 0, end: int | None = None, stride: int = 1,
             csv_path: str | os.PathLike[str] | None = None,
             out_path: str | os.PathLike[str] | None = None,
             progress: ProgressCallback | None = None,
             switch_distance: float | None = None, board: str = "nicla",
             truth: truths.TruthTable | str | os.PathLike[str] | None = None,
             truth_id: int | None = None, truth_label: str | None = None,
             margin_px: float = metrics.DEFAULT_MARGIN_PX, compare_legacy: bool = False,
             plot_dir: str | os.PathLike[str] | None = None,
             float32: bool = False, target: str | None = None,
             frames_out: str | os.PathLike[str] | None = None) -> EvalReport:
    """Run the detector over every selected frame of `source`.

    Args:
        source: a video, image sequence pattern, directory or glob (see
            :func:`balloon_cli.video.open_source`).
        profile: a :class:`~balloon_cli.profile.Profile`, or a name/path for
            :func:`balloon_cli.profile.load_named`.
        start, end, stride: frame selection (0-based, end exclusive).
        csv_path: write one CSV row per frame (atomically) if given (:data:`CSV_COLUMNS`).
        out_path: write an annotated video at the input's resolution if given (H.264 when
            OpenCV can, else mp4v: ``report.out_codec``; see
            :func:`balloon_cli.scoring.overlay.annotate`).
        progress: called as ``progress(done, total)`` after each frame; ``total``
            is None when the source's length is unknown.
        switch_distance: detector pixels a step must exceed to count as a lock switch
            (default: twice the profile's ``near_radius``).
        board: LAB variant (``"nicla"``).
        truth: a ground-truth file (see :func:`balloon_cli.truth.formats.load`) or a loaded table;
            the report then carries ``scores``.
        truth_id, truth_label: which target in the truth file.
        margin_px: the on-target margin (truth pixels), see :mod:`balloon_cli.scoring.metrics`.
        compare_legacy: also run :func:`legacy_profile` of the profile (no CSV, video or
            frames for it); progress then counts both runs.
        plot_dir: write :func:`plot_files` there (with `truth`: the scores too); both runs
            are drawn when comparing.
        float32: decide in single precision as the camera's MicroPython does
            (:mod:`balloon_cli.pipeline.float32`; pure Python, slower).
        target: the colour target to look for, of a profile with several (default: its
            active one).
        frames_out: a directory to write one PNG per frame into (:data:`FRAME_PNG`, see
            :func:`balloon_cli.scoring.overlay.compose`); created if missing, files of the
            same names replaced.

    Returns:
        The :class:`EvalReport`.

    Raises:
        VideoError: unreadable or empty input, or a video that cannot be written.
        ProfileError: missing profile, no colour model, grid that cannot divide the frame.
        TruthError: a bad truth file, or one that labels none of the evaluated frames.
        OutputError: a file cannot be written.
    """
    prof = profile if isinstance(profile, profiles.Profile) else profiles.load_named(profile)
    if target is not None:
        prof = prof.with_active(target)
    table = truth
    if truth is not None and not isinstance(truth, truths.TruthTable):
        table = truths.load(truth, truth_id=truth_id, truth_label=truth_label)
    lines = plot_dir is not None  # the plots need each run's Timeline
    if lines:  # before any frame: without matplotlib, say so at once (MissingExtra)
        from balloon_cli.colour.plot import import_matplotlib

        import_matplotlib()
    if not compare_legacy:
        report, line = _run(source, prof, table, start=start, end=end, stride=stride,
                            csv_path=csv_path, out_path=out_path, progress=progress,
                            switch_distance=switch_distance, board=board,
                            margin_px=margin_px, float32=float32, frames_out=frames_out,
                            timeline=lines)
        runs = {"default": (report, line)}
    else:
        def part(k: int) -> ProgressCallback | None:
            if progress is None:
                return None
            return lambda done, total: progress(
                done + k * (total or 0), 2 * total if total is not None else None)

        first, line = _run(source, prof, table, start=start, end=end, stride=stride,
                           csv_path=csv_path, out_path=out_path, progress=part(0),
                           switch_distance=switch_distance, board=board, margin_px=margin_px,
                           float32=float32, frames_out=frames_out, timeline=lines)
        second, line2 = _run(source, legacy_profile(prof), table, start=start, end=end,
                             stride=stride, csv_path=None, out_path=None, progress=part(1),
                             switch_distance=switch_distance, board=board,
                             margin_px=margin_px, float32=float32, timeline=lines)
        report = dataclasses.replace(first, compare=second)
        runs = {"default": (first, line), "legacy": (second, line2)}
    if plot_dir is not None:
        report = dataclasses.replace(report, plot_paths=write_plots(plot_dir, runs))
    return report


def run_label(report: EvalReport) -> str:
    """How the plots' legends name a run: its profile (and the legacy switch)."""
    return f"profile {report.profile}" + (", legacy" if report.legacy else "")


def write_plots(directory: str | os.PathLike[str],
                runs: dict[str, tuple[EvalReport, Timeline | None]]) -> tuple[str, ...]:
    """Write :func:`plot_files` for `runs` (key -> (report, its timeline)) into `directory`:
    with scores, the error, trajectory, precision, success and timeline plots; without,
    the trajectory and the timeline.

    Returns:
        The paths written.
    """
    from balloon_cli.scoring import plots

    first = next(iter(runs.values()))[0]
    labels: dict[str, str] = {}
    for key, (r, _) in runs.items():
        label = run_label(r)
        labels[key] = label if label not in labels.values() else f"{label} ({key})"
    scored = {labels[k]: r.scores for k, (r, _) in runs.items() if r.scores is not None}
    lines = {labels[k]: line for k, (_, line) in runs.items() if line is not None}
    size = first.input_size_wh
    title = f"{Path(first.source).name}"
    if first.resized:
        title += (f"\n{size[0]}x{size[1]} input; the detector ran at "
                  f"{first.resolution_wh[0]}x{first.resolution_wh[1]}, scaled to the input")
    truth_name = Path(first.truth.path).name if first.truth is not None else None
    pngs: dict[str, bytes] = {}
    if scored:
        pngs["error.png"] = plots.error_png(scored, title=title)
    pngs["trajectory.png"] = plots.trajectory_png(lines, size, scored=scored, title=title,
                                                  truth_name=truth_name)
    if scored:
        pngs["precision.png"] = plots.precision_png(scored, title=title)
        pngs["success.png"] = plots.success_png(scored, title=title)
    pngs["timeline.png"] = plots.timeline_png(lines, scored=scored, title=title,
                                              truth_name=truth_name)
    out = []
    for name in plot_files(bool(scored)):
        path = Path(directory) / name
        atomic_write_bytes(path, pngs[name])
        out.append(str(path))
    return tuple(out)


def _truth_at(table: truths.TruthTable | None, index: int
              ) -> tuple[np.ndarray | None, bool | None]:
    """The truth box (input pixels) and visibility of frame `index` (None, None: not
    labelled)."""
    if table is None:
        return None, None
    labelled, box, visible = table.lookup(np.array([index]))
    if not labelled[0]:
        return None, None
    return box[0], bool(visible[0])


def _write_frame_png(path: Path, png: np.ndarray) -> None:
    """Write one ``--frames-out`` file: a temporary file renamed into place, so that an
    interrupted run never leaves half a PNG (without the fsync of
    :func:`~balloon_cli.fsio.atomic_write_bytes`: two per frame would cost more than
    drawing it, and a lost debug frame is redrawn by running again)."""
    tmp = path.with_name(f".{path.name}.tmp")
    try:
        tmp.write_bytes(png.tobytes())
        os.replace(tmp, path)
    except OSError as exc:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise OutputError(f"cannot write {path}: {exc.strerror or exc}") from None


def _middle_frame(source: str | os.PathLike[str], index: int) -> np.ndarray | None:
    """Frame `index` of `source`, read again (its length was unknown during the run)."""
    from balloon_cli.errors import VideoError

    try:
        for _, _, frame in open_source(source, start=index, end=index + 1):
            return frame.copy()
    except VideoError:
        return None
    return None


def _run(source: str | os.PathLike[str], prof: profiles.Profile,
         table: truths.TruthTable | None, *, start: int, end: int | None, stride: int,
         csv_path: str | os.PathLike[str] | None, out_path: str | os.PathLike[str] | None,
         progress: ProgressCallback | None, switch_distance: float | None, board: str,
         margin_px: float, float32: bool = False,
         frames_out: str | os.PathLike[str] | None = None,
         timeline: bool = False) -> tuple[EvalReport, Timeline | None]:
    detector = Detector(prof, board=board, float32=float32)
    src = open_source(source, start=start, end=end, stride=stride)
    params = detector.params
    det_wh = detector.resolution_wh
    scale = Scale.between(det_wh, src.size_wh)
    dist = float(switch_distance) if switch_distance is not None else 2.0 * params["near_radius"]
    summary = _Summary(dist, scale)
    track = _Track() if table is not None else None
    rows = _TimelineRows(scale, params) if timeline else None
    if table is not None and table.image_size_wh is not None \
            and tuple(table.image_size_wh) != tuple(src.size_wh):
        tw, th = table.image_size_wh
        iw, ih = src.size_wh
        raise truths.TruthError(f"{table.path}: the boxes are for {tw}x{th} images, but "
                                f"{source} is {iw}x{ih}")
    total = src.selected_count
    middle = (total - 1) // 2 if total else None
    background: np.ndarray | None = None
    background_frame: int | None = None
    frames_dir = Path(frames_out) if frames_out is not None else None
    frames_written = 0
    codec = None
    if frames_dir is not None:
        try:
            frames_dir.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise OutputError(f"cannot write {frames_dir}: {exc.strerror or exc}") from None
    subtitle = (f"{Path(str(source)).name}, profile {prof.name}; input {src.size_wh[0]}x"
                f"{src.size_wh[1]}, detector {det_wh[0]}x{det_wh[1]}"
                + (" (its coordinates scaled to the input)" if not scale.identity else ""))
    with contextlib.ExitStack() as stack:
        writer: Any = None
        if csv_path is not None:
            handle: IO[str] = stack.enter_context(atomic_writer(csv_path, "w"))
            writer = csv.writer(handle, lineterminator="\n")
            writer.writerow(CSV_COLUMNS)
        video = None
        if out_path is not None:
            video = stack.enter_context(
                AnnotatedWriter(out_path, src.size_wh, src.fps or 10.0))
            codec = video.codec
        t0 = time.perf_counter()
        for position, (index, name, frame, measured) in enumerate(_read_ahead(src)):
            result = detector.step(frame, index, measured=measured)
            summary.add(result)
            if track is not None:
                track.add(result)
            if rows is not None:
                rows.add(result, summary.switched)
                if position == middle:
                    background, background_frame = frame.copy(), index
            if writer is not None:
                writer.writerow(csv_row(result, name, scale))
            if video is not None or frames_dir is not None:
                box, visible = _truth_at(table, index)
                if video is not None:
                    video.write(annotate(frame, result, params, det_wh, truth_xywh=box,
                                         truth_visible=visible))
                if frames_dir is not None:
                    image, _ = compose(frame, result, params, det_wh, truth_xywh=box,
                                       truth_visible=visible, title=subtitle)
                    ok, png = cv2.imencode(".png", image)
                    if not ok:
                        raise OutputError(f"cannot encode frame {index} as PNG")
                    _write_frame_png(frames_dir / FRAME_PNG.format(index), png)
                    frames_written += 1
            if progress is not None:
                progress(summary.frames, total)
        seconds = time.perf_counter() - t0
    median, p95 = summary.jitter(summary.input_steps)
    det_median, det_p95 = summary.jitter()
    scores, unlabelled, unscored = None, 0, 0
    if table is not None and track is not None:
        scores, unlabelled, unscored = _score(track, table, src.size_wh,
                                              detector.resolution_wh, margin_px, str(source),
                                              (start, end, stride))
    line = None
    if rows is not None:
        if background is None and summary.frames:
            frames = np.frombuffer(rows.ints, dtype=np.int64).reshape(-1, 5)[:, 0]
            background_frame = int(frames[(len(frames) - 1) // 2])
            background = _middle_frame(source, background_frame)
            if background is None:
                background_frame = None
        line = rows.timeline(background, background_frame)
    report = EvalReport(
        source=str(source), profile=prof.name, target=prof.active_name,
        legacy=prof.profile.legacy, resolution_wh=detector.resolution_wh, input_size_wh=src.size_wh,
        frames=summary.frames, frames_detected=summary.detected,
        frames_tracking=summary.tracking, lock_switches=summary.switches,
        switch_distance=dist, jitter_median=median, jitter_p95=p95,
        detector_jitter_median=det_median, detector_jitter_p95=det_p95,
        seconds=seconds, fps=summary.frames / seconds if seconds > 0 else 0.0,
        compiled=detector.compiled, float32=detector.float32,
        csv_path=str(Path(csv_path)) if csv_path is not None else None,
        out_path=str(Path(out_path)) if out_path is not None else None, out_codec=codec,
        frames_out_path=str(frames_dir) if frames_dir is not None else None,
        frames_out_count=frames_written,
        scores=scores, truth=table, frames_unlabelled=unlabelled,
        frames_declared=total, truth_unscored=unscored)
    return report, line


def _read_ahead(src: Any) -> Any:
    """The frames of `src` decoded ahead in a thread, as ``(index, name, frame, None)``.

    The caller measures each frame itself (``step`` without ``measured``): the threads
    share one GIL, and on a small machine each hand-off of it costs about as much as the
    work it lets overlap, so the decoding thread only decodes (it needs the GIL once per
    frame) and frames come over in fours. Measured (benchmarks/bench_eval.py, 2 cores):
    better than measuring in the decoding thread or in a third one, and than resizing in
    either (resized real frames: 0.52 of decode-only speed, against 0.44 and 0.48).
    """
    return src.read_ahead(batch=4)


def _score(track: _Track, table: truths.TruthTable, input_wh: tuple[int, int],
           detector_wh: tuple[int, int], margin_px: float, source: str,
           selection: tuple[int, int | None, int]) -> tuple[metrics.Scores, int, int]:
    scale = (input_wh[0] / detector_wh[0], input_wh[1] / detector_wh[1])
    pred = track.predictions(scale)
    labelled, box, visible = table.lookup(pred.frame)
    if not labelled.any():
        first, last = int(table.frame[0]), int(table.frame[-1])
        raise truths.TruthError(f"{table.path} labels none of the evaluated frames of "
                                f"{source} (it labels frames {first}..{last}, 0-based)")
    keep = labelled
    sub = metrics.Predictions(pred.frame[keep], pred.blob_xywh_px[keep], pred.detected[keep],
                              pred.tracking[keep], pred.track_xy_px[keep])
    scores = metrics.score(sub, metrics.GroundTruth(box[keep], visible[keep]),
                           margin_px=margin_px)
    start, end, stride = selection
    wanted = table.frame[(table.frame >= start) & ((table.frame - start) % stride == 0)]
    if end is not None:
        wanted = wanted[wanted < end]
    unscored = int(np.count_nonzero(~np.isin(wanted, pred.frame)))
    return scores, int(np.count_nonzero(~labelled)), unscored
