"""Frame sources and sinks: videos, image sequences, and the annotated-video writer
(H.264 when this OpenCV build can write it, else mp4v: :func:`choose_codec`).

A source is any file OpenCV decodes as a video (mp4, avi, mkv, ...), a printf-style
image sequence (``clip/image_%04d.jpg``), a directory of images, a glob
(``clip/*.png``) or a single image. Image lists are sorted naturally
(``image_9`` before ``image_10``); gaps in the numbering are fine. Frames are read
lazily, one at a time, so memory does not grow with the clip's length.

Example:
    >>> src = open_source("clip.mp4", start=10, stride=2)      # doctest: +SKIP
    >>> for index, name, frame_bgr in src:                     # doctest: +SKIP
    ...     ...
"""

from __future__ import annotations

import contextlib
import glob as globmod
import os
import queue
import re
import sys
import sysconfig
import threading
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from balloon_cli.errors import OutputError, VideoError

# FFmpeg's own log lines ("moov atom not found") would precede our one-line error;
# OpenCV reads this when its FFmpeg backend first opens a file. A user's setting wins.
os.environ.setdefault("OPENCV_FFMPEG_LOGLEVEL", "-8")

#: File suffixes taken as still images (everything else is opened as a video).
IMAGE_SUFFIXES = frozenset({".jpg", ".jpeg", ".png", ".bmp", ".tif", ".tiff", ".ppm", ".pgm",
                            ".webp"})

_PRINTF = re.compile(r"%(0?)(\d*)d")


def _natural_key(path: str) -> list[Any]:
    return [int(t) if t.isdigit() else t.lower() for t in re.split(r"(\d+)", path)]


def _check_range(start: int, end: int | None, stride: int) -> None:
    if start < 0:
        raise VideoError(f"--start must be >= 0, got {start}")
    if end is not None and end <= start:
        raise VideoError(f"--end ({end}) must be greater than --start ({start})")
    if stride < 1:
        raise VideoError(f"--stride must be >= 1, got {stride}")


def _printf_files(pattern: str) -> list[str]:
    directory, name = os.path.split(pattern)
    parts = _PRINTF.split(name)
    if len(parts) != 4:
        raise VideoError(f"image sequence pattern {pattern!r} must hold exactly one %d "
                         f"(e.g. image_%04d.jpg)")
    head, zero, width, tail = parts
    digits = r"\d+" if not width else (r"\d{%s}" % width if zero else r"\s*\d+")
    rx = re.compile(re.escape(head) + "(" + digits + ")" + re.escape(tail) + r"\Z")
    d = directory or "."
    try:
        names = os.listdir(d)
    except OSError as exc:
        raise VideoError(f"cannot list {d}: {exc.strerror or exc}") from None
    hits = sorted(((int(m.group(1)), n) for n in names if (m := rx.match(n))))
    return [os.path.join(directory, n) for _, n in hits]


def _is_images_path(text: str) -> bool:
    return bool(_PRINTF.search(os.path.basename(text))) or globmod.has_magic(text) \
        or Path(text).is_dir() or Path(text).suffix.lower() in IMAGE_SUFFIXES


