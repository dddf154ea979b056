"""`balloon eval`: run the offline detector over a clip and summarise it (no ground truth).

Example:
    >>> report = evaluate("clip.mp4", "green", csv_path="out.csv")   # doctest: +SKIP
    >>> report.frames_tracking, report.lock_switches                  # doctest: +SKIP
    (412, 1)
"""

from __future__ import annotations

import array
import contextlib
import csv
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
from balloon_cli.fsio import atomic_writer
from balloon_cli.pipeline import Detector, FrameResult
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

    @property
    def resized(self) -> bool:
        """True when the input frames were resized to the profile's resolution."""
        return tuple(self.input_size_wh) != tuple(self.resolution_wh)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary."""
        return {
            "source": self.source, "profile": self.profile, "legacy": self.legacy,
            "resolution": list(self.resolution_wh), "input_size": list(self.input_size_wh),
            "resized": self.resized, "frames": self.frames,
            "frames_detected": self.frames_detected, "frames_tracking": self.frames_tracking,
            "lock_switches": self.lock_switches, "switch_distance": self.switch_distance,
            "jitter_median": self.jitter_median, "jitter_p95": self.jitter_p95,
            "seconds": self.seconds, "fps": self.fps, "csv": self.csv_path,
            "out": self.out_path,
        }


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


def evaluate(source: str | os.PathLike[str], profile: profiles.Profile | str | os.PathLike[str],
             *, start: int = 0, end: int | None = None, stride: int = 1,
             csv_path: str | os.PathLike[str] | None = None,
             out_path: str | os.PathLike[str] | None = None,
             progress: ProgressCallback | None = None,
             switch_distance: float | None = None, board: str = "nicla") -> EvalReport:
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

    Returns:
        The :class:`EvalReport`.

    Raises:
        VideoError: unreadable or empty input.
        ProfileError: missing profile, no colour model, grid that cannot divide the frame.
        OutputError: a file cannot be written.
    """
    prof = profile if isinstance(profile, profiles.Profile) else profiles.load_named(profile)
    detector = Detector(prof, board=board)
    src = open_source(source, start=start, end=end, stride=stride)
    params = detector.params
    dist = float(switch_distance) if switch_distance is not None else 2.0 * params["near_radius"]
    summary = _Summary(dist)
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
        for index, name, frame in src:
            result = detector.step(frame, index)
            summary.add(result)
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
    return EvalReport(
        source=str(source), profile=prof.name, legacy=prof.profile.legacy,
        resolution_wh=detector.resolution_wh, input_size_wh=src.size_wh,
        frames=summary.frames, frames_detected=summary.detected,
        frames_tracking=summary.tracking, lock_switches=summary.switches,
        switch_distance=dist, jitter_median=median, jitter_p95=p95,
        seconds=seconds, fps=summary.frames / seconds if seconds > 0 else 0.0,
        csv_path=str(Path(csv_path)) if csv_path is not None else None,
        out_path=str(Path(out_path)) if out_path is not None else None)
