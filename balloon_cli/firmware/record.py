"""`balloon record`: stream the camera's own frames over USB into a video or image files.

The camera runs ``firmware_templates/record.py.j2`` with the profile's frame size, FOV and
locked gains (what the detector sees) and prints one checked line per frame::

    J,<frame>,<ms>,<len>,<base64 JPEG>,<check>            default (img.compress(quality=Q))
    R,<frame>,<ms>,<len>,<base64 RGB565 pixels>,<check>   --raw (little-endian, row by row)

``<frame>`` counts the camera's frames from 0, ``<ms>`` is camera time since the first one,
``<len>`` the decoded byte count and ``<check>`` a CRC of the line's bytes before
``,<check>``, so the frame number and time are checked too: the CRC-32 of
``binascii.crc32`` in hex (the firmware's C code: cheap on a 13 kB line), or, on a firmware
without it, the CRC-16/CCITT-FALSE of main.py's ``F,`` lines in decimal
(:mod:`balloon_cli.firmware.linecheck`; Python code on the camera, about 20 times slower).
The ``BALLOON-RECORD {...}`` header says ``'format': 2`` and which (``'check'``); a header without ``format`` (record.py of
an older balloon, format 1) means ``J,<frame>,<ms>,<len>,<check>,<base64>`` with ``<check>``
the data's CRC-32 in hex, or its byte sum mod 2**32 (header ``'check': 'sum32'``), and is
still read. A line that fails any check is a torn or garbled frame: it is dropped and
counted, never written.

Outputs (chosen by ``-o``):

* ``run.mp4``: frames decoded with ``cv2.imdecode`` and written with ``mp4v`` at the camera's
  measured frame rate (measured over the first second; the exact times are in the CSV).
* ``DIR/`` (a name ending in ``/`` or an existing directory): the JPEG bytes as sent,
  ``DIR/frame_00000.jpg`` ...; with ``--raw``, 16-bit BMPs (``BI_BITFIELDS``, masks
  F800/07E0/001F, as the board's ``img.save("x.bmp")`` writes them), which OpenCV, and so
  ``balloon eval``, reads back as the camera's exact RGB565.
* always a timestamp file beside it: ``run.mp4`` → ``run.times.csv``, ``DIR/`` →
  ``DIR.times.csv``, columns ``frame,t_ms,camera_frame``: the frame's index in the output (the
  mp4 frame / the file number), camera milliseconds, and the camera's frame counter (gaps are
  dropped frames).

Everything is written under temporary names and moved into place when recording stops for any
reason (done, Ctrl-C, unplugged, a full disk), so what arrived is kept and the mp4 is finalised
and plays. A full disk stops the recording with one error naming the file that could not be
written; the frames before it are kept. The mp4 encoder cannot report a failed write, so
recording stops while the disk still has room for the mp4's index and the times file
(:data:`RESERVE_BYTES`).
"""

from __future__ import annotations

import base64
import binascii
import contextlib
import errno
import os
import re
import shutil
import struct
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
from numpy.typing import NDArray

from balloon_cli.device.session import StopStream, stream_script
from balloon_cli.errors import BalloonError, Interrupted, OutputError, VideoError
from balloon_cli.firmware import templates
from balloon_cli.firmware.linecheck import check_field, marked_value
from balloon_cli.fsio import atomic_write_text
from balloon_cli.profile import Profile
from balloon_cli.video import commit_video

