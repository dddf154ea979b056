"""Writing a synthetic clip and its truth file, frame by frame.

Output is an mp4 (``cv2.VideoWriter``, fourcc ``mp4v``) or, when the path ends in ``/``
or is an existing directory, a lossless PNG sequence ``frame_0000.png``, ``frame_0001.png``, …

Truth CSV columns (one header line, then one row per frame):

=================  ============================================================
frame              0-based frame index
x, y, w, h         bounding box of the target's *visible* pixels: top-left corner
                   and size in pixels (0, 0, 0, 0 when not visible)
visible            1 if any part of the target is visible, 0 when it is fully
                   occluded or out of frame
cx, cy             centre of the whole balloon in pixels (pixel centres at integer
                   coordinates), also when hidden; may lie outside the frame
occluded_fraction  share of the whole balloon's area not visible: hidden by
                   objects in front of it or cut off by the frame edge (0..1)
=================  ============================================================

Writes are atomic-ish: the video and the CSV are written under temporary names in their
own directories and renamed at the end; PNG frames are written into a hidden temporary
folder inside the target directory and moved into place at the end (stale
``frame_*.png`` beyond the new length are removed). A failure leaves no partial clip
under the final names.
"""

from __future__ import annotations

import contextlib
import os
import re
import shutil
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2

from balloon_cli.errors import OutputError, VideoError
from balloon_cli.fsio import atomic_writer
from balloon_cli.synth.render import Renderer, Truth
from balloon_cli.synth.scene import Scene, SceneError
from balloon_cli.video import commit_video

TRUTH_COLUMNS = ("frame", "x", "y", "w", "h", "visible", "cx", "cy", "occluded_fraction")
FOURCC = "mp4v"
MAX_FRAMES = 1_000_000
_FRAME_NAME = "frame_{:04d}.png"
_FRAME_RE = re.compile(r"frame_(\d{4,})\.png")

ProgressCallback = Callable[[int, int], None]
"""Called as ``progress(done, total)`` after each frame is written."""