@dataclass(frozen=True)
class FrameSource:
    """A lazily read sequence of frames; iterate it for ``(index, name, frame_bgr)``.

    ``index`` is the frame's position in the whole source (0-based, before
    start/stride), ``name`` the image file's name (None for videos) and
    ``frame_bgr`` an (H, W, 3) uint8 BGR array. Each iteration reads the source anew.

    Attributes:
        path: what was opened.
        kind: ``"video"`` or ``"images"``.
        files: the image files (empty for a video).
        frame_count: frames in the source (a video's container estimate; may be None).
        fps: a video's frame rate (None for images or if unknown).
        size_wh: (width, height) of the first frame.
        start, end, stride: the selection; ``end`` exclusive, None = to the end.
    """

    path: str
    kind: str
    files: tuple[str, ...]
    frame_count: int | None
    fps: float | None
    size_wh: tuple[int, int]
    start: int = 0
    end: int | None = None
    stride: int = 1
    #: open_source's single-threaded capture, positioned after the first selected frame,
    #: with that frame: the first single-threaded iteration continues from it instead
    #: of opening and decoding the file again (~1 ms, a few % of a short ``eval``).
    _opened: list[tuple[Any, NDArray[np.uint8]]] = field(
        default_factory=list, compare=False, repr=False)

    @property
    def selected_count(self) -> int | None:
        """How many frames the selection will yield (None when the length is unknown)."""
        if self.frame_count is None:
            return None
        stop = self.frame_count if self.end is None else min(self.end, self.frame_count)
        return max(0, (stop - self.start + self.stride - 1) // self.stride)

    def __iter__(self) -> Iterator[tuple[int, str | None, NDArray[np.uint8]]]:
        if self.kind == "images":
            return self._iter_images()
        return self._iter_video()

    def read_ahead(self, depth: int = 8, prepare: Callable[[NDArray[np.uint8]], Any] | None = None,
                   *, prepare_thread: bool = True, batch: int = 1
                   ) -> Iterator[tuple[int, str | None, NDArray[np.uint8], Any]]:
        """Iterate ``(index, name, frame, prepare(frame))``, decoding up to `depth` frames
        ahead in one thread and running `prepare` up to `depth` frames ahead in another
        (the last item is None without `prepare`). With ``prepare_thread=False``,
        `prepare` runs in the decoding thread (cheaper when it is light: one hand-off less).

        OpenCV decodes and resizes without holding the GIL, so decoding, `prepare` (e.g.
        the detector's per-pixel :meth:`~balloon_cli.pipeline.Detector.measure`) and the
        caller's work on earlier frames overlap (``balloon eval``). The decoder runs
        single-threaded. An error of the decoder or of `prepare` is raised here, at the
        frame it happened; leaving the loop early stops the threads and releases the
        file. Frames go from one thread to the next in lists of up to `batch` (fewer
        hand-offs, each of which wakes a thread). Memory: at most 2 * `depth` + 3 * `batch`
        frames in flight (a video's decoded frames are reused once released).
        """
        stop = threading.Event()

        def decode() -> Iterator[tuple[int, str | None, NDArray[np.uint8]]]:
            return self._iter(decode_threads=1)

        def prepared(items: Any) -> Iterator[tuple[int, str | None, NDArray[np.uint8], Any]]:
            return ((i, n, f, prepare(f) if prepare is not None else None) for i, n, f in items)

        batch = max(1, batch)
        slots = max(1, depth // batch)
        decoded: queue.Queue[Any] = queue.Queue(maxsize=slots)
        if prepare is None or not prepare_thread:
            stages = [(lambda: prepared(decode()), decoded)]
        else:
            ready: queue.Queue[Any] = queue.Queue(maxsize=slots)
            stages = [(decode, decoded), (lambda: prepared(_drain(decoded, stop)), ready)]
        last = stages[-1][1]
        threads = [threading.Thread(target=_pump, args=(items, out, stop, batch),
                                    name="balloon-read-ahead", daemon=True)
                   for items, out in stages]
        for t in threads:
            t.start()
        try:
            yield from _drain(last, stop)
        finally:
            stop.set()
            for t in threads:
                while t.is_alive():  # unblock a stage waiting on a full queue
                    for _, q in stages:
                        try:
                            q.get_nowait()
                        except queue.Empty:
                            pass
                    t.join(timeout=0.05)

    def _iter(self, decode_threads: int | None = None
              ) -> Iterator[tuple[int, str | None, NDArray[np.uint8]]]:
        if self.kind == "images":
            return self._iter_images()
        return self._iter_video(decode_threads)

    def _wanted(self, index: int) -> bool:
        return index >= self.start and (index - self.start) % self.stride == 0

    def _iter_images(self) -> Iterator[tuple[int, str | None, NDArray[np.uint8]]]:
        stop = len(self.files) if self.end is None else min(self.end, len(self.files))
        for index in range(self.start, stop, self.stride):
            path = self.files[index]
            yield index, os.path.basename(path), _read_image(path)

    def _iter_video(self, decode_threads: int | None = None
                    ) -> Iterator[tuple[int, str | None, NDArray[np.uint8]]]:
        # Frames handed out before, to decode into again once nobody else holds them: a
        # new 230 kB array for every frame costs page faults (eval: ~15% of its time).
        pool: list[NDArray[np.uint8]] = []
        # open_source's capture stands after the first selected frame, which it decoded.
        opened = self._take_opened(decode_threads)
        cap, first = opened if opened is not None else \
            (_open_capture(self.path, decode_threads), None)
        del opened
        try:
            index = self.start if first is not None else 0
            while self.end is None or index < self.end:
                if not self._wanted(index):
                    if not cap.grab():  # skip without converting the frame
                        return
                    index += 1
                    continue
                if first is not None:
                    frame, buf, first = first, None, None
                else:
                    buf = _unheld(pool)
                    ok, frame = cap.read(buf)
                    if not ok or frame is None:
                        return
                if frame is not buf and len(pool) < _POOL_SIZE:
                    pool.append(frame)
                del buf
                out = _bgr(frame)
                del frame
                yield index, None, out
                del out
                index += 1
        finally:
            cap.release()

    def _take_opened(self, decode_threads: int | None
                     ) -> tuple[Any, NDArray[np.uint8]] | None:
        """open_source's capture and first frame, once, for a single-threaded decode
        (any other iteration releases it and opens its own)."""
        try:
            opened = self._opened.pop()
        except IndexError:
            return None
        if decode_threads == 1:
            return opened
        opened[0].release()
        return None


#: Most decoded frames kept for reuse (more than read-ahead keeps in flight).
_POOL_SIZE = 32
#: Reuse relies on sys.getrefcount counting every holder: true of CPython with the GIL up
#: to 3.13; later versions may borrow references it does not count, so they never reuse.
_POOLING = (sys.implementation.name == "cpython" and sys.version_info < (3, 14)
            and not sysconfig.get_config_var("Py_GIL_DISABLED"))


def _unheld(pool: list[NDArray[np.uint8]]) -> NDArray[np.uint8] | None:
    """A frame of `pool` that nothing outside it refers to (so nothing can see it being
    overwritten), or None. Views, memoryviews and queued items all hold a reference."""
    if not _POOLING:
        return None
    for frame in pool:
        # References: the pool's, this loop's and getrefcount's own argument.
        if sys.getrefcount(frame) <= 3:
            return frame
    return None


def _bgr(frame: NDArray[np.uint8]) -> NDArray[np.uint8]:
    if frame.ndim == 2:
        return cv2.cvtColor(frame, cv2.COLOR_GRAY2BGR)
    if frame.shape[2] == 4:
        return cv2.cvtColor(frame, cv2.COLOR_BGRA2BGR)
    return frame


def _read_image(path: str) -> NDArray[np.uint8]:
    frame = cv2.imread(path, cv2.IMREAD_COLOR)
    if frame is None:
        raise VideoError(f"cannot decode image {path}",
                         hint="is it a complete JPEG/PNG/BMP file?")
    return frame


class _Failure:
    def __init__(self, exc: BaseException) -> None:
        self.exc = exc


_DONE = object()


def _put(q: queue.Queue[Any], item: Any, stop: threading.Event) -> bool:
    """Put `item`, waiting for room unless `stop` is set (then False)."""
    while not stop.is_set():
        try:
            q.put(item, timeout=0.1)
            return True
        except queue.Full:
            continue
    return False


def _pump(items: Callable[[], Any], out: queue.Queue[Any], stop: threading.Event,
          batch: int = 1) -> None:
    """A read-ahead stage: every item of ``items()`` into `out`, in lists of up to
    `batch` (the first item alone, so that the consumer can start at once), then the end
    mark; an exception goes into `out` too (after the items before it), to be raised by
    the consumer."""
    pending: list[Any] = []
    first = True
    try:
        for item in items():
            pending.append(item)
            if len(pending) >= batch or first:
                if not _put(out, pending, stop):
                    return
                pending = []
                first = False
        if pending and not _put(out, pending, stop):
            return
        _put(out, _DONE, stop)
    except BaseException as exc:
        if pending and not _put(out, pending, stop):
            return
        _put(out, _Failure(exc), stop)


def _drain(q: queue.Queue[Any], stop: threading.Event) -> Iterator[Any]:
    """The items a stage put into `q` (in lists), until its end mark; raises what it
    failed with. Ends quietly when `stop` is set."""
    while True:
        try:
            item = q.get(timeout=0.1)
        except queue.Empty:
            if stop.is_set():
                return
            continue
        if item is _DONE:
            return
        if isinstance(item, _Failure):
            raise item.exc
        yield from item


def _open_capture(path: str, threads: int | None = None) -> cv2.VideoCapture:
    if threads is None:
        cap = cv2.VideoCapture(path)
    else:
        cap = cv2.VideoCapture(path, cv2.CAP_ANY, [cv2.CAP_PROP_N_THREADS, int(threads)])
    if not cap.isOpened():
        cap.release()
        raise VideoError(f"cannot read video {path}: OpenCV cannot decode it",
                         hint="convert it with: ffmpeg -i IN -c:v libx264 OUT.mp4")
    return cap


def open_source(path: str | os.PathLike[str], *, start: int = 0, end: int | None = None,
                stride: int = 1) -> FrameSource:
    """Open a video, an image sequence, a directory or a glob of images.

    The first selected frame is read once to check that the source is readable.

    Args:
        path: the source (see the module docstring for the forms).
        start: first frame index (0-based).
        end: stop before this frame index (None: to the end).
        stride: take every stride-th frame from start.

    Returns:
        A :class:`FrameSource` to iterate.

    Raises:
        VideoError: missing, unreadable or empty input, or no frame in the selection.
    """
    _check_range(start, end, stride)
    text = os.fspath(path)
    if _is_images_path(text):
        p = Path(text)
        if _PRINTF.search(p.name):
            files = _printf_files(text)
            what = f"no images match the sequence {text}"
        elif globmod.has_magic(text):
            files = sorted(globmod.glob(text), key=_natural_key)
            files = [f for f in files if Path(f).suffix.lower() in IMAGE_SUFFIXES]
            what = f"no images match {text}"
        elif p.is_dir():
            files = sorted((str(f) for f in p.iterdir()
                            if f.is_file() and f.suffix.lower() in IMAGE_SUFFIXES),
                           key=_natural_key)
            what = f"directory {text} holds no images ({', '.join(sorted(IMAGE_SUFFIXES))})"
        elif p.is_file():
            files = [text]
            what = ""
        else:
            raise VideoError(f"{text}: no such file or directory")
        if not files:
            raise VideoError(what)
        if start >= len(files):
            raise VideoError(f"no frames selected: --start {start} is past the last frame "
                             f"({len(files)} images in {text})")
        first = _read_image(files[start])
        h, w = first.shape[:2]
        return FrameSource(text, "images", tuple(files), len(files), None, (w, h), start, end,
                           stride)
    if not Path(text).exists():
        raise VideoError(f"{text}: no such file or directory")
    if Path(text).is_file() and Path(text).stat().st_size == 0:
        raise VideoError(f"video {text} is empty (0 bytes)")
    cap = _open_capture(text, 1)  # kept for the first iteration (FrameSource._opened)
    try:
        count = int(cap.get(cv2.CAP_PROP_FRAME_COUNT) or 0)
        fps = float(cap.get(cv2.CAP_PROP_FPS) or 0.0)
        first = None
        if all(cap.grab() for _ in range(start)):  # skip without converting
            ok, first = cap.read()
            if not ok:
                first = None
    except BaseException:
        cap.release()
        raise
    if first is None:
        cap.release()
        if start == 0:
            raise VideoError(f"video {text} has no frames")
        raise VideoError(f"no frames selected: --start {start} is past the end of {text}")
    h, w = first.shape[:2]
    return FrameSource(text, "video", (), count if count > 0 else None,
                       fps if fps > 0 else None, (w, h), start, end, stride,
                       [(cap, first)])


# ----------------------------------------------------------------------------- writer

#: FourCCs :class:`AnnotatedWriter` tries, in order: H.264 (``avc1`` is its mp4 tag, ``H264``
#: the name other containers use; plays in browsers and every player), then MPEG-4 Part 2
#: (``mp4v``, which every OpenCV build writes; VLC, ffmpeg and OpenCV play it, browsers
#: may not). OpenCV's pip wheels carry no H.264 encoder, so there it is ``mp4v``.
FOURCCS = ("avc1", "H264", "mp4v")

#: What each FourCC is, for the report.
CODEC_NAMES = {"avc1": "H.264", "H264": "H.264", "mp4v": "MPEG-4 Part 2"}

#: (suffix, size) -> the first FourCC of FOURCCS that wrote a readable file (probed once).
_CODEC_CACHE: dict[tuple[str, tuple[int, int], tuple[str, ...]], str | None] = {}


@contextlib.contextmanager
def _quiet_stderr() -> Iterator[None]:
    """Silence OpenCV's and FFmpeg's own lines on stderr (file descriptor 2) while an
    encoder is tried: one that is missing prints several ("Could not find encoder"),
    which would precede balloon's one-line messages."""
    old_level = None
    with contextlib.suppress(Exception):
        old_level = cv2.utils.logging.getLogLevel()
        cv2.utils.logging.setLogLevel(cv2.utils.logging.LOG_LEVEL_SILENT)
    saved = None
    try:
        sys.stderr.flush()
        saved = os.dup(2)
        devnull = os.open(os.devnull, os.O_WRONLY)
        try:
            os.dup2(devnull, 2)
        finally:
            os.close(devnull)
    except (OSError, ValueError, AttributeError):
        if saved is not None:
            os.close(saved)
        saved = None
    try:
        yield
    finally:
        if saved is not None:
            os.dup2(saved, 2)
            os.close(saved)
        if old_level is not None:
            cv2.utils.logging.setLogLevel(old_level)


def _writes_readable(fourcc: str, suffix: str, size_wh: tuple[int, int], directory: Path
                     ) -> bool:
    """True when OpenCV opens a `fourcc` writer for `suffix` files of `size_wh` and the
    two frames it writes decode again (an encoder may open and still write nothing)."""
    import tempfile

    try:
        fd, name = tempfile.mkstemp(prefix=".balloon-codec-", suffix=suffix, dir=directory)
    except OSError:  # not writable (yet): the system's temporary directory will do
        fd, name = tempfile.mkstemp(prefix=".balloon-codec-", suffix=suffix)
    os.close(fd)
    try:
        with _quiet_stderr():
            writer = cv2.VideoWriter(name, cv2.VideoWriter_fourcc(*fourcc), 10.0, size_wh)
            try:
                if not writer.isOpened():
                    return False
                w, h = size_wh
                for v in (40, 200):
                    writer.write(np.full((h, w, 3), v, np.uint8))
            finally:
                writer.release()
            cap = cv2.VideoCapture(name)
            try:
                n = 0
                while n < 3:
                    ok, frame = cap.read()
                    if not ok or frame is None:
                        break
                    if (frame.shape[1], frame.shape[0]) != tuple(size_wh):
                        return False
                    n += 1
                return n == 2
            finally:
                cap.release()
    except cv2.error:
        return False
    finally:
        with contextlib.suppress(OSError):
            os.unlink(name)


def choose_codec(path: str | os.PathLike[str], size_wh: tuple[int, int],
                 fourccs: tuple[str, ...] | None = None) -> str | None:
    """The first of `fourccs` (default :data:`FOURCCS`) with which this OpenCV build writes
    a readable `path`-like file (same suffix) of `size_wh`, or None. Probed with a two-frame
    file beside `path`, once per suffix and size."""
    fourccs = tuple(FOURCCS if fourccs is None else fourccs)
    p = Path(path)
    suffix = p.suffix.lower() or ".mp4"
    key = (suffix, (int(size_wh[0]), int(size_wh[1])), fourccs)
    if key not in _CODEC_CACHE:
        directory = p.parent if str(p.parent) else Path(".")
        _CODEC_CACHE[key] = next((f for f in fourccs
                                  if _writes_readable(f, suffix, key[1], directory)), None)
    return _CODEC_CACHE[key]


def video_frame_count(path: str | os.PathLike[str]) -> int:
    """The frames OpenCV finds in the video at `path` (0 when it does not open): an mp4
    whose encoder could not write its index, on a full disk, has none."""
    cap = cv2.VideoCapture(os.fspath(path))
    try:
        return int(cap.get(cv2.CAP_PROP_FRAME_COUNT)) if cap.isOpened() else 0
    finally:
        cap.release()


def commit_video(tmp: Path, path: Path, frames: int, *,
                 hint: str = "free some disk space") -> None:
    """Put the video a released ``cv2.VideoWriter`` wrote to `tmp` in place as `path`, only
    when it is whole: it plays with the `frames` frames written, and its bytes are on the
    disk (fsync). OpenCV's writer cannot report a failed write, so this is the check that
    a full disk never replaces a good file with a broken one.

    Raises:
        VideoError: the encoder wrote nothing.
        OutputError: the file does not play with `frames` frames (`hint` says what to do),
            or cannot be flushed or renamed; `tmp` is removed, `path` untouched.
    """
    from balloon_cli.fsio import publish

    try:
        if not tmp.exists() or tmp.stat().st_size == 0:
            raise VideoError(f"the video encoder wrote nothing for {path}")
        if video_frame_count(tmp) != frames:
            raise OutputError(f"cannot write {path}: the video encoder could not finish it (a "
                              f"full disk?)", hint=hint)
    except BaseException as exc:
        with contextlib.suppress(OSError):
            tmp.unlink()
        if isinstance(exc, OSError):
            raise OutputError(f"cannot write {path}: {exc.strerror or exc}") from None
        raise
    publish(tmp, path, mode=0o644)


class AnnotatedWriter:
    """Write annotated frames to a video, H.264 when this OpenCV build can, else ``mp4v``
    (:data:`FOURCCS`; :attr:`codec` says which); the file appears only on success.

    Use as a context manager; frames go to a temporary file beside ``path`` that is
    renamed into place when the block ends without an error.

    Args:
        path: the .mp4 to write.
        size_wh: frame (width, height).
        fps: frame rate of the output.
        fourccs: the FourCCs to try, in order (default :data:`FOURCCS`).

    Attributes:
        codec: the FourCC used (set on entering), e.g. ``"mp4v"``.
        codec_name: what it is (``"H.264"``, ``"MPEG-4 Part 2"``).
        encoded_wh: the size in the file: ``size_wh``, one pixel wider or taller when odd
            (the encoders store even sizes; the extra column or row is black, at the right
            or bottom, so pixel coordinates are unchanged).
    """

    def __init__(self, path: str | os.PathLike[str], size_wh: tuple[int, int],
                 fps: float = 10.0, fourccs: tuple[str, ...] | None = None) -> None:
        self.path = Path(path)
        self.size_wh = (int(size_wh[0]), int(size_wh[1]))
        w, h = self.size_wh
        self.encoded_wh = (w + w % 2, h + h % 2)
        self.fps = float(fps)
        self.fourccs = tuple(FOURCCS if fourccs is None else fourccs)
        suffix = self.path.suffix or ".mp4"
        self._tmp = self.path.with_name(f".{self.path.stem}.partial{suffix}")
        self._writer: cv2.VideoWriter | None = None
        self.frames = 0
        self.codec: str | None = None

    @property
    def codec_name(self) -> str | None:
        return None if self.codec is None else CODEC_NAMES.get(self.codec, self.codec)

    def __enter__(self) -> AnnotatedWriter:
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise VideoError(f"cannot write {self.path}: {exc.strerror or exc}") from None
        codec = choose_codec(self.path, self.encoded_wh, self.fourccs)
        if codec is not None:
            with _quiet_stderr():
                self._writer = cv2.VideoWriter(str(self._tmp), cv2.VideoWriter_fourcc(*codec),
                                               self.fps, self.encoded_wh)
        if codec is None or self._writer is None or not self._writer.isOpened():
            if self._writer is not None:
                self._writer.release()
            self._writer = None
            with contextlib.suppress(OSError):
                self._tmp.unlink()
            raise VideoError(f"cannot write video {self.path}: OpenCV has no encoder for it "
                             f"(tried {', '.join(self.fourccs)})", hint="use a .mp4 name")
        self.codec = codec
        return self

    def write(self, frame_bgr: NDArray[np.uint8]) -> None:
        """Append one (H, W, 3) uint8 BGR frame of ``size_wh``."""
        assert self._writer is not None, "use AnnotatedWriter as a context manager"
        if (frame_bgr.shape[1], frame_bgr.shape[0]) != self.size_wh:
            frame_bgr = cv2.resize(frame_bgr, self.size_wh, interpolation=cv2.INTER_AREA)
        if self.encoded_wh != self.size_wh:
            frame_bgr = cv2.copyMakeBorder(frame_bgr, 0, self.encoded_wh[1] - self.size_wh[1],
                                           0, self.encoded_wh[0] - self.size_wh[0],
                                           cv2.BORDER_CONSTANT, value=(0, 0, 0))
        self._writer.write(frame_bgr)
        self.frames += 1

    def __exit__(self, exc_type: Any, exc: Any, tb: Any) -> None:
        if self._writer is not None:
            self._writer.release()
        if exc_type is None:
            commit_video(self._tmp, self.path, self.frames)
        else:
            with contextlib.suppress(OSError):
                self._tmp.unlink()