#: ``--quality`` range (OpenMV's ``compress(quality=)``).
QUALITY_RANGE = (1, 100)
DEFAULT_QUALITY = 90
TIMES_COLUMNS = ("frame", "t_ms", "camera_frame")
FRAME_NAME = "frame_{:05d}{}"
_FRAME_RE = re.compile(r"frame_(\d{5,})\.(jpg|bmp)")
#: The mp4's frame rate is measured over this much camera time (or this many frames).
FPS_WINDOW_MS, FPS_WINDOW_FRAMES = 1000, 30
DEFAULT_FPS = 10.0
HEADER_MARKER = "BALLOON-RECORD"
#: The per-frame line format record.py writes (the header's ``format``): 2 = CRC-16 of the
#: line; 1 = the older layout with the data's CRC-32 or byte sum.
LINE_FORMAT = 2
#: Format 1's ``check`` values (the header's ``check``): of the data only.
FORMAT1_CHECKS = ("crc32", "sum32")
#: Format 2's: of the whole line, ``crc32`` in hex (binascii.crc32, the camera's C code) or
#: ``crc16`` in decimal (a firmware without crc32: the CRC-16 of linecheck in Python).
LINE_CHECKS = ("crc32", "crc16")
_HEX = re.compile(rb"[0-9a-f]{1,8}")
#: A frame is only written while the output's disk has this much room left, plus
#: :data:`RESERVE_PER_FRAME` per frame recorded: enough for the mp4's index (written when
#: the encoder is released) and the times CSV.
RESERVE_BYTES = 1 << 20
RESERVE_PER_FRAME = 64
_FIELD = re.compile(rb"[0-9]{1,12}")


class RecordError(BalloonError):
    """Recording options that cannot work together, or an output that cannot be used."""


@dataclass(frozen=True)
class Frame:
    """One frame as the camera sent it.

    Attributes:
        frame: the camera's frame counter (0-based).
        t_ms: camera milliseconds since recording started.
        raw: True for RGB565 pixels, False for JPEG bytes.
        data: the JPEG file, or the RGB565 pixels (little-endian uint16, row-major).
    """

    frame: int
    t_ms: int
    raw: bool
    data: bytes


def checksum(data: bytes, kind: str = "crc32") -> int:
    """Format 1's per-frame check of the data: ``crc32`` or ``sum32`` (byte sum & 0xffffffff)."""
    if kind == "sum32":
        return int(np.frombuffer(data, np.uint8).sum(dtype=np.uint64)) & 0xFFFFFFFF
    return binascii.crc32(data) & 0xFFFFFFFF


def format_frame_line(frame: Frame, line_format: int = LINE_FORMAT,
                      check: str = "crc32") -> bytes:
    """The line the camera prints for `frame` (without the newline); tests use it.

    Args:
        line_format: 2 (a CRC of the line, last: `check` ``crc32`` or ``crc16``) or 1 (an
            older record.py: the data's `check`, ``crc32`` or ``sum32``, before the base64).
    """
    tag = b"R" if frame.raw else b"J"
    b64 = binascii.b2a_base64(frame.data, newline=False)
    if line_format == 1:
        head = b"%s,%d,%d,%d,%x," % (tag, frame.frame, frame.t_ms, len(frame.data),
                                     checksum(frame.data, check))
        return head + b64
    body = b"%s,%d,%d,%d,%s" % (tag, frame.frame, frame.t_ms, len(frame.data), b64)
    return body + b"," + check_field(body, check)


def parse_frame_line(line: bytes, line_format: int = LINE_FORMAT,
                     check: str = "crc32") -> Frame | None:
    """Parse one ``J,...`` / ``R,...`` line; None if torn or garbled in any way.

    Args:
        line_format: the header's ``format`` (see :func:`header_format`).
        check: the header's ``check``: format 1's data check (``crc32``, ``sum32``) or
            format 2's line check (``crc32``, ``crc16``).
    """
    text = line.strip()
    if line_format == 1:
        return _parse_format1(text, check)
    body, sep, value = text.rpartition(b",")
    shape = _FIELD if check == "crc16" else _HEX
    if not sep or not shape.fullmatch(value) or check_field(body, check) != value:
        return None
    parts = body.split(b",", 4)
    if len(parts) != 5 or parts[0] not in (b"J", b"R") or \
            not all(_FIELD.fullmatch(p) for p in parts[1:4]):
        return None
    try:
        data = base64.b64decode(parts[4], validate=True)
    except (ValueError, binascii.Error):
        return None
    if len(data) != int(parts[3]):
        return None
    return Frame(frame=int(parts[1]), t_ms=int(parts[2]), raw=parts[0] == b"R", data=data)