@dataclass(frozen=True)
class SynthReport:
    """What :func:`write_clip` wrote.

    Attributes:
        output: the mp4 file or the PNG directory.
        truth: the truth CSV.
        kind: ``"mp4"`` or ``"png"``.
        scene: the scene that was rendered.
        frames: number of frames written.
        resolution_wh: (width, height) in pixels.
        visible_frames: frames where some of the target is visible.
        occluded_frames: visible frames where part of it is hidden (occluded_fraction > 0).
        hidden_frames: frames where it is not visible at all.
        seconds: wall time spent rendering and writing.
    """

    output: Path
    truth: Path
    kind: str
    scene: Scene
    frames: int
    resolution_wh: tuple[int, int]
    visible_frames: int
    occluded_frames: int
    hidden_frames: int
    seconds: float

    @property
    def ms_per_frame(self) -> float:
        return 1000.0 * self.seconds / self.frames if self.frames else 0.0

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-able values."""
        return {"output": str(self.output), "truth": str(self.truth), "kind": self.kind,
                "scene": self.scene.name, "seed": self.scene.seed, "frames": self.frames,
                "fps": self.scene.fps, "resolution_wh": list(self.resolution_wh),
                "visible_frames": self.visible_frames,
                "occluded_frames": self.occluded_frames,
                "hidden_frames": self.hidden_frames, "seconds": round(self.seconds, 3),
                "ms_per_frame": round(self.ms_per_frame, 3),
                "parameters": self.scene.to_dict()}


def is_sequence_path(path: str | os.PathLike[str]) -> bool:
    """True when `path` names a PNG-sequence directory: it ends in a separator or is a
    directory already."""
    text = os.fspath(path)
    return text.endswith(("/", os.sep)) or Path(text).is_dir()


def default_truth_path(path: str | os.PathLike[str]) -> Path:
    """The truth CSV beside an output: ``clip.mp4`` → ``clip.csv``, ``frames/`` → ``frames.csv``."""
    if is_sequence_path(path):
        folder = Path(os.fspath(path).rstrip("/" + os.sep) or ".").resolve()
        return folder.parent / f"{folder.name}.csv"
    return Path(path).with_suffix(".csv")


def truth_row(t: Truth) -> str:
    """One CSV line (without newline) in :data:`TRUTH_COLUMNS` order."""
    return (f"{t.frame},{t.x},{t.y},{t.w},{t.h},{t.visible},{t.cx:.3f},{t.cy:.3f},"
            f"{t.occluded_fraction:.4f}")


def write_clip(path: str | os.PathLike[str], truth_path: str | os.PathLike[str] | None,
               scene: Scene, frames: int = 300,
               progress: ProgressCallback | None = None) -> SynthReport:
    """Render `frames` frames of `scene` into an mp4 or a PNG sequence, plus the truth CSV.

    Frames are rendered and written one at a time, so memory does not depend on `frames`.

    Args:
        path: ``something.mp4``, or a directory (ending in ``/`` or existing) for PNGs.
        truth_path: the truth CSV; None puts it beside the output (:func:`default_truth_path`).
        scene: what to render (see :mod:`balloon_cli.synth.scene`).
        frames: clip length.
        progress: optional ``progress(done, total)`` callback.

    Returns:
        A :class:`SynthReport`.

    Raises:
        SceneError: `frames` is out of range.
        OutputError: a file or directory cannot be written.
        VideoError: the video encoder cannot be opened or fails.

    Example:
        >>> from balloon_cli.synth import get_scene, write_clip
        >>> scene = get_scene("crossing", seed=7)
        >>> report = write_clip("clip.mp4", "clip.csv", scene, 300)  # doctest: +SKIP
    """
    if not isinstance(frames, int) or not 1 <= frames <= MAX_FRAMES:
        raise SceneError(f"frames must be an integer 1..{MAX_FRAMES}, got {frames!r}")
    sequence = is_sequence_path(path)
    output = Path(os.fspath(path).rstrip("/" + os.sep) or ".") if sequence else Path(path)
    if not sequence and output.suffix.lower() != ".mp4":
        kind = repr(output.suffix) if output.suffix else "(no suffix)"
        raise OutputError(f"cannot write {output}: unsupported video type {kind}",
                          "use a .mp4 file, or a directory ending in / for PNG frames")
    truth = Path(truth_path) if truth_path is not None else default_truth_path(path)
    if truth.resolve() == output.resolve():
        raise OutputError(f"the truth file {truth} would overwrite the clip",
                          "give --truth a different name")
    renderer = Renderer(scene, frames)
    counts = [0, 0, 0]
    started = time.perf_counter()
    with atomic_writer(truth, "w") as csv:
        csv.write(",".join(TRUTH_COLUMNS) + "\n")
        sink = _PngSink(output) if sequence else _Mp4Sink(output, scene)
        with sink:
            for i in range(frames):
                frame_bgr, t = renderer.render(i)
                sink.write(i, frame_bgr)
                csv.write(truth_row(t) + "\n")
                counts[0] += t.visible
                counts[1] += int(t.visible and t.occluded_fraction > 0)
                counts[2] += 1 - t.visible
                if progress is not None:
                    progress(i + 1, frames)
            sink.commit(frames)
    return SynthReport(output, truth, "png" if sequence else "mp4", scene, frames,
                       scene.resolution_wh, counts[0], counts[1], counts[2],
                       time.perf_counter() - started)


class _Mp4Sink:
    """An mp4 written under a temporary name beside `path`, renamed by :meth:`commit`."""

    def __init__(self, path: Path, scene: Scene) -> None:
        self.path = path
        self.scene = scene
        self.tmp: Path | None = None
        self.writer: cv2.VideoWriter | None = None

    def __enter__(self) -> _Mp4Sink:
        directory = self.path.parent
        try:
            directory.mkdir(parents=True, exist_ok=True)
            fd, name = tempfile.mkstemp(prefix=f".{self.path.stem}.", suffix=".tmp.mp4",
                                        dir=directory)
            os.close(fd)
        except OSError as exc:
            raise OutputError(f"cannot write {self.path}: {exc.strerror or exc}") from None
        self.tmp = Path(name)
        w, h = self.scene.resolution_wh
        self.writer = cv2.VideoWriter(name, cv2.VideoWriter_fourcc(*FOURCC), self.scene.fps,
                                      (w, h), True)
        if not self.writer.isOpened():
            self._discard()
            raise VideoError(f"cannot open a video writer for {self.path} ({FOURCC})",
                             "this OpenCV build may lack FFmpeg; write PNG frames with -o DIR/")
        return self

    def write(self, i: int, frame_bgr) -> None:
        assert self.writer is not None
        self.writer.write(frame_bgr)

    def commit(self, frames: int) -> None:
        assert self.writer is not None and self.tmp is not None
        self.writer.release()
        self.writer = None
        tmp, self.tmp = self.tmp, None
        commit_video(tmp, self.path, frames, hint="free some disk space, or write PNG frames "
                                                  "with -o DIR/")

    def _discard(self) -> None:
        if self.writer is not None:
            self.writer.release()
            self.writer = None
        if self.tmp is not None:
            with contextlib.suppress(OSError):
                self.tmp.unlink()
            self.tmp = None

    def __exit__(self, *exc: object) -> None:
        self._discard()


class _PngSink:
    """PNG frames written into a hidden folder inside `directory`, moved in by :meth:`commit`."""

    def __init__(self, directory: Path) -> None:
        self.directory = directory
        self.tmp: Path | None = None
        self.created = False

    def __enter__(self) -> _PngSink:
        try:
            self.created = not self.directory.exists()
            self.directory.mkdir(parents=True, exist_ok=True)
            self.tmp = Path(tempfile.mkdtemp(prefix=".synth-", suffix=".tmp",
                                             dir=self.directory))
        except OSError as exc:
            raise OutputError(f"cannot write {self.directory}/: {exc.strerror or exc}") from None
        return self

    def write(self, i: int, frame_bgr) -> None:
        assert self.tmp is not None
        name = self.tmp / _FRAME_NAME.format(i)
        try:
            ok = cv2.imwrite(str(name), frame_bgr, [cv2.IMWRITE_PNG_COMPRESSION, 1])
        except cv2.error as exc:
            raise OutputError(f"cannot write {name}: {exc}") from None
        if not ok:
            raise OutputError(f"cannot write {self.directory / name.name}")

    def commit(self, frames: int) -> None:
        assert self.tmp is not None
        try:
            for i in range(frames):
                name = _FRAME_NAME.format(i)
                os.replace(self.tmp / name, self.directory / name)
            for old in self.directory.iterdir():
                match = _FRAME_RE.fullmatch(old.name)
                if match and int(match.group(1)) >= frames:
                    old.unlink()  # a stale frame from a longer clip
        except OSError as exc:
            raise OutputError(f"cannot write {self.directory}/: {exc.strerror or exc}") from None
        self.created = False

    def __exit__(self, *exc: object) -> None:
        if self.tmp is not None:
            shutil.rmtree(self.tmp, ignore_errors=True)
            self.tmp = None
        if self.created:  # failed before anything was moved in: leave no empty directory
            with contextlib.suppress(OSError):
                self.directory.rmdir()
