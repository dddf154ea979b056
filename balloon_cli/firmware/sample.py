"""`balloon sample`: stream LAB A/B cell means from the camera into a CSV.

The camera runs ``firmware_templates/sample.py.j2`` (the seed's sampler: a 21 x 28 grid, the
3 x 3 block of cells around row 10 and the side's column) and prints one checked line per
frame. The host parses lines as they arrive; a garbled line is counted and skipped. Rows
go to ``FILE.part`` as soon as a frame is complete (flushed), and the file is renamed into
place when sampling stops for any reason — done, Ctrl-C or unplugged — so nothing received
is lost and a half-written file never replaces a good one.
"""

from __future__ import annotations

import os
import shutil
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

from balloon_cli.firmware.linecheck import CHECKS, check_field
from balloon_cli.firmware.monitor import parse_header
from balloon_cli.colour.samples import CSV_COLUMNS
from balloon_cli.device.session import StopStream, stream_script
from balloon_cli.errors import BalloonError, Interrupted, OutputError, SampleError
from balloon_cli.firmware import templates
from balloon_cli.profile import Profile

GRID_ROWS, GRID_COLS = 21, 28
#: The seed's sampling columns for each side, and its row.
SIDES = {"left": GRID_COLS // 6, "center": GRID_COLS // 2, "right": (5 * GRID_COLS) // 6}
ROW = GRID_ROWS // 2
CELLS = 9


@dataclass(frozen=True)
class SampleFrame:
    """One frame's 3 x 3 block of (a, b) cell means, in row-major order."""

    frame: int
    t_ms: int
    ab: tuple[tuple[int, int], ...]


def parse_frame_line(line: str, check: str = "crc16") -> SampleFrame | None:
    """Parse ``S,<frame>,<ms>,<a0>,<b0>,...,<a8>,<b8>,<check>``; None if garbled (the check
    is a CRC of the text before it, `check` as the header says: ``crc32`` in hex or
    ``crc16`` in decimal, :mod:`balloon_cli.firmware.linecheck`)."""
    text = line.strip()
    parts = text.split(",")
    if len(parts) != 3 + 2 * CELLS + 1 or parts[0] != "S":
        return None
    body = text.rpartition(",")[0]
    if check_field(body.encode("utf-8", "replace"), check).decode() != parts[-1]:
        return None
    try:
        numbers = [int(p) for p in parts[1:-1]]
    except ValueError:
        return None
    if numbers[0] < 0 or numbers[1] < 0:
        return None
    if not all(-128 <= v <= 127 for v in numbers[2:]):
        return None
    pairs = tuple((numbers[2 + 2 * i], numbers[3 + 2 * i]) for i in range(CELLS))
    return SampleFrame(frame=numbers[0], t_ms=numbers[1], ab=pairs)


class _LegacyText:
    """The seed's sampler output beside the CSV: three ``(a, b), `` tuples per line, three
    lines per frame; written to ``FILE.part`` and renamed on commit, like the CSV."""

    def __init__(self, path: Path, *, append: bool, overwrite: bool) -> None:
        self.path = path
        self.part = path.with_name(path.name + ".part")
        if self.part.exists():
            raise SampleError(f"{self.part} is left over from an interrupted run",
                              hint="keep it under another name, or delete it")
        if path.exists() and not (append or overwrite):
            raise SampleError(f"{path} exists",
                              hint="pass --append to add to it or --force to replace it")
        try:
            if append and path.exists():
                shutil.copyfile(path, self.part)
            self._handle = self.part.open("a" if append else "w", encoding="utf-8",
                                          newline="\n")
        except OSError as exc:
            raise SampleError(f"cannot write {self.part}: {exc.strerror or exc}") from None

    def write_frame(self, frame: SampleFrame) -> None:
        for i in range(0, CELLS, 3):
            self._handle.write("".join(f"({a}, {b}), " for a, b in frame.ab[i:i + 3]).rstrip()
                               + "\n")
        self._handle.flush()

    def commit(self) -> None:
        os.fsync(self._handle.fileno())
        self._handle.close()
        os.replace(self.part, self.path)

    def discard(self) -> None:
        self._handle.close()
        self.part.unlink(missing_ok=True)


class CsvRecorder:
    """Appends sample rows to ``FILE.part`` and renames it to ``FILE`` on :meth:`commit`.

    Args:
        path: the CSV to create.
        append: add to an existing FILE (its rows are copied into the .part first).
        overwrite: replace an existing FILE.

    Raises:
        SampleError: FILE exists and neither flag is given; a leftover ``FILE.part`` exists;
            the existing FILE is not a sample CSV balloon can append to.
    """

    def __init__(self, path: str | os.PathLike[str], *, append: bool = False,
                 overwrite: bool = False, legacy_text: bool = False) -> None:
        self.path = Path(path)
        self.part = self.path.with_name(self.path.name + ".part")
        self.rows = 0
        self._legacy: _LegacyText | None = None
        if self.part.exists():
            raise SampleError(f"{self.part} is left over from an interrupted run",
                              hint=f"keep it with: mv {self.part} {self.path.with_suffix('')}"
                                   f"-recovered.csv, or delete it")
        if self.path.exists() and not (append or overwrite):
            raise SampleError(f"{self.path} exists",
                              hint="pass --append to add to it or --force to replace it")
        header = ",".join(CSV_COLUMNS) + "\n"
        try:
            if append and self.path.exists():
                with self.path.open("r", encoding="utf-8") as existing:
                    first = existing.readline()
                if first.strip() != header.strip():
                    raise SampleError(f"cannot append to {self.path}: its header is "
                                      f"{first.strip()!r}, not {header.strip()!r}",
                                      hint="write to a new file and pass both to balloon fit")
                shutil.copyfile(self.path, self.part)
                self._handle = self.part.open("a", encoding="utf-8", newline="\n")
            else:
                self._handle = self.part.open("w", encoding="utf-8", newline="\n")
                self._handle.write(header)
                self._handle.flush()
        except OSError as exc:
            raise SampleError(f"cannot write {self.part}: {exc.strerror or exc}") from None
        if legacy_text:
            try:
                self._legacy = _LegacyText(self.path.with_suffix(".txt"), append=append,
                                           overwrite=overwrite)
            except SampleError:
                self.discard()
                raise

    @property
    def closed(self) -> bool:
        """True once committed or discarded."""
        return self._handle.closed

    def write_frame(self, frame: SampleFrame, side: str, row: int, col: int) -> None:
        """Write the frame's nine rows and flush them to the OS.

        Raises:
            OutputError: the write failed (a full disk): the ``.part`` file is cut back to
                the last complete frame, so it holds whole lines only.
        """
        self.write_rows([(a, b, row + i // 3 - 1, col + i % 3 - 1)
                         for i, (a, b) in enumerate(frame.ab)], frame.frame, frame.t_ms, side)
        if self._legacy is not None:
            self._legacy.write_frame(frame)

    def write_rows(self, cells: Sequence[tuple[int, int, int, int]], frame: int, t_ms: int,
                   side: str) -> int:
        """Write the rows ``(a, b, row, col)`` of one frame as whole lines, flushed to the
        OS; returns how many.

        Raises:
            OutputError: the write failed (a full disk): the ``.part`` file is cut back to
                the last complete frame, so it holds whole lines only.
        """
        t = f"{t_ms / 1000:.3f}"
        text = "".join(f"{a},{b},{frame},{r},{c},{side},{t}\n" for a, b, r, c in cells)
        try:
            self._write(text)
        except OSError as exc:
            raise OutputError(f"cannot write {self.part}: {exc.strerror or exc}; the "
                              f"{self.rows} complete rows before it are kept",
                              hint="free some disk space, then sample again with --append") \
                from None
        self.rows += len(cells)
        return len(cells)

    #: The OS write the rows go through (replaced by the full-disk tests).
    raw_write = staticmethod(os.write)

    def _write(self, text: str) -> None:
        """Append `text` straight to the file (no buffer left holding half of it)."""
        fd = self._handle.fileno()
        self._handle.flush()
        start = os.lseek(fd, 0, os.SEEK_END)
        data = text.encode("utf-8")
        try:
            while data:
                data = data[self.raw_write(fd, data):]
        except OSError:
            os.ftruncate(fd, start)   # cut back to the last complete frame (needs no space)
            raise

    def commit(self) -> Path:
        """fsync and rename FILE.part to FILE; returns FILE."""
        self._handle.flush()
        os.fsync(self._handle.fileno())
        self._handle.close()
        os.replace(self.part, self.path)
        if self._legacy is not None:
            self._legacy.commit()
        return self.path

    def finish(self, keep_empty: bool = False) -> Path | None:
        """At the end of a run: :meth:`commit` the rows, or :meth:`discard` an empty file
        (unless `keep_empty`); returns FILE, or None when nothing was recorded.

        Raises:
            OutputError: even the commit failed (a full disk): the ``.part`` stays, whole.
        """
        try:
            if self.rows or keep_empty:
                return self.commit()
            self.discard()
            return None
        except OSError as exc:
            raise OutputError(f"cannot finish {self.path}: {exc.strerror or exc}; the "
                              f"complete rows are in {self.part}",
                              hint=f"free some disk space, then: mv {self.part} "
                                   f"{self.path}") from None

    def discard(self) -> None:
        """Close and delete FILE.part (nothing was recorded)."""
        self._handle.close()
        self.part.unlink(missing_ok=True)
        if self._legacy is not None:
            self._legacy.discard()

    @property
    def legacy_path(self) -> Path | None:
        """The seed's-format text file written beside the CSV, if asked for."""
        return None if self._legacy is None else self._legacy.path


@dataclass(frozen=True)
class SampleRun:
    """What a sampling session produced.

    Attributes:
        path: the CSV written, or None if no frame arrived.
        frames: complete frames received.
        rows: CSV rows written (9 per frame; with --append, only this session's).
        garbled: lines that failed their check and were skipped.
        lost: frames the camera sent that did not arrive intact, from its frame counter (and
            its final count): a garbled line can hold two frames (a lost newline) or half of
            one, so this, not `garbled`, is what ``frames + lost`` adds up to.
        stopped: ``done``, ``interrupted``, ``disconnected`` or ``stopped`` (a write failed).
        error: the device or output error that ended the session, if any.
        neutral_share: share of the pairs near neutral grey (see :class:`SampleProgress`).
    """

    path: Path | None
    frames: int
    rows: int
    garbled: int
    stopped: str
    error: BalloonError | None = None
    neutral_share: float = 0.0
    lost: int = 0

    @property
    def looks_neutral(self) -> bool:
        """The test of :attr:`SampleProgress.looks_neutral`, over the whole session."""
        return self.frames >= NEUTRAL_FRAMES and self.neutral_share >= NEUTRAL_SHARE


#: A pair within this distance of a = b = 0 is near neutral grey (walls, floors, curtains
#: read a, b of a few units on the Nicla; the seed's green balloon about (-23, 15)).
NEUTRAL_RADIUS = 8.0
#: After this many frames, a block whose pairs are at least :data:`NEUTRAL_SHARE` near
#: neutral is taken to hold no coloured object.
NEUTRAL_FRAMES = 10
NEUTRAL_SHARE = 0.8


@dataclass(frozen=True)
class SampleProgress:
    """Where a sampling session is: frames and pairs so far, garbled lines, the running mean
    (a, b) of the pairs (None before the first frame), the camera time in seconds and the
    share of pairs near neutral grey (within :data:`NEUTRAL_RADIUS` of a = b = 0)."""

    frames: int
    pairs: int
    garbled: int
    mean_ab: tuple[float, float] | None
    camera_s: float
    neutral_share: float = 0.0

    @property
    def looks_neutral(self) -> bool:
        """True once :data:`NEUTRAL_FRAMES` frames are in and the block has stayed near
        neutral grey: nothing coloured is in it (the balloon is elsewhere)."""
        return self.frames >= NEUTRAL_FRAMES and self.neutral_share >= NEUTRAL_SHARE


def neutral_warning(side: str, share: float) -> str:
    """The line `balloon sample` shows when :attr:`SampleProgress.looks_neutral`."""
    return (f"{share:.0%} of the {side} block's samples are near neutral grey (|a, b| < "
            f"{NEUTRAL_RADIUS:g}): nothing coloured is there; put the balloon so it fills the "
            f"{side} block, or sample another --side")


def render_script(profile: Profile, side: str, *, frames: int = 0, duration_s: float = 0) -> str:
    """The camera script for one sampling session (validated MicroPython)."""
    if side not in SIDES:
        raise SampleError(f"--side {side!r} is invalid", hint="use left, center or right")
    gains = profile.camera.gains
    source = templates.render(
        "sample.py.j2", framesize=profile.camera.framesize, fov_wide=profile.camera.fov_wide,
        grid_rows=GRID_ROWS, grid_cols=GRID_COLS, row=ROW, col=SIDES[side], frames=int(frames),
        duration_ms=int(duration_s * 1000),
        gains=None if gains is None else {k: getattr(gains, k) for k in gains.__dataclass_fields__},
    )
    templates.validate_micropython(source, "sample.py")
    return source


def run_sampling(transport, profile: Profile, side: str, recorder: CsvRecorder, *,
                 frames: int = 0, duration_s: float = 0,
                 progress: Callable[[SampleProgress], None] | None = None) -> SampleRun:
    """Run the sampler on the camera and record every frame that arrives intact.

    Stops when the camera has sent `frames` frames or `duration_s` seconds of them (0: until
    Ctrl-C), on Ctrl-C (the camera's script is interrupted too) or when the link drops. The
    CSV is committed in every case where at least one frame arrived.

    Args:
        transport: an open :class:`balloon_cli.device.Transport`.
        progress: called with a :class:`SampleProgress` after every line.

    Raises:
        KeyboardInterrupt: after the CSV is committed, so the CLI can exit 130.
    """
    script = render_script(profile, side, frames=frames, duration_s=duration_s)
    col = SIDES[side]
    counts = {"frames": 0, "garbled": 0, "sum_a": 0, "sum_b": 0, "ms": 0, "neutral": 0,
              "last": -1, "torn_tail": False, "done": None,
              # until a header says otherwise (or when it was garbled): the firmware's crc32
              "check": "crc32"}
    near = NEUTRAL_RADIUS * NEUTRAL_RADIUS
    failures: list[OutputError] = []

    def on_line(line: bytes) -> None:
        text = line.decode("utf-8", "replace").strip()
        if text.startswith("BALLOON-DONE "):
            done = text[len("BALLOON-DONE "):].strip()
            counts["done"] = int(done) if done.isascii() and done.isdigit() else None
            return
        if text.startswith("BALLOON-SAMPLE"):
            header = parse_header(text, "BALLOON-SAMPLE")
            if header is not None and header.get("check") in CHECKS:
                counts["check"] = header["check"]
            return
        if not text or text.startswith("WARNING"):
            return
        frame = parse_frame_line(text, counts["check"])
        if frame is None or frame.frame <= counts["last"]:
            counts["garbled"] += 1
            counts["torn_tail"] = True
        else:
            counts["last"], counts["torn_tail"] = frame.frame, False
            try:
                recorder.write_frame(frame, side, ROW, col)
            except OutputError as exc:   # the disk filled up: stop, keep the whole rows
                failures.append(exc)
                raise StopStream() from None
            counts["frames"] += 1
            counts["sum_a"] += sum(a for a, _ in frame.ab)
            counts["sum_b"] += sum(b for _, b in frame.ab)
            counts["neutral"] += sum(a * a + b * b < near for a, b in frame.ab)
            counts["ms"] = frame.t_ms
        if progress is not None:
            pairs = counts["frames"] * CELLS
            mean = (counts["sum_a"] / pairs, counts["sum_b"] / pairs) if pairs else None
            progress(SampleProgress(counts["frames"], pairs, counts["garbled"], mean,
                                    counts["ms"] / 1000,
                                    counts["neutral"] / pairs if pairs else 0.0))

    stopped, error = stream_script(transport, script, on_line)
    if failures:
        error = failures[0]
    path = recorder.finish()
    pairs = counts["frames"] * CELLS
    # What the camera sent: exactly `frames` when its script ran to the end; else its final
    # count (an unchecked line: only trusted when it is plausible), else its frame counter.
    seen = counts["last"] + 1 + (1 if counts["torn_tail"] else 0)
    if stopped == "done" and frames:
        sent = frames
    elif counts["done"] is not None and counts["done"] >= counts["last"] + 1:
        sent = counts["done"]
    else:
        sent = seen
    run = SampleRun(path=path, frames=counts["frames"], rows=recorder.rows,
                    garbled=counts["garbled"], stopped=stopped, error=error,
                    neutral_share=counts["neutral"] / pairs if pairs else 0.0,
                    lost=max(0, sent - counts["frames"]))
    if stopped == "interrupted":
        raise Interrupted(run)
    return run
