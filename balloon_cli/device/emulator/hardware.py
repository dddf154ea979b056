"""What survives a soft reset on the emulated board: the virtual clock, LEDs and the camera."""

from __future__ import annotations

import time
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from .board import Emulator
    from .camera import Camera


class VirtualClock:
    """Milliseconds since power-on in virtual time: only sleeps and frame captures advance it.

    Args:
        realtime: also sleep in wall time (interactive use); tests leave it off.
        on_advance: called with the elapsed ms after every advance (auto-exposure model).

    Example:
        >>> clock = VirtualClock()
        >>> clock.sleep_ms(25); clock.ms
        25.0
    """

    def __init__(self, realtime: bool = False) -> None:
        self.ms = 0.0
        self.realtime = realtime
        self.listeners: list = []

    def advance(self, ms: float) -> None:
        if ms <= 0:
            return
        self.ms += ms
        if self.realtime:
            time.sleep(ms / 1000.0)
        for listener in self.listeners:
            listener(ms)

    def sleep_ms(self, ms: float) -> None:
        self.advance(float(ms))

    def ticks_us(self) -> int:
        return int(self.ms * 1000) & 0x3FFFFFFF


class Hardware:
    """The board's peripherals for one power cycle (recreated by a hard reset)."""

    def __init__(self, board: "Emulator") -> None:
        self.board = board
        self.clock = VirtualClock(realtime=board.realtime)
        self.leds = {1: False, 2: False, 3: False}  # red, green, blue
        self.led_toggles = 0
        self._camera: "Camera | None" = None

    @property
    def camera(self) -> "Camera":
        """The GC2145 sensor and its view, created on first use (OpenCV import is slow)."""
        if self._camera is None:
            from .camera import Camera

            self._camera = Camera(self.clock, video=self.board.video, fps=self.board.fps)
        return self._camera
