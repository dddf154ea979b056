"""`balloon eval`: run the offline detector over a clip, summarise it, and score it when a
ground-truth file is given.

Without truth the report counts detections, lock time, lock switches and jitter. With
``truth=`` every labelled frame is scored (:mod:`balloon_cli.scoring.metrics`); the scores are in
the truth file's pixels: when the input is resized to the profile's resolution, the
predictions are scaled back to the input size (point ``p`` -> ``(p + 0.5) * s - 0.5``, box
``b`` -> ``b * s``). ``compare_legacy=True`` runs the clip a second time with the profile's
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
from balloon_cli.fsio import atomic_write_bytes, atomic_writer
from balloon_cli.pipeline import Detector, FrameResult
from balloon_cli.scoring import metrics
from balloon_cli.truth import formats as truths
from balloon_cli.video import AnnotatedWriter, draw_overlays, open_source

#: Columns of the per-frame CSV.
CSV_COLUMNS = ("frame", "file", "detected", "blob_x", "blob_y", "blob_w", "blob_h", "blob_cx",
               "blob_cy", "score", "tracking", "track_x", "track_y", "radius")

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
        switch_distance: that distance in pixels.
        jitter_median, jitter_p95: median and 95th percentile of the track's step (pixels)
            between consecutive tracking frames, switches excluded (None if no step).
        seconds: wall time of the loop (decode + detect + writing).
        fps: frames / seconds.
        csv_path, out_path: files written, or None.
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

    @property
    def resized(self) -> bool:
        """True when the input frames were resized to the profile's resolution."""
        return tuple(self.input_size_wh) != tuple(self.resolution_wh)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary; ``scores``, ``truth``, ``compare`` and ``plots`` only when
        they apply."""
        d: dict[str, Any] = {
            "source": self.source, "profile": self.profile, "target": self.target,
            "legacy": self.legacy, "resolution": list(self.resolution_wh), "input_size": list(self.input_size_wh),
            "resized": self.resized, "frames": self.frames,
            "frames_detected": self.frames_detected, "frames_tracking": self.frames_tracking,
            "lock_switches": self.lock_switches, "switch_distance": self.switch_distance,
            "jitter_median": self.jitter_median, "jitter_p95": self.jitter_p95,
            "seconds": self.seconds, "fps": self.fps, "compiled": self.compiled,
            "float32": self.float32, "frames_declared": self.frames_declared,
            "csv": self.csv_path,
            "out": self.out_path,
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


def csv_row(result: FrameResult, name: str | None) -> list[str]:
    """The CSV cells of one frame (empty cells for what does not apply)."""
    b = result.blob
    blob = [str(b.x), str(b.y), str(b.w), str(b.h), str(b.cx), str(b.cy), f"{b.score:.3f}"] \
        if b is not None else [""] * 7
    return [str(result.index), name or "", str(int(result.detected)), *blob,
            str(int(result.tracking)), _num(result.track_x), _num(result.track_y),
            _num(result.radius)]


class _Summary:
    """Running counts; memory is 4 bytes per tracked frame (the jitter steps)."""

    def __init__(self, switch_distance: float) -> None:
        self.switch_distance = switch_distance
        self.frames = self.detected = self.tracking = self.switches = 0
        self.steps = array.array("f")
        self._last: tuple[float, float] | None = None

    def add(self, r: FrameResult) -> None:
        self.frames += 1
        self.detected += r.detected
        xy = r.track_xy if r.tracking else None
        if xy is None:
            self._last = None
            return
        self.tracking += 1
        if self._last is not None:
            step = math.hypot(xy[0] - self._last[0], xy[1] - self._last[1])
            if step > self.switch_distance:
                self.switches += 1
            else:
                self.steps.append(step)
        self._last = (float(xy[0]), float(xy[1]))

    def jitter(self) -> tuple[float | None, float | None]:
        if not self.steps:
            return None, None
        s = np.frombuffer(self.steps, dtype=np.float32).astype(np.float64)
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


#: File names written by ``plot_dir``.
PLOT_FILES = ("error.png", "trajectory.png", "precision.png", "success.png")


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
             float32: bool = False, target: str | None = None) -> EvalReport:
    """Run the detector over every selected frame of `source`.

    Args:
        source: a video, image sequence pattern, directory or glob (see
            :func:`balloon_cli.video.open_source`).
        profile: a :class:`~balloon_cli.profile.Profile`, or a name/path for
            :func:`balloon_cli.profile.load_named`.
        start, end, stride: frame selection (0-based, end exclusive).
        csv_path: write one CSV row per frame (atomically) if given.
        out_path: write an annotated mp4 if given.
        progress: called as ``progress(done, total)`` after each frame; ``total``
            is None when the source's length is unknown.
        switch_distance: pixels a step must exceed to count as a lock switch
            (default: twice the profile's ``near_radius``).
        board: LAB variant (``"nicla"``).
        truth: a ground-truth file (see :func:`balloon_cli.truth.formats.load`) or a loaded table;
            the report then carries ``scores``.
        truth_id, truth_label: which target in the truth file.
        margin_px: the on-target margin (truth pixels), see :mod:`balloon_cli.scoring.metrics`.
        compare_legacy: also run :func:`legacy_profile` of the profile (no CSV or video for
            it); progress then counts both runs.
        plot_dir: write :data:`PLOT_FILES` there (needs `truth`); both runs are drawn when
            comparing.
        float32: decide in single precision as the camera's MicroPython does
            (:mod:`balloon_cli.pipeline.float32`; pure Python, slower).
        target: the colour target to look for, of a profile with several (default: its
            active one).

    Returns:
        The :class:`EvalReport`.

    Raises:
        VideoError: unreadable or empty input.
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
    if plot_dir is not None and table is None:
        raise truths.TruthError("--plot draws scores: it needs --truth FILE")
    if not compare_legacy:
        report = _run(source, prof, table, start=start, end=end, stride=stride,
                      csv_path=csv_path, out_path=out_path, progress=progress,
                      switch_distance=switch_distance, board=board, margin_px=margin_px,
                      float32=float32)
        runs = {"default": report}
    else:
        def part(k: int) -> ProgressCallback | None:
            if progress is None:
                return None
            return lambda done, total: progress(
                done + k * (total or 0), 2 * total if total is not None else None)

        first = _run(source, prof, table, start=start, end=end, stride=stride,
                     csv_path=csv_path, out_path=out_path, progress=part(0),
                     switch_distance=switch_distance, board=board, margin_px=margin_px,
                      float32=float32)
        second = _run(source, legacy_profile(prof), table, start=start, end=end, stride=stride,
                      csv_path=None, out_path=None, progress=part(1),
                      switch_distance=switch_distance, board=board, margin_px=margin_px,
                      float32=float32)
        report = dataclasses.replace(first, compare=second)
        runs = {"default": first, "legacy": second}
    if plot_dir is not None:
        report = dataclasses.replace(report, plot_paths=write_plots(plot_dir, runs))
    return report


def write_plots(directory: str | os.PathLike[str],
                runs: dict[str, EvalReport]) -> tuple[str, ...]:
    """Write :data:`PLOT_FILES` for the scored `runs` (label -> report) into `directory`.

    Returns:
        The paths written.
    """
    from balloon_cli.scoring import plots

    scored = {k: r.scores for k, r in runs.items() if r.scores is not None}
    if not scored:
        return ()
    first = next(iter(runs.values()))
    title = f"{Path(first.source).name}, profile {first.profile}"
    pngs = (plots.error_png(scored, title=title),
            plots.trajectory_png(scored, first.input_size_wh, title=title),
            plots.precision_png(scored, title=title),
            plots.success_png(scored, title=title))
    out = []
    for name, png in zip(PLOT_FILES, pngs):
        path = Path(directory) / name
        atomic_write_bytes(path, png)
        out.append(str(path))
    return tuple(out)


def _run(source: str | os.PathLike[str], prof: profiles.Profile,
         table: truths.TruthTable | None, *, start: int, end: int | None, stride: int,
         csv_path: str | os.PathLike[str] | None, out_path: str | os.PathLike[str] | None,
         progress: ProgressCallback | None, switch_distance: float | None, board: str,
         margin_px: float, float32: bool = False) -> EvalReport:
    detector = Detector(prof, board=board, float32=float32)
    src = open_source(source, start=start, end=end, stride=stride)
    params = detector.params
    dist = float(switch_distance) if switch_distance is not None else 2.0 * params["near_radius"]
    summary = _Summary(dist)
    track = _Track() if table is not None else None
    if table is not None and table.image_size_wh is not None \
            and tuple(table.image_size_wh) != tuple(src.size_wh):
        tw, th = table.image_size_wh
        iw, ih = src.size_wh
        raise truths.TruthError(f"{table.path}: the boxes are for {tw}x{th} images, but "
                                f"{source} is {iw}x{ih}")
    total = src.selected_count
    with contextlib.ExitStack() as stack:
        writer: Any = None
        if csv_path is not None:
            handle: IO[str] = stack.enter_context(atomic_writer(csv_path, "w"))
            writer = csv.writer(handle, lineterminator="\n")
            writer.writerow(CSV_COLUMNS)
        video = None
        if out_path is not None:
            video = stack.enter_context(
                AnnotatedWriter(out_path, detector.resolution_wh, src.fps or 10.0))
        t0 = time.perf_counter()
        for index, name, frame, measured in _read_ahead(src):
            result = detector.step(frame, index, measured=measured)
            summary.add(result)
            if track is not None:
                track.add(result)
            if writer is not None:
                writer.writerow(csv_row(result, name))
            if video is not None:
                if result.resized_from is not None:
                    frame = cv2.resize(frame, detector.resolution_wh,
                                       interpolation=cv2.INTER_AREA)
                video.write(draw_overlays(frame, result, params))
            if progress is not None:
                progress(summary.frames, total)
        seconds = time.perf_counter() - t0
    median, p95 = summary.jitter()
    scores, unlabelled, unscored = None, 0, 0
    if table is not None and track is not None:
        scores, unlabelled, unscored = _score(track, table, src.size_wh,
                                              detector.resolution_wh, margin_px, str(source),
                                              (start, end, stride))
    return EvalReport(
        source=str(source), profile=prof.name, target=prof.active_name,
        legacy=prof.profile.legacy, resolution_wh=detector.resolution_wh, input_size_wh=src.size_wh,
        frames=summary.frames, frames_detected=summary.detected,
        frames_tracking=summary.tracking, lock_switches=summary.switches,
        switch_distance=dist, jitter_median=median, jitter_p95=p95,
        seconds=seconds, fps=summary.frames / seconds if seconds > 0 else 0.0,
        compiled=detector.compiled, float32=detector.float32,
        csv_path=str(Path(csv_path)) if csv_path is not None else None,
        out_path=str(Path(out_path)) if out_path is not None else None,
        scores=scores, truth=table, frames_unlabelled=unlabelled,
        frames_declared=total, truth_unscored=unscored)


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