def _parse_format1(text: bytes, check: str) -> Frame | None:
    parts = text.split(b",", 5)
    if len(parts) != 6 or parts[0] not in (b"J", b"R"):
        return None
    try:
        n, t_ms, size, value = int(parts[1]), int(parts[2]), int(parts[3]), int(parts[4], 16)
        data = base64.b64decode(parts[5], validate=True)
    except (ValueError, binascii.Error):
        return None
    if n < 0 or t_ms < 0 or len(data) != size or checksum(data, check) != value:
        return None
    return Frame(frame=n, t_ms=t_ms, raw=parts[0] == b"R", data=data)


def parse_header(line: bytes) -> dict | None:
    """The ``BALLOON-RECORD {...}`` header's dict, or None if `line` is not one (or garbled)."""
    header = marked_value(line.strip().decode("utf-8", "replace"), HEADER_MARKER)
    return header if isinstance(header, dict) else None


def header_format(header: dict) -> tuple[int, str]:
    """(line format, its check) that a header announces: no ``format`` key is an older
    record.py (format 1); an unknown value is taken as this one's; an unknown check as
    ``crc32``."""
    fmt = header.get("format", 1)
    if type(fmt) is not int or fmt not in (1, LINE_FORMAT):
        fmt = LINE_FORMAT
    check = header.get("check")
    return fmt, check if check in (FORMAT1_CHECKS if fmt == 1 else LINE_CHECKS) else "crc32"


# ----------------------------------------------------------------------------- outputs

def is_directory_output(path: str | os.PathLike[str]) -> bool:
    """True when `path` names an image directory: it ends in a separator or is a directory."""
    text = os.fspath(path)
    return text.endswith(("/", os.sep)) or Path(text).is_dir()


def times_path_for(path: str | os.PathLike[str]) -> Path:
    """The timestamp CSV beside an output: ``run.mp4`` → ``run.times.csv``, ``run/`` →
    ``run.times.csv``."""
    if is_directory_output(path):
        folder = Path(os.fspath(path).rstrip("/" + os.sep) or ".")
        if folder.name in ("", ".", ".."):
            folder = folder.resolve()
        return folder.parent / f"{folder.name}.times.csv"
    p = Path(path)
    return p.with_name(f"{p.stem}.times.csv")


def rgb565_bmp(frame_rgb565: NDArray[np.uint16]) -> bytes:
    """A 16-bit ``BI_BITFIELDS`` BMP (masks F800/07E0/001F, bottom-up rows padded to 4 bytes)
    of an (H, W) RGB565 frame: the layout of OpenMV's ``img.save("x.bmp")``."""
    h, w = frame_rgb565.shape
    row = (w * 2 + 3) & ~3
    pixels = np.zeros((h, row), np.uint8)
    pixels[:, : w * 2] = frame_rgb565[::-1].astype("<u2").view(np.uint8).reshape(h, w * 2)
    masks = struct.pack("<III", 0xF800, 0x07E0, 0x001F)
    info = struct.pack("<IiiHHIIiiII", 40, w, h, 1, 16, 3, row * h, 2835, 2835, 0, 0)
    offset = 14 + len(info) + len(masks)
    body = pixels.tobytes()
    return b"BM" + struct.pack("<IHHI", offset + len(body), 0, 0, offset) + info + masks + body


