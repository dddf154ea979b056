"""What `balloon view` knows and does, apart from HTTP: the latest camera frame and the
detector's view of it, the live numbers, and the page's two actions (samples from a
rectangle, fit).

The camera thread calls :meth:`ViewSession.on_frame` for every frame that arrives; the web
server's threads read snapshots (:meth:`status`, :meth:`frame_jpeg`, :meth:`scatter_png`) and
call the actions, which are the library functions the CLI calls:
:func:`balloon_cli.firmware.cells.write_cells` (``balloon sample --cells``) and
:func:`balloon_cli.colour.fit.fit_files` (``balloon fit``).
"""

from __future__ import annotations

import collections
import logging
import os
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from balloon_cli import profile as profiles
from balloon_cli.errors import BalloonError, SampleError
from balloon_cli.firmware.cells import CellsRecorder, Rect, open_recorder, write_cells
from balloon_cli.firmware.sample import ROW, SIDES
from balloon_cli.firmware.view import ViewFrame
from balloon_cli.view import render

log = logging.getLogger(__name__)

#: Sampling modes of a drag: where its cells go.
MODES = ("target", "background")
#: Frames of the block's cells the scatter keeps, and frames the FPS is measured over.
HISTORY_FRAMES = 30
FPS_FRAMES = 20
#: Taught samples the scatter shows (per mode).
TAUGHT_POINTS = 2000


@dataclass(frozen=True)
class SampleResult:
    """What one drag (or ``balloon sample --cells`` frame) wrote: rows, the CSV, the frame."""

    mode: str
    rows: int
    path: Path
    frame: int
    cells: tuple[tuple[int, int], ...]

    def to_dict(self) -> dict[str, Any]:
        return {"mode": self.mode, "rows": self.rows, "path": str(self.path),
                "frame": self.frame, "cells": [list(c) for c in self.cells]}


