"""`balloon sim`: run an OpenMV script on video frames in the emulator, without a serial link.

The script runs in the emulated camera's MicroPython sandbox (fake ``sensor``/``csi``/
``image``/``time`` modules backed by :mod:`balloon_cli.imlib`, virtual time); the video is the
camera's view, frame ``k`` exposed at ``k / fps`` seconds after power-on. What the script
prints is handed to a callback as it is printed. With ``frames=N`` the run stops cleanly
when the script asks for snapshot N + 1 (so N snapshots are delivered, the script's own
camera set-up included). The header UART (``pyb.UART(4, ...)``, the wire to the robot) has
a host end that listens at the script's baud rate: what the script writes to it is in
:attr:`SimResult.uart`, and ``uart_input`` scripts what the robot sends back.

Example:
    >>> r = run_script(source, "clip.mp4", frames=50)       # doctest: +SKIP
    >>> r.stopped, r.snapshots, r.source_frames[:3]          # doctest: +SKIP
    ('frames', 50, (1, 2, 3))
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from balloon_cli.errors import BalloonError, VideoError

OutputCallback = Callable[[str], None]


class SimError(BalloonError):
    """A script cannot be simulated (unreadable script or video)."""


@dataclass(frozen=True)
class SimLine:
    """One line the script printed, and what the camera was looking at then: the video frame
    index of the latest snapshot (None before the first) and how many snapshots it had
    taken, so a script's output can be lined up with ``balloon eval``'s frames."""

    text: str
    source_frame: int | None
    snapshots: int


@dataclass(frozen=True)
class SimResult:
    """What one simulated run did.

    Attributes:
        stopped: ``frames`` (the frame limit was reached), ``ended`` (the script returned
            or called ``sys.exit()``), ``exception`` (it raised; see ``traceback``) or
            ``reset`` (it called ``machine.reset()``). Ctrl-C raises KeyboardInterrupt.
        snapshots: frames the script read (``snapshot()`` calls that returned).
        source_frames: the video frame index each snapshot showed (before looping over
            the video's length, which is ``video_frames`` once known).
        video_frames: the number of frames in the video, if the emulator reached its end.
        output: everything the script printed (``\\n`` line ends), unless a callback took it.
        traceback: the MicroPython-style traceback when ``stopped == "exception"``.
        camera_ms: virtual time the run took on the camera, in milliseconds.
        seconds: wall time of the run.
        lines: every complete line printed, with the source frame it was printed at.
        uart: everything the script wrote to the UART (``UART(4).write()``), in order.
        uart_writes: per non-empty ``write()``: (snapshots taken when it was written, its bytes),
            to line the UART's output up with the frames (see :attr:`SimLine.snapshots`).
    """

    stopped: str
    snapshots: int
    source_frames: tuple[int, ...]
    video_frames: int | None
    output: str
    traceback: str
    camera_ms: float
    seconds: float
    lines: tuple[SimLine, ...] = ()
    uart: bytes = b""
    uart_writes: tuple[tuple[int, bytes], ...] = ()

    @property
    def fps(self) -> float:
        """Snapshots per second of wall time."""
        return self.snapshots / self.seconds if self.seconds > 0 else 0.0


def run_script(source: str, video: str | os.PathLike[str], *, frames: int | None = None,
               fps: float | None = None, on_output: OutputCallback | None = None,
               filename: str = "main.py",
               uart_input: dict[int, bytes] | None = None) -> SimResult:
    """Run MicroPython `source` on the emulated camera looking at `video`.

    Args:
        source: the script (e.g. :func:`balloon_cli.firmware.mainpy.render_main`'s output).
        video: a video file, image-sequence pattern, directory or glob of images (the
            forms ``balloon eval`` reads); the emulator loops it.
        frames: stop when the script asks for one snapshot more than this (None: run until
            the script ends; a detector loop never does).
        fps: the video's frame rate in virtual time (default: the file's, else 30).
        on_output: called with text chunks as the script prints them; without it the text
            is collected in :attr:`SimResult.output`.
        filename: the name tracebacks use for the script.
        uart_input: what the robot sends the camera's UART: ``{k: data}`` delivers `data`
            into the UART's RX buffer just before snapshot ``k`` (0-based) is returned to
            the script. Like bytes on the real wire, they are lost if the script has not
            initialised the UART by then, or beyond its ``read_buf_len`` (64 bytes).

    Returns:
        The :class:`SimResult`.

    Raises:
        VideoError: the video cannot be opened.
        ValueError: ``frames`` < 0.
    """
    from balloon_cli.device.emulator import StopRun, run_headless

    if frames is not None and frames < 0:
        raise ValueError(f"frames must be >= 0, got {frames}")
    chunks: list[str] = []
    emit_text = on_output or chunks.append
    lines: list[SimLine] = []
    partial: list[str] = []
    shown: list[int] = []   # snapshots so far (kept by the camera, read here for the lines)
    uart_writes: list[tuple[int, bytes]] = []
    pending = dict(uart_input or {})

    def emit(text: str) -> None:
        emit_text(text)
        *done, rest = text.split("\n")
        for piece in done:
            lines.append(SimLine("".join(partial) + piece, shown[-1] if shown else None,
                                 len(shown)))
            partial.clear()
        if rest:
            partial.append(rest)

    def before_snapshot(k: int, robot) -> None:
        if frames is not None and k >= frames:
            raise StopRun()
        data = pending.pop(k, None)
        if data:
            robot.write(data)

    def snapshot_taken(index: int) -> None:
        shown.append(index)

    t0 = time.perf_counter()
    try:
        run = run_headless(source, os.fspath(video), fps=fps, on_output=emit,
                           filename=filename, before_snapshot=before_snapshot,
                           on_uart=lambda k, data: uart_writes.append((k, data)),
                           on_snapshot=snapshot_taken)
    except ValueError as exc:
        raise VideoError(f"cannot simulate on {video}: {exc}") from None
    seconds = time.perf_counter() - t0
    stopped = "frames" if run.status == "stopped" else run.status
    return SimResult(stopped=stopped, snapshots=len(run.snapshots),
                     source_frames=run.snapshots, video_frames=run.video_frames,
                     output="".join(chunks), traceback=run.traceback,
                     camera_ms=run.camera_ms, seconds=seconds, lines=tuple(lines),
                     uart=b"".join(data for _, data in uart_writes),
                     uart_writes=tuple(uart_writes))


def sim(script: str | os.PathLike[str] | None, video: str | os.PathLike[str], *,
        frames: int | None = None, profile=None, fps: float | None = None,
        on_output: OutputCallback | None = None) -> SimResult:
    """`balloon sim`: run a script file, or the main.py rendered from a profile, on a video.

    Args:
        script: an OpenMV script file; None to run ``main.py`` rendered from `profile`.
        video: see :func:`run_script`.
        frames: stop after this many snapshots (None: no limit).
        profile: a :class:`~balloon_cli.profile.Profile`, or a name/path to load (only
            when `script` is None).
        fps, on_output: see :func:`run_script`.

    Raises:
        SimError: neither or both of script and profile, or an unreadable script.
        ProfileError, FirmwareError: the profile's main.py cannot be rendered.
        VideoError: the video cannot be opened.
    """
    if (script is None) == (profile is None):
        raise SimError("give a SCRIPT or --profile, not both" if script is not None
                       else "nothing to run: give a SCRIPT or --profile",
                       hint="balloon sim SCRIPT VIDEO, or balloon sim --profile P VIDEO")
    if script is not None:
        path = Path(script)
        try:
            source = path.read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as exc:
            reason = exc.strerror if isinstance(exc, OSError) and exc.strerror else exc
            raise SimError(f"cannot read script {path}: {reason}") from None
        name = path.name
    else:
        from balloon_cli import profile as profiles
        from balloon_cli.firmware.mainpy import render_main

        prof = profile if isinstance(profile, profiles.Profile) else profiles.load_named(profile)
        source, name = render_main(prof), "main.py"
    return run_script(source, video, frames=frames, fps=fps, on_output=on_output,
                      filename=name)