class Recorder:
    """Where recorded frames go: an mp4, or JPEG / BMP files in a directory, plus the times CSV.

    Nothing appears under the final names until :meth:`commit`; the mp4 is written to a hidden
    temporary file beside it and the images into a hidden folder inside the directory.

    Args:
        path: ``something.mp4``, or a directory (ending in ``/`` or existing).
        raw: frames will be RGB565 (written as BMP; needs a directory).
        overwrite: replace an existing output.

    Raises:
        RecordError: the output type does not fit (``--raw`` to an mp4, an unknown suffix) or
            it exists and `overwrite` is False.
        OutputError: the location cannot be written.
    """

    def __init__(self, path: str | os.PathLike[str], *, raw: bool = False,
                 overwrite: bool = False) -> None:
        self.directory_output = is_directory_output(path)
        text = os.fspath(path)
        self.path = Path(text.rstrip("/" + os.sep) or ".") if self.directory_output else Path(text)
        self.raw = raw
        self.kind = ("bmp" if raw else "jpeg") if self.directory_output else "mp4"
        self.times_path = times_path_for(path)
        if raw and not self.directory_output:
            raise RecordError(f"--raw writes BMP files into a directory, not {self.path}",
                              f"pass -o {self.path.with_suffix('')}/")
        if not self.directory_output and self.path.suffix.lower() != ".mp4":
            kind = repr(self.path.suffix) if self.path.suffix else "(no suffix)"
            raise RecordError(f"cannot write {self.path}: unsupported video type {kind}",
                              "use a .mp4 file, or a directory ending in / for JPEG frames")
        if not overwrite and self._exists():
            raise RecordError(f"{self.path}{'/ holds frames' if self.directory_output else ' exists'}",
                              "pass --force to replace it, or choose another name")
        self.frames = 0
        self.closed = False
        self.size_wh: tuple[int, int] | None = None
        self.fps: float | None = None
        self._times: list[tuple[int, int, int]] = []
        self._pending: list[tuple[Frame, NDArray[np.uint8]]] = []  # mp4 frames before the fps is known
        self._writer: cv2.VideoWriter | None = None
        self._encoded = 0  # mp4 frames handed to the encoder
        self._tmp: Path | None = None
        self._created_dir = False
        #: True once the output is under its final name (the times CSV may still fail).
        self.in_place = False
        try:
            if self.directory_output:
                self._created_dir = not self.path.exists()
                self.path.mkdir(parents=True, exist_ok=True)
                self._tmp = Path(tempfile.mkdtemp(prefix=".record-", suffix=".tmp", dir=self.path))
            else:
                self.path.parent.mkdir(parents=True, exist_ok=True)
                fd, name = tempfile.mkstemp(prefix=f".{self.path.stem}.", suffix=".tmp.mp4",
                                            dir=self.path.parent)
                os.close(fd)
                self._tmp = Path(name)
        except OSError as exc:
            raise OutputError(f"cannot write {self.path}: {exc.strerror or exc}") from None

    def _exists(self) -> bool:
        if not self.directory_output:
            return self.path.exists()
        if not self.path.is_dir():
            return False
        return any(_FRAME_RE.fullmatch(p.name) for p in self.path.iterdir())

    #: How frames reach the disk (the full-disk tests replace these): the OS write of an image
    #: file, the encoder's write of an mp4 frame, and the free bytes of a directory.
    raw_write = staticmethod(os.write)
    video_write = staticmethod(cv2.VideoWriter.write)
    free_bytes = staticmethod(lambda path: shutil.disk_usage(path).free)

    def write(self, frame: Frame, size_wh: tuple[int, int]) -> bool:
        """Store one checked frame of `size_wh` (width, height); False if it cannot be decoded
        (then nothing is stored).

        Raises:
            OutputError: the frame could not be written (a full disk): stop recording and
                :meth:`commit`, which keeps the frames before it (the message says how many).
        """
        assert not self.closed and self._tmp is not None
        index = self.frames
        try:
            self._check_room()
        except OSError as exc:
            raise self._stopped(exc, index, kept=index) from None
        if frame.raw:
            w, h = size_wh
            if len(frame.data) != w * h * 2:
                return False
            pixels = np.frombuffer(frame.data, "<u2").reshape(h, w)
            self._write_file(index, ".bmp", rgb565_bmp(pixels))
        elif self.directory_output:
            if not frame.data.startswith(b"\xff\xd8"):
                return False
            self._write_file(index, ".jpg", frame.data)
        else:
            bgr = cv2.imdecode(np.frombuffer(frame.data, np.uint8), cv2.IMREAD_COLOR)
            if bgr is None:
                return False
            if self.size_wh is None:
                self.size_wh = (int(bgr.shape[1]), int(bgr.shape[0]))
            elif (bgr.shape[1], bgr.shape[0]) != self.size_wh:
                return False
            try:
                if self._writer is None:
                    self._pending.append((frame, bgr))
                    span = frame.t_ms - self._pending[0][0].t_ms
                    if span >= FPS_WINDOW_MS or len(self._pending) >= FPS_WINDOW_FRAMES:
                        self._open_writer()
                else:
                    self._encode(bgr)
            except OSError as exc:
                raise self._stopped(exc, index, kept=self._encoded) from None
        self.size_wh = self.size_wh or size_wh
        self._times.append((index, frame.t_ms, frame.frame))
        self.frames += 1
        return True

    def _check_room(self) -> None:
        """ENOSPC once the disk lacks the room to finish the output (:data:`RESERVE_BYTES`):
        the mp4 encoder writes its index only when released, and cannot report a failed
        write."""
        assert self._tmp is not None
        need = RESERVE_BYTES + RESERVE_PER_FRAME * (self.frames + 1)
        try:
            free = self.free_bytes(self._tmp if self.directory_output else self._tmp.parent)
        except OSError:
            return  # cannot tell: the write itself will say
        if free < need:
            raise OSError(errno.ENOSPC, f"{os.strerror(errno.ENOSPC)} ({free} bytes free, "
                                        f"{need} needed to finish the recording)")

    def _stopped(self, exc: OSError, index: int, kept: int) -> OutputError:
        """Forget what was not written and say so: frame `index` failed, `kept` frames stay."""
        if self.directory_output:
            target = self.path / FRAME_NAME.format(index, ".bmp" if self.raw else ".jpg")
        else:
            target = self.path
            if self._writer is not None:
                self._pending = []  # the encoder has what it was given; the rest is lost
        self.frames = kept
        del self._times[kept:]
        saved = (f"the {kept} frame{'' if kept == 1 else 's'} before it "
                 f"{'is' if kept == 1 else 'are'} kept" if kept else "no frame was saved")
        return OutputError(f"cannot write {target}: {exc.strerror or exc}; {saved}",
                           hint="free some disk space, then record again")

    def _write_file(self, index: int, suffix: str, data: bytes) -> None:
        assert self._tmp is not None
        name = self._tmp / FRAME_NAME.format(index, suffix)
        try:
            fd = os.open(name, os.O_WRONLY | os.O_CREAT | os.O_TRUNC | getattr(os, "O_BINARY", 0),
                         0o666)
        except OSError as exc:
            raise self._stopped(exc, index, kept=index) from None
        try:
            view = memoryview(data)
            while view:
                view = view[self.raw_write(fd, view):]
        except OSError as exc:
            os.close(fd)
            with contextlib.suppress(OSError):
                name.unlink()  # no half frame: it frees the space it took, too
            raise self._stopped(exc, index, kept=index) from None
        os.close(fd)

    def _encode(self, bgr: NDArray[np.uint8]) -> None:
        assert self._writer is not None
        self.video_write(self._writer, bgr)
        self._encoded += 1

    def _open_writer(self) -> None:
        assert self._tmp is not None and self.size_wh is not None
        first, last = self._pending[0][0], self._pending[-1][0]
        span = last.t_ms - first.t_ms
        self.fps = (len(self._pending) - 1) * 1000.0 / span if span > 0 else DEFAULT_FPS
        writer = cv2.VideoWriter(str(self._tmp), cv2.VideoWriter_fourcc(*"mp4v"), self.fps,
                                 self.size_wh, True)
        if not writer.isOpened():
            writer.release()
            raise VideoError(f"cannot open a video writer for {self.path} (mp4v)",
                             "this OpenCV build may lack FFmpeg; record JPEG frames with -o DIR/")
        self._writer = writer
        for _frame, bgr in self._pending:
            self._encode(bgr)
        self._pending = []

    def commit(self) -> Path:
        """Finalise the output (release the encoder, move files into place) and write the
        times CSV; returns the output path.

        Raises:
            OutputError: naming the file that could not be written; :attr:`in_place` says
                whether the output itself was kept (then only its times CSV is missing).
        """
        assert not self.closed and self._tmp is not None
        failure = None
        try:
            if self.directory_output:
                self._commit_directory()
            else:
                if self._writer is None and self._pending:
                    try:
                        self._open_writer()
                    except OSError as exc:
                        failure = self._stopped(exc, self._encoded, kept=self._encoded)
                        if not self.frames:
                            raise failure from None
                assert self._writer is not None
                self._writer.release()
                self._writer = None
                tmp, self._tmp = self._tmp, None
                commit_video(tmp, self.path, self._encoded,
                             hint="free some disk space, or record JPEG frames with -o DIR/")
            self.in_place = True
            lines = [",".join(TIMES_COLUMNS)] + [f"{i},{t},{n}" for i, t, n in self._times]
            try:
                atomic_write_text(self.times_path, "\n".join(lines) + "\n")
            except OutputError as exc:
                where = f"{self.path}/" if self.directory_output else str(self.path)
                raise OutputError(f"{exc.message}; {where} is kept ({self.frames} frames) "
                                  f"without it", hint="free some disk space") from None
        except OSError as exc:
            raise OutputError(f"cannot write {self.path}: {exc.strerror or exc}") from None
        finally:
            self._close()
        if failure is not None:
            raise failure
        return self.path

    def _commit_directory(self) -> None:
        assert self._tmp is not None
        suffix = ".bmp" if self.raw else ".jpg"
        keep = set()
        for i in range(self.frames):
            name = FRAME_NAME.format(i, suffix)
            os.replace(self._tmp / name, self.path / name)
            keep.add(name)
        for old in self.path.iterdir():
            if _FRAME_RE.fullmatch(old.name) and old.name not in keep:
                old.unlink()  # a frame of an earlier, longer (or other-format) recording
        self._created_dir = False

    def discard(self) -> None:
        """Remove the temporary output (nothing was recorded)."""
        if not self.closed:
            self._close()

    def _close(self) -> None:
        self.closed = True
        if self._writer is not None:
            self._writer.release()
            self._writer = None
        self._pending = []
        if self._tmp is not None:
            if self._tmp.is_dir():
                shutil.rmtree(self._tmp, ignore_errors=True)
            else:
                with contextlib.suppress(OSError):
                    self._tmp.unlink()
            self._tmp = None
        if self._created_dir:  # nothing was moved in: leave no empty directory behind
            with contextlib.suppress(OSError):
                self.path.rmdir()
            self._created_dir = False