class ViewSession:
    """The state behind the page.

    Args:
        profile: ``--profile`` name or path (loaded if it exists; the fit writes into it), or
            None for the default profile (the fit then needs one).
        side: the sampling block drawn and measured (``left``, ``center``, ``right``).
        samples, background: the CSVs the drags append to (``.part`` until committed).

    Raises:
        SampleError: an invalid side; ProfileError: an unreadable profile.
    """

    def __init__(self, profile: str | None, *, side: str = "center",
                 samples: str | os.PathLike[str] = "samples-view.csv",
                 background: str | os.PathLike[str] = "background-view.csv") -> None:
        if side not in SIDES:
            raise SampleError(f"--side {side!r} is invalid", hint="use left, center or right")
        self.side = side
        self.profile_path = None if profile is None else profiles.resolve(profile,
                                                                          for_writing=True)
        self.csv = {"target": Path(samples), "background": Path(background)}
        self._lock = threading.RLock()
        self._recorders: dict[str, CellsRecorder] = {}
        self._taught: dict[str, collections.deque] = {m: collections.deque(maxlen=TAUGHT_POINTS)
                                                      for m in MODES}
        self._rows = {m: 0 for m in MODES}
        self._frame: ViewFrame | None = None
        self._bgr: np.ndarray | None = None
        self._result: Any = None
        self._blobs: list[tuple[Any, float]] = []
        self._times: collections.deque = collections.deque(maxlen=FPS_FRAMES)
        self._block_hist: collections.deque = collections.deque(maxlen=HISTORY_FRAMES)
        self.frames = 0
        self.message = ""
        self._load_profile()

    # ------------------------------------------------------------------ profile & detector

    def _load_profile(self) -> None:
        path = self.profile_path
        if path is not None and path.exists():
            self.profile = profiles.load(path)
        else:
            self.profile = profiles.Profile.new(path.stem if path is not None else "default")
        self.detector = None
        self._mask_blobs = None
        if self.profile.colour is not None:
            from balloon_cli.pipeline import Detector
            from balloon_cli.pipeline.measure import MaskBlobs

            self.detector = Detector(self.profile)
            self._mask_blobs = MaskBlobs(self.detector.params)
        self._result, self._blobs = None, []

    @property
    def block_cells(self) -> tuple[tuple[int, int], ...]:
        col = SIDES[self.side]
        return tuple((ROW + dr, col + dc) for dr in (-1, 0, 1) for dc in (-1, 0, 1))

    # ------------------------------------------------------------------ the camera thread

    def on_frame(self, frame: ViewFrame) -> None:
        """Take one frame from the camera: decode it and run the detector on it."""
        bgr = None
        if frame.jpeg is not None:
            bgr = cv2.imdecode(np.frombuffer(frame.jpeg, np.uint8), cv2.IMREAD_COLOR)
        with self._lock:
            result, blobs = None, []
            if self.detector is not None and bgr is not None:
                result = self.detector.step(bgr, frame.grid.frame)
                blobs = self._scored_blobs(result)
            self._frame, self._bgr, self._result, self._blobs = frame, bgr, result, blobs
            self._times.append((time.monotonic(), frame.grid.t_ms))
            self._block_hist.append([frame.grid.ab[r][c] for r, c in self.block_cells])
            self.frames += 1

    def _scored_blobs(self, result: Any) -> list[tuple[Any, float]]:
        from balloon_cli.pipeline.measure import blob_tuple
        from balloon_cli.pipeline.portable.blobs import blob_score

        params = self.detector.params
        point = result.track_xy
        return [(b, float(blob_score(blob_tuple(b), result.confidence_rows, point, params)))
                for b in self._mask_blobs(result.filled)]

    # ------------------------------------------------------------------ snapshots

    def status(self) -> dict[str, Any]:
        """The page's numbers: frame, FPS, lock, the block's live A/B, sample counts."""
        with self._lock:
            frame, result = self._frame, self._result
            times = list(self._times)
            fps = cam_fps = None
            if len(times) >= 2:
                dt = times[-1][0] - times[0][0]
                dms = times[-1][1] - times[0][1]
                fps = (len(times) - 1) / dt if dt > 0 else None
                cam_fps = (len(times) - 1) * 1000.0 / dms if dms > 0 else None
            block_ab = None
            if frame is not None:
                pairs = [frame.grid.ab[r][c] for r, c in self.block_cells]
                block_ab = [round(float(np.mean([p[0] for p in pairs])), 1),
                            round(float(np.mean([p[1] for p in pairs])), 1)]
            header = frame.header if frame is not None else None
            return {
                "frames": self.frames, "frame": None if frame is None else frame.grid.frame,
                "width": header.width if header else self.profile.camera.resolution_wh[0],
                "height": header.height if header else self.profile.camera.resolution_wh[1],
                "fps": None if fps is None else round(fps, 1),
                "camera_fps": None if cam_fps is None else round(cam_fps, 1),
                "locked": bool(result.tracking) if result is not None else None,
                "detected": bool(result.detected) if result is not None else None,
                "blobs": len(self._blobs),
                "score": None if result is None or result.blob is None
                else round(result.blob.score, 1),
                "side": self.side, "block_ab": block_ab,
                "profile": str(self.profile_path) if self.profile_path else None,
                "model": self.profile.colour is not None,
                "rows": dict(self._rows), "csv": {m: str(p) for m, p in self.csv.items()},
                "message": self.message, "zoom": render.ZOOM,
            }

    def frame_jpeg(self, overlays: tuple[str, ...]) -> bytes | None:
        """The latest frame with `overlays`, as JPEG bytes (None before the first frame)."""
        with self._lock:
            bgr, result, blobs, frame = self._bgr, self._result, list(self._blobs), self._frame
            detector = self.detector
        if bgr is None or frame is None:
            return None
        cell_wh = (1, 1) if detector is None else \
            (detector.params["cell_w"], detector.params["cell_h"])
        img = render.draw_frame(bgr, overlays, cell_wh=cell_wh, result=result, blobs=blobs,
                                block=self.block_cells, block_cell_wh=frame.header.cell_wh)
        return render.encode_jpeg(img)

    def scatter_png(self) -> bytes:
        """The A/B scatter of the latest frame's cells, the block's recent cells and the
        samples taught, over the profile's model."""
        with self._lock:
            frame = self._frame
            block = np.asarray(list(self._block_hist), dtype=np.float64).reshape(-1, 2)
            taught = [(m, np.asarray(list(self._taught[m]), dtype=np.float64).reshape(-1, 2))
                      for m in MODES]
            profile = self.profile
        cells = np.zeros((0, 2)) if frame is None else \
            np.asarray(frame.grid.ab, dtype=np.float64).reshape(-1, 2)
        threshold = profile.detector.threshold if profile.colour is not None else None
        title = f"profile {profile.name!r}" + ("" if profile.colour is not None
                                                else " (no colour model yet)")
        return render.scatter_png(cells, block, taught, profile.colour, threshold, title)

    # ------------------------------------------------------------------ actions

    def sample(self, rect: Rect, mode: str = "target") -> SampleResult:
        """Append the latest frame's cells inside `rect` (frame pixels) to the `mode` CSV,
        as ``balloon sample --cells X,Y,W,H`` does for each frame.

        Raises:
            SampleError: an unknown mode, no frame yet, no cell inside `rect`, a leftover
                ``.part`` or an unusable CSV; OutputError: a full disk.
        """
        if mode not in MODES:
            raise SampleError(f"mode {mode!r} is invalid", hint="use target or background")
        with self._lock:
            frame = self._frame
            if frame is None:
                raise SampleError("no frame from the camera yet", hint="wait for the picture")
            recorder = self._recorder(mode)
            cells = write_cells(recorder, frame, rect)
            rows = len(cells)
            self._rows[mode] += rows
            self._taught[mode].extend(frame.grid.ab[r][c] for r, c in cells)
            result = SampleResult(mode, rows, self.csv[mode], frame.grid.frame, cells)
            self.message = f"{rows} {mode} samples from frame {frame.grid.frame} added to " \
                           f"{self.csv[mode]}"
            return result

    def _recorder(self, mode: str) -> CellsRecorder:
        rec = self._recorders.get(mode)
        if rec is None or rec.closed:
            rec = self._recorders[mode] = open_recorder(self.csv[mode], append=True)
        return rec

    def commit(self) -> list[Path]:
        """Move the sample CSVs into place (their ``.part`` files); the next drag appends."""
        done = []
        with self._lock:
            for mode, rec in list(self._recorders.items()):
                if rec.closed:
                    continue
                try:
                    done.append(rec.finish(keep_empty=True))
                finally:
                    self._recorders.pop(mode, None)
        return done

    def fit(self) -> Any:
        """Commit the CSVs and run ``balloon fit TARGET.csv --background BG.csv --profile P``
        (:func:`~balloon_cli.colour.fit.fit_files`); the detector then uses the new model.

        Returns:
            The :class:`~balloon_cli.colour.fit.FitReport`.

        Raises:
            FitError: no --profile; and what :func:`fit_files` raises.
        """
        from balloon_cli.colour.fit import fit_files
        from balloon_cli.errors import FitError

        if self.profile_path is None:
            raise FitError("no profile to fit into", hint="start balloon view with "
                                                          "--profile NAME")
        with self._lock:
            self.commit()
            target, bg = self.csv["target"], self.csv["background"]
            if not target.exists():
                raise FitError(f"no target samples yet ({target} does not exist)",
                               hint="drag a rectangle over the balloon first")
            report = fit_files([target], background=[bg] if bg.exists() else [],
                               output=str(self.profile_path))
            self._load_profile()
            self.message = f"fitted {report.samples.n} samples into {report.profile_path}"
            return report

    def close(self) -> list[Path]:
        """Commit what the drags wrote (at the end of the session)."""
        return self.commit()

    def report_error(self, exc: BalloonError) -> None:
        self.message = str(exc)
        log.info("view: %s", exc)


def run_view(transport, session: ViewSession, *, stop: threading.Event | None = None,
             quality: int = 80, frames: int = 0) -> Any:
    """Stream the camera into `session` until the script ends, Ctrl-C, `stop` is set or the
    link drops; then commit the sample CSVs (nothing a drag wrote is lost).

    Returns:
        The :class:`~balloon_cli.firmware.view.StreamEnd` (``interrupted`` after Ctrl-C).
    """
    from balloon_cli.firmware.view import stream_view

    try:
        return stream_view(transport, session.profile, session.on_frame, quality=quality,
                           frames=frames, stop=stop)
    finally:
        session.close()
