"""`balloon flash`: put the detector's ``main.py`` on the camera and prove that it runs.

Three ways, never two in one session (device.md §7):

* **file** (``--dry-run`` / ``-o FILE``): render and validate only; optionally write FILE
  atomically.
* **raw REPL** (default): skip the upload when the camera's ``/flash/main.py`` already has the
  same SHA-256; otherwise write ``/flash/main.py.new`` in chunks, verify its SHA-256 on the
  camera, then, in one command run on the camera, keep the old file as ``/flash/main.py.bak``
  and rename the new one into place (FAT cannot rename onto an existing name, so the old
  backup is removed first and the old main.py renamed away before the new one is renamed
  in). Then hard-reset, reconnect, and wait for the first per-frame lines
  (:mod:`balloon_cli.firmware.monitor`). A failure before the swap leaves the old main.py
  untouched.
* **drive** (``--drive PATH``): copy to a mounted OpenMV USB drive (it must hold
  ``.openmv_disk`` in its root), keeping ``main.py.bak``, fsync'd; then reset over serial if a
  camera port is found.

:func:`restore` swaps ``main.py`` and ``main.py.bak`` back (``balloon flash --restore``).
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import shutil
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from balloon_cli.errors import BalloonError, DeviceError
from balloon_cli.firmware.monitor import FrameLine, LineReader, parse_frame_line, parse_header
from balloon_cli.fsio import atomic_write_text
from balloon_cli.profile import Profile

MAIN = "/flash/main.py"
NEW = MAIN + ".new"
BACKUP = MAIN + ".bak"
DRIVE_MARKER = ".openmv_disk"
RESTORE_HINT = ("the previous main.py is kept as /flash/main.py.bak: restore it with "
                "`balloon flash --restore`")

#: on_step(what) — "render", "compare", "upload", "swap", "reset", "wait", "copy".
StepCallback = Callable[[str], None]
#: progress(bytes_done, bytes_total) during the upload.
ProgressCallback = Callable[[int, int], None]


class FlashError(DeviceError):
    """Deploying main.py failed; the message says what state the camera was left in."""


@dataclass(frozen=True)
class FlashResult:
    """What `balloon flash` did.

    Attributes:
        method: ``file`` (dry run), ``repl`` or ``drive``.
        target: where main.py went (FILE, ``/flash/main.py`` or the drive's main.py); None
            for a dry run without ``-o``.
        sha256: hex SHA-256 of the rendered main.py.
        size: its size in bytes.
        uploaded: False when the camera already had this exact main.py (or for a dry run).
        backup: where the previous main.py was kept, or None.
        reset: the camera was reset (main.py started).
        frames: the first per-frame lines seen after the reset (proof the detector runs).
        seconds: wall time of the whole operation; render_seconds: of rendering + validation.
        note: what the user should know (e.g. reset the camera by hand).
    """

    method: str
    target: str | None
    sha256: str
    size: int
    uploaded: bool
    backup: str | None
    reset: bool
    frames: tuple[FrameLine, ...] = ()
    seconds: float = 0.0
    render_seconds: float = 0.0
    note: str | None = None

    def to_dict(self) -> dict:
        """JSON-ready fields."""
        return {"method": self.method, "target": self.target, "sha256": self.sha256,
                "size": self.size, "uploaded": self.uploaded, "backup": self.backup,
                "reset": self.reset, "frames": [f.to_dict() for f in self.frames],
                "seconds": self.seconds, "render_seconds": self.render_seconds,
                "note": self.note}


def _step(on_step: StepCallback | None, what: str) -> None:
    if on_step is not None:
        on_step(what)


def _sha(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


# -- the one entry point of the CLI -------------------------------------------------------------
def flash(profile: Profile, *, port: str | None = None, dry_run: bool = False,
          output: str | os.PathLike[str] | None = None, drive: str | os.PathLike[str] | None = None,
          reset: bool = True, progress: ProgressCallback | None = None,
          on_step: StepCallback | None = None, wait_frames: int = 3,
          wait_timeout: float = 30.0) -> FlashResult:
    """Render main.py from `profile` and deploy it (see the module docstring for the ways).

    Args:
        profile: the profile (with a colour model).
        port: serial port or pyserial URL (None: ``$BALLOON_PORT``, then auto-detect).
        dry_run: render and validate only. ``output`` implies it.
        output: write the rendered main.py to this file (atomically).
        drive: a mounted OpenMV USB drive to copy main.py to instead of the raw REPL.
        reset: hard-reset the camera afterwards so main.py starts (and check that it runs).
        progress: upload progress as ``(bytes_done, bytes_total)``.
        on_step: called with the name of each step as it starts.
        wait_frames: per-frame lines to wait for after the reset (a profile with
            ``[output] usb = false`` prints none: then main.py's header line is the proof).
        wait_timeout: seconds to wait for them.

    Returns:
        A :class:`FlashResult`.

    Raises:
        ProfileError, FirmwareError: main.py cannot be rendered.
        OutputError: FILE cannot be written.
        FlashError: deploying failed (the message says what the camera holds now).
        DeviceError: the camera cannot be reached.
    """
    from balloon_cli.firmware.mainpy import render_main

    if drive is not None and (dry_run or output is not None):
        raise BalloonError("--drive writes to the camera; --dry-run/-o only render",
                           hint="leave out one of them")
    t0 = time.perf_counter()
    _step(on_step, "render")
    source = render_main(profile)
    render_seconds = time.perf_counter() - t0
    data = source.encode("utf-8")
    if dry_run or output is not None:
        target = None
        if output is not None:
            atomic_write_text(output, source)
            target = str(output)
        return FlashResult("file", target, _sha(data), len(data), uploaded=False, backup=None,
                           reset=False, seconds=time.perf_counter() - t0,
                           render_seconds=render_seconds)
    header_only = not profile.output.usb
    if drive is not None:
        result = deploy_drive(drive, data, port=port, reset=reset, on_step=on_step,
                              wait_frames=wait_frames, wait_timeout=wait_timeout,
                              header_only=header_only)
    else:
        from balloon_cli.device import open_transport

        with open_transport(port) as transport:
            result = deploy_repl(transport, data, reset=reset, progress=progress,
                                 on_step=on_step, wait_frames=wait_frames,
                                 wait_timeout=wait_timeout, header_only=header_only)
    return _with_times(result, time.perf_counter() - t0, render_seconds)


def _with_times(result: FlashResult, seconds: float, render_seconds: float) -> FlashResult:
    from dataclasses import replace

    return replace(result, seconds=seconds, render_seconds=render_seconds)


# -- raw REPL ---------------------------------------------------------------------------------
# Camera-side helper both scripts below start with: does a path exist on /flash?
_EXISTS = """\
import os
def _bx(p):
    try:
        os.stat(p)
        return True
    except OSError:
        return False
"""
_SWAP = _EXISTS + """\
_bm = _bx({main!r})
if _bm and _bx({backup!r}):
    os.remove({backup!r})
if _bm:
    os.rename({main!r}, {backup!r})
try:
    os.rename({new!r}, {main!r})
except OSError:
    if _bm and not _bx({main!r}):
        os.rename({backup!r}, {main!r})
    raise
print(1 if _bm else 0)
del _bx, _bm
"""


def deploy_repl(transport, data: bytes, *, reset: bool = True,
                progress: ProgressCallback | None = None, on_step: StepCallback | None = None,
                wait_frames: int = 3, wait_timeout: float = 30.0,
                header_only: bool = False) -> FlashResult:
    """Deploy main.py bytes over an open raw-REPL transport (see the module docstring).

    Raises:
        FlashError: with what the camera holds now and how to restore the backup.
    """
    sha = _sha(data)
    _step(on_step, "compare")
    try:
        current = transport.fs_sha256(MAIN) if transport.fs_exists(MAIN) else None
    except DeviceError as exc:
        raise FlashError(f"could not read the camera's main.py: {exc.message}",
                         "nothing was changed on the camera; retry") from None
    uploaded, backup = False, None
    if current != sha:
        _step(on_step, "upload")
        try:
            transport.fs_put(NEW, data, progress_callback=progress, verify=True)
        except DeviceError as exc:
            raise FlashError(f"uploading main.py failed: {exc.message}",
                             "the camera's main.py was not changed (a partial "
                             f"{NEW} may be left; the next flash replaces it); retry") from None
        _step(on_step, "swap")
        try:
            had_main = transport.exec(_SWAP.format(main=MAIN, new=NEW, backup=BACKUP)).strip()
        except DeviceError as exc:
            raise FlashError(f"moving {NEW} into place as {MAIN} failed: {exc.message}",
                             "run `balloon flash` again (it skips the upload if the new "
                             "main.py is already in place); if the camera has no main.py "
                             "now, `balloon flash --restore` brings back main.py.bak") from None
        uploaded = True
        backup = BACKUP if had_main == b"1" else None
    if not reset:
        return FlashResult("repl", MAIN, sha, len(data), uploaded, backup, reset=False,
                           note="main.py runs after the next reset (press the camera's reset "
                                "button, or flash again without --no-reset)")
    has_backup = backup is not None
    if not uploaded:
        try:
            has_backup = transport.fs_exists(BACKUP)
        except DeviceError:
            has_backup = False
    frames = _reset_and_wait(transport, on_step, wait_frames, wait_timeout,
                             RESTORE_HINT if has_backup else None, header_only)
    return FlashResult("repl", MAIN, sha, len(data), uploaded, backup, reset=True,
                       frames=frames)


def _reset_and_wait(transport, on_step: StepCallback | None, wait_frames: int,
                    wait_timeout: float, restore_hint: str | None,
                    header_only: bool = False) -> tuple[FrameLine, ...]:
    _step(on_step, "reset")
    hint = restore_hint or "reset the camera and run `balloon monitor` to see what it prints"
    try:
        transport.hard_reset()
        transport.reconnect(timeout=wait_timeout, enter_raw=False)
    except DeviceError as exc:
        raise FlashError(f"main.py is in place, but the camera did not come back after the "
                         f"reset: {exc.message}", hint) from None
    if wait_frames <= 0:
        return ()
    _step(on_step, "wait")
    return wait_for_frames(transport, wait_frames, wait_timeout, hint, header_only)


def wait_for_frames(transport, count: int, timeout: float, hint: str | None = None,
                    header_only: bool = False) -> tuple[FrameLine, ...]:
    """Read the running main.py's output until `count` per-frame lines arrived (with
    `header_only`, until its ``BALLOON-MAIN`` header did: USB output is off).

    Raises:
        FlashError: main.py raised (its last traceback line is in the message), or no
            per-frame line arrived within `timeout` seconds.
    """
    from balloon_cli.device import ConnectionLost

    reader = LineReader(transport)
    frames: list[FrameLine] = []
    deadline = time.monotonic() + timeout
    in_traceback = False
    while len(frames) < count:
        left = deadline - time.monotonic()
        if left <= 0:
            if not frames and _at_repl_prompt(transport, reader):
                raise FlashError("main.py is in place, but it is not running: the camera is at "
                                 "its REPL prompt (main.py ended or raised as it started, before "
                                 "the port was reopened; `balloon sim` shows its error)",
                                 hint or "check the camera with `balloon monitor`")
            raise FlashError("main.py is in place, but no " + (
                "header line" if header_only else "per-frame line") + f" arrived within "
                             f"{timeout:g} s after the reset ({len(frames)} of {count})",
                             hint or "check the camera with `balloon monitor`")
        try:
            lines = reader.read_lines(min(0.2, left))
        except ConnectionLost:
            reader.reconnect(max(0.1, deadline - time.monotonic()))
            continue
        for line in lines:
            frame = parse_frame_line(line)
            if frame is not None:
                frames.append(frame)
                continue
            text = line.strip()
            if header_only and parse_header(text) is not None:
                return ()
            if text.startswith("Traceback (most recent call last)"):
                in_traceback = True
            elif in_traceback and text and not text.startswith("File "):
                raise FlashError(f"main.py is in place, but it stopped on the camera: {text}",
                                 hint)
    return tuple(frames[:count])


def _at_repl_prompt(transport, reader: LineReader, wait: float = 1.0) -> bool:
    """True if the friendly REPL answers a bare return with its ``>>> `` prompt (so no script
    runs). A running script does not read stdin, so the byte does nothing to it."""
    from balloon_cli.device import ConnectionLost

    try:
        transport.port.write(b"\r")  # return: the friendly REPL prints a new prompt
        deadline = time.monotonic() + wait
        while time.monotonic() < deadline:
            lines = reader.read_lines(0.1)
            if reader.partial.endswith(">>> ") or any(line.endswith(">>> ") for line in lines):
                return True
    except (ConnectionLost, OSError, ValueError):
        return False
    return False


def restore(port: str | None = None, *, reset: bool = True,
            on_step: StepCallback | None = None) -> FlashResult:
    """`balloon flash --restore`: swap /flash/main.py and /flash/main.py.bak, then reset.

    Running it twice brings the newer file back. Without a current main.py the backup is
    simply renamed into place.

    Raises:
        FlashError: there is no backup, or the renames failed.
    """
    from balloon_cli.device import open_transport

    t0 = time.perf_counter()
    with open_transport(port) as transport:
        if not transport.fs_exists(BACKUP):
            raise FlashError(f"there is no {BACKUP} on the camera to restore",
                             "nothing was changed; flash a profile with `balloon flash`")
        _step(on_step, "swap")
        try:
            transport.exec(_RESTORE.format(main=MAIN, new=NEW, backup=BACKUP))
        except DeviceError as exc:
            raise FlashError(f"restoring {BACKUP} failed: {exc.message}",
                             f"rename it by hand: in the OpenMV IDE or the REPL run "
                             f"import os; os.rename({BACKUP!r}, {MAIN!r})") from None
        sha = transport.fs_sha256(MAIN)
        size = transport.eval(f"__import__('os').stat({MAIN!r})[6]")
        if reset:
            _step(on_step, "reset")
            transport.hard_reset()
    return FlashResult("repl", MAIN, sha, int(size), uploaded=True,
                       backup=BACKUP, reset=reset, seconds=time.perf_counter() - t0)


_RESTORE = _EXISTS + """\
if _bx({new!r}):
    os.remove({new!r})
if _bx({main!r}):
    os.rename({main!r}, {new!r})
os.rename({backup!r}, {main!r})
if _bx({new!r}):
    os.rename({new!r}, {backup!r})
del _bx
"""


# -- USB mass storage -------------------------------------------------------------------------
def deploy_drive(drive: str | os.PathLike[str], data: bytes, *, port: str | None = None,
                 reset: bool = True, on_step: StepCallback | None = None, wait_frames: int = 3,
                 wait_timeout: float = 30.0, header_only: bool = False) -> FlashResult:
    """Copy main.py onto a mounted OpenMV drive, then reset the camera over serial if found.

    Raises:
        FlashError: `drive` is not an OpenMV drive (no ``.openmv_disk``) or cannot be written.
    """
    root = Path(drive)
    if not (root / DRIVE_MARKER).is_file():
        raise FlashError(f"{root} is not an OpenMV camera's drive: it has no {DRIVE_MARKER} "
                         f"in its root",
                         "pass the mount point of the camera's USB drive (the one holding "
                         f"{DRIVE_MARKER}; on Linux often /media/$USER/<UUID>)")
    main, backup, new = root / "main.py", root / "main.py.bak", root / "main.py.new"
    _step(on_step, "copy")
    kept, changed = None, True
    try:
        if main.is_file():
            changed = main.read_bytes() != data
            if changed:
                shutil.copyfile(main, backup)
                _fsync(backup)
                kept = str(backup)
        with open(new, "wb") as handle:
            handle.write(data)
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(new, main)
        _fsync_dir(root)
        if hasattr(os, "sync"):
            os.sync()  # the whole volume, as the OpenMV IDE flushes it before a reset
    except OSError as exc:
        with contextlib.suppress(OSError):
            new.unlink()
        raise FlashError(f"cannot write {main}: {exc.strerror or exc}",
                         "is the drive mounted read-only or full?") from None
    sha = _sha(data)
    if not reset:
        return FlashResult("drive", str(main), sha, len(data), changed, kept, reset=False,
                           note="eject the drive, then reset the camera to start main.py")
    from balloon_cli.device import open_transport
    from balloon_cli.device.ports import choose_port

    try:
        device = choose_port(port)
    except DeviceError:
        return FlashResult("drive", str(main), sha, len(data), changed, kept, reset=False,
                           note="no camera port found to reset it: eject the drive, then "
                                "press the camera's reset button")
    restore_hint = (f"the previous main.py is kept as {backup} on the drive" if kept else None)
    with open_transport(device) as transport:
        frames = _reset_and_wait(transport, on_step, wait_frames, wait_timeout, restore_hint,
                                 header_only)
    return FlashResult("drive", str(main), sha, len(data), changed, kept, reset=True,
                       frames=frames)


def _fsync(path: Path) -> None:
    with open(path, "rb+") as handle:
        os.fsync(handle.fileno())


def _fsync_dir(directory: Path) -> None:
    with contextlib.suppress(OSError, AttributeError):
        fd = os.open(directory, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)