# ----------------------------------------------------------------------------- session

@dataclass(frozen=True)
class RecordProgress:
    """Counters passed to the progress callback after every frame line.

    Attributes:
        frames: frames written so far.
        dropped: frames lost so far.
        link_bytes: bytes of frame lines received so far.
        seconds: wall-clock seconds since the first frame line.
    """

    frames: int
    dropped: int
    link_bytes: int
    seconds: float


@dataclass(frozen=True)
class RecordRun:
    """What a recording session produced.

    Attributes:
        path: the mp4 or directory written, or None if no frame arrived.
        times_path: the timestamp CSV (None with `path`).
        kind: ``mp4``, ``jpeg`` or ``bmp``.
        frames: frames written.
        dropped: frames the camera sent that did not arrive intact (torn, garbled, undecodable).
        size_wh: frame (width, height).
        fps: camera frame rate over the recording (frames / camera time; None below 2 frames).
        video_fps: the mp4's nominal rate (None for image files).
        camera_seconds: camera time from the first to the last frame written.
        seconds: wall-clock time of the session (the camera script's set-up included).
        stream_seconds: wall-clock time from the first frame line to the last.
        link_bytes: bytes of frame lines received from the camera.
        stopped: ``done``, ``interrupted``, ``disconnected`` or ``stopped`` (a write failed).
        error: the device or output error that ended the session, if any.
    """

    path: Path | None
    times_path: Path | None
    kind: str
    frames: int
    dropped: int
    size_wh: tuple[int, int]
    fps: float | None
    video_fps: float | None
    camera_seconds: float
    seconds: float
    stream_seconds: float
    link_bytes: int
    stopped: str
    error: BalloonError | None = None

    @property
    def wall_fps(self) -> float | None:
        """Frames per wall-clock second while frames were streaming."""
        return self.frames / self.stream_seconds if self.stream_seconds > 0 else None

    @property
    def bytes_per_second(self) -> float | None:
        """Link throughput while frames were streaming."""
        return self.link_bytes / self.stream_seconds if self.stream_seconds > 0 else None

    def to_dict(self) -> dict:
        """JSON-ready summary."""
        return {"path": str(self.path) if self.path else None,
                "times": str(self.times_path) if self.times_path else None, "kind": self.kind,
                "frames": self.frames, "dropped": self.dropped, "width": self.size_wh[0],
                "height": self.size_wh[1],
                "fps": None if self.fps is None else round(self.fps, 3),
                "video_fps": None if self.video_fps is None else round(self.video_fps, 3),
                "camera_seconds": round(self.camera_seconds, 3),
                "seconds": round(self.seconds, 3),
                "stream_seconds": round(self.stream_seconds, 3), "link_bytes": self.link_bytes,
                "wall_fps": None if self.wall_fps is None else round(self.wall_fps, 3),
                "bytes_per_second": None if self.bytes_per_second is None
                else round(self.bytes_per_second),
                "stopped": self.stopped}


