"""Run one script on the emulated camera without a USB link (what `balloon sim` is built on).

The board is never "plugged in" (it does not appear as a port), what the script prints goes
to a callback, ``input()`` gets EOF, and the MicroPython VM runs without the per-line
interrupt checks (nothing on a link can ask for one; they cost a fifth of the run). The
camera's view is the video in virtual time; a hook before every snapshot can stop the run
(a frame limit) or feed the UART (the robot's bytes), so a run is deterministic.

Example:
    >>> run = run_headless("print(1)", "clip.mp4", on_output=print)   # doctest: +SKIP
    >>> run.status, run.snapshots                                      # doctest: +SKIP
    ('ended', ())
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from .board import Emulator
from .hardware import Hardware
from .repl import Firmware
from .runtime import EXCEPTION, Runtime
from .signals import HardReset, PowerOff
from .uart import UartLink


class StopRun(PowerOff):
    """Raised by a snapshot hook to end the run cleanly (``status == "stopped"``)."""


class HeadlessBoard(Emulator):
    """A board with no USB link: prints go to `on_output` (text, ``\\n`` line ends)."""

    def __init__(self, on_output: Callable[[str], None], **kwargs) -> None:
        super().__init__(**kwargs)
        self._on_output = on_output

    def notify_booted(self) -> None:
        pass  # never plugged in: it must not show up as a port

    def write(self, data: bytes) -> None:
        if data:
            self._on_output(bytes(data).replace(b"\r\n", b"\n").decode("utf-8", "replace"))

    def getc(self) -> int:
        raise EOFError("no serial link on a headless camera")


@dataclass(frozen=True)
class HeadlessRun:
    """How one run ended.

    Attributes:
        status: ``ended`` (returned or ``sys.exit()``), ``exception`` (see ``traceback``),
            ``reset`` (``machine.reset()``/``bootloader()``) or ``stopped`` (a hook raised
            :class:`StopRun`).
        traceback: the MicroPython-style traceback for ``exception``.
        snapshots: the video frame index of every snapshot, in order.
        video_frames: the video's length, once the emulator reached its end (else None).
        camera_ms: virtual time the run took on the camera.
    """

    status: str
    traceback: str
    snapshots: tuple[int, ...]
    video_frames: int | None
    camera_ms: float


SnapshotHook = Callable[[int, UartLink], None]


def run_headless(source: str, video: str, *, fps: float | None = None,
                 on_output: Callable[[str], None], filename: str = "main.py",
                 before_snapshot: SnapshotHook | None = None,
                 on_uart: Callable[[int, bytes], None] | None = None,
                 on_snapshot: Callable[[int], None] | None = None) -> HeadlessRun:
    """Run `source` on a fresh headless camera looking at `video` (looped).

    Args:
        on_output: called with text as the script prints it.
        before_snapshot: called as ``hook(k, robot)`` before snapshot ``k`` (0-based) is
            taken; it may raise :class:`StopRun`, and may write to ``robot`` (the robot's
            end of the UART wire).
        on_uart: called as ``on_uart(k, data)`` for every UART write of the script, with
            the number of snapshots taken so far.
        on_snapshot: called with the video frame index of every snapshot taken.

    Raises:
        ValueError: the video cannot be opened.
        KeyboardInterrupt: Ctrl-C (it reaches CPython directly).
    """
    board = HeadlessBoard(on_output, video=video, fps=fps)
    firmware = Firmware(board)
    hardware = Hardware(board)
    board.hardware = firmware.hardware = hardware
    camera = hardware.camera
    shown: list[int] = []

    def taken(index: int) -> None:
        shown.append(index)
        if on_snapshot is not None:
            on_snapshot(index)

    robot = board.uart.attach(on_data=None if on_uart is None else
                              (lambda data: on_uart(len(shown), data)))
    camera.after_snapshot = taken
    if before_snapshot is not None:
        camera.before_snapshot = lambda: before_snapshot(len(shown), robot)
    runtime = Runtime(firmware, line_checks=False)
    firmware.runtime = runtime
    traceback = ""
    try:
        result = runtime.run(source, filename)
        if result.status == EXCEPTION:
            if result.traceback.rstrip().endswith("KeyboardInterrupt:"):
                raise KeyboardInterrupt
            status, traceback = "exception", result.traceback
        else:
            status = "ended"
    except StopRun:
        status = "stopped"
    except (HardReset, PowerOff):
        status = "reset"  # the board would restart
    finally:
        close = getattr(camera.frames, "close", None)
        if close is not None:
            close()
    return HeadlessRun(status, traceback, tuple(shown), getattr(camera.frames, "_length", None),
                       float(hardware.clock.ms))