def check_options(*, frames: int = 0, duration_s: float = 0, quality: int = DEFAULT_QUALITY,
                  raw: bool = False) -> None:
    """Raise :class:`RecordError` for options that cannot work (before touching the camera)."""
    if frames and duration_s:
        raise RecordError("--frames and --duration cannot be used together", "pick one")
    if frames < 0 or duration_s < 0:
        raise RecordError("--frames and --duration must be >= 0")
    lo, hi = QUALITY_RANGE
    if not lo <= quality <= hi:
        raise RecordError(f"--quality must be {lo}..{hi}, got {quality}")


def render_script(profile: Profile, *, raw: bool = False, quality: int = DEFAULT_QUALITY,
                  frames: int = 0, duration_s: float = 0) -> str:
    """The camera script for one recording session (validated MicroPython)."""
    check_options(frames=frames, duration_s=duration_s, quality=quality, raw=raw)
    gains = profile.camera.gains
    source = templates.render(
        "record.py.j2", framesize=profile.camera.framesize, fov_wide=profile.camera.fov_wide,
        raw=bool(raw), quality=int(quality), frames=int(frames),
        duration_ms=int(round(duration_s * 1000)),
        gains=None if gains is None else {k: getattr(gains, k) for k in gains.__dataclass_fields__},
    )
    templates.validate_micropython(source, "record.py")
    return source


def run_recording(transport, profile: Profile, recorder: Recorder, *,
                  quality: int = DEFAULT_QUALITY, frames: int = 0, duration_s: float = 0,
                  progress: Callable[[RecordProgress], None] | None = None) -> RecordRun:
    """Run the recorder script on the camera and keep every frame that arrives intact.

    Stops after `frames` frames or `duration_s` seconds of camera time (0: until Ctrl-C), on
    Ctrl-C (the camera's script is interrupted too) or when the link drops. The output is
    committed whenever at least one frame arrived.

    Args:
        transport: an open :class:`balloon_cli.device.Transport`.
        recorder: where frames go (its ``raw`` flag picks JPEG or RGB565 on the camera).
        progress: called with a :class:`RecordProgress` after every line.

    Raises:
        Interrupted: after the output is committed (its ``result`` is the RecordRun), so the
            CLI can exit 130.

    Example:
        >>> with open_transport("emu://nicla") as t:                     # doctest: +SKIP
        ...     run = run_recording(t, profile, Recorder("run.mp4"), frames=30)
    """
    script = render_script(profile, raw=recorder.raw, quality=quality, frames=frames,
                           duration_s=duration_s)
    state = {"format": LINE_FORMAT, "check": "crc32", "size_wh": profile.camera.resolution_wh,
             "done": None, "last": -1, "torn_tail": False, "intact": 0, "undecodable": 0,
             "bytes": 0, "t_first": None, "t_last": None}
    failures: list[OutputError] = []
    started = time.monotonic()

    def on_line(line: bytes) -> None:
        text = line.strip()
        if not text:
            return
        if text.startswith(HEADER_MARKER.encode() + b" "):
            header = parse_header(text)
            if header is not None:
                state["format"], state["check"] = header_format(header)
                if isinstance(header.get("width"), int) and isinstance(header.get("height"), int):
                    state["size_wh"] = (header["width"], header["height"])
            return
        if text.startswith(b"BALLOON-DONE "):
            done = marked_value(text.decode("utf-8", "replace"), "BALLOON-DONE")
            state["done"] = done if isinstance(done, int) else None
            return
        if text.startswith(b"WARNING"):
            return
        now = time.monotonic()
        if state["t_first"] is None:
            state["t_first"] = now
        state["t_last"] = now
        state["bytes"] += len(line) + 1
        frame = parse_frame_line(text, state["format"], state["check"])
        if frame is None or frame.raw != recorder.raw or frame.frame <= state["last"]:
            state["torn_tail"] = True
        else:
            state["intact"] += 1
            try:
                written = recorder.write(frame, state["size_wh"])
            except OutputError as exc:   # the disk is full: stop, keep the frames before it
                failures.append(exc)
                state["last"], state["torn_tail"] = frame.frame, False
                raise StopStream() from None
            if not written:
                state["undecodable"] += 1
            state["last"], state["torn_tail"] = frame.frame, False
        if progress is not None:
            progress(RecordProgress(recorder.frames, _dropped(state),
                                    state["bytes"], now - state["t_first"]))

    stopped, error = stream_script(transport, script, on_line, keep_output=False)
    if failures:
        error = failures[0]
    path = times = None
    if recorder.frames:
        try:
            path = recorder.commit()
            times = recorder.times_path
        except OutputError as exc:   # the output may be in place, without its times
            path = recorder.path if recorder.in_place else None
            error = exc if error is None else OutputError(
                f"{error.message}, but {exc.message}", hint=error.hint)
    else:
        recorder.discard()
    kept = recorder.frames if path is not None else 0
    kept_times = recorder._times
    camera_s = 0.0
    fps = None
    if kept_times and kept:
        camera_s = (kept_times[kept - 1][1] - kept_times[0][1]) / 1000.0
        if kept > 1 and camera_s > 0:
            fps = (kept - 1) / camera_s
    run = RecordRun(path=path, times_path=times, kind=recorder.kind, frames=kept,
                    dropped=_dropped(state),
                    size_wh=recorder.size_wh or state["size_wh"], fps=fps,
                    video_fps=recorder.fps if recorder.kind == "mp4" else None,
                    camera_seconds=camera_s, seconds=time.monotonic() - started,
                    stream_seconds=0.0 if state["t_first"] is None
                    else state["t_last"] - state["t_first"],
                    link_bytes=state["bytes"], stopped=stopped, error=error)
    if stopped == "interrupted":
        raise Interrupted(run)
    return run


def _dropped(state: dict) -> int:
    # Frames the camera numbered (its counter, its final count, or a torn line after the last
    # good frame) that did not arrive intact and decodable (a frame that arrived intact but
    # found the disk full is not "dropped": the error says what happened to it).
    sent = state["done"] if state["done"] is not None else \
        state["last"] + 1 + (1 if state["torn_tail"] else 0)
    return max(0, sent - state["intact"] + state["undecodable"])
