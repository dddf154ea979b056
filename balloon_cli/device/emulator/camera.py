"""The emulated camera pipeline: frame source → GC2145 readout window → gains → RGB565/GRAY.

Timing is virtual: frame ``k`` of the source is exposed at ``k / fps`` seconds after power-on,
and :meth:`Camera.snapshot` advances the clock to the next frame boundary.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from .frames import open_frames
from .gc2145 import GC2145

SENSOR_W, SENSOR_H = 1600, 1200  # GC2145 active array: the source frame spans all of it
MAX_SUBSAMPLE, MAX_SUBSAMPLE_WIDE = 3, 5  # FOV_WIDE raises the sub-sampling limit (device.md §6)

RGB565, GRAYSCALE, BAYER, YUV422, JPEG = 0x0C030002, 0x08020001, 0x08110001, 0x0C100002, 0x06060000


class Camera:
    """Sensor state shared by the ``sensor`` and ``csi`` modules for one power cycle."""

    def __init__(self, clock, *, video: str | None = None, fps: float | None = None) -> None:
        self.clock = clock
        self.frames = open_frames(video, fps)
        self.fps = self.frames.fps
        self.chip = GC2145()
        clock.listeners.append(self.chip.advance)
        self.pixformat: int | None = None
        self.framesize: tuple[int, int] | None = None
        self.fov_wide = False
        self.window: tuple[float, float] = (1.0, 1.0)  # readout window as a fraction of the array
        self.hmirror = self.vflip = False
        self.frame_count = 0
        self.initialised = False
        #: Called before every snapshot (a headless run's frame limit and UART feed).
        self.before_snapshot: Callable[[], None] | None = None
        #: Called with the video frame index of every snapshot taken.
        self.after_snapshot: Callable[[int], None] | None = None
        self._views: dict[tuple, tuple[np.ndarray, np.ndarray]] = {}

    def reset(self) -> None:
        """``sensor.reset()``: default register table, FOV_WIDE cleared, no format or size."""
        self.chip.reset()
        self.pixformat = None
        self.framesize = None
        self.fov_wide = False
        self.hmirror = self.vflip = False
        self.initialised = True
        self.clock.advance(100.0)  # the reset sequence's delays

    def set_framesize(self, width: int, height: int) -> None:
        """Choose the readout window; FOV_WIDE takes effect here, not when it is set."""
        limit = MAX_SUBSAMPLE_WIDE if self.fov_wide else MAX_SUBSAMPLE
        ratio = max(1, min(limit, SENSOR_W // width, SENSOR_H // height))
        self.window = (min(1.0, width * ratio / SENSOR_W), min(1.0, height * ratio / SENSOR_H))
        self.framesize = (width, height)

    def snapshot(self) -> np.ndarray:
        """Capture the next frame: uint16 RGB565 (H, W) or uint8 GRAYSCALE (H, W).

        Raises:
            RuntimeError: the sensor was not reset or has no pixel format / frame size.
        """
        if self.before_snapshot is not None:
            self.before_snapshot()
        if not self.initialised or self.pixformat is None or self.framesize is None:
            raise RuntimeError("Sensor is not initialized" if not self.initialised else
                               "Pixel format or frame size is not set")
        index = self.skip()
        if self.after_snapshot is not None:
            self.after_snapshot(index)
        rgb = self.frames.frame(index)
        keeps = getattr(self.frames, "keeps", None)
        return self.render(rgb, cache=bool(keeps and keeps(index)))

    def skip(self) -> int:
        """Wait for the next frame without reading it out (``skip_frames``); its index."""
        if not self.initialised or self.pixformat is None or self.framesize is None:
            raise RuntimeError("Sensor is not initialized" if not self.initialised else
                               "Pixel format or frame size is not set")
        period = 1000.0 / self.fps
        index = math.floor(self.clock.ms / period + 1e-9) + 1
        self.clock.advance(index * period - self.clock.ms)
        self.frame_count += 1
        return index

    def render(self, rgb: np.ndarray, cache: bool = False) -> np.ndarray:
        """The sensor's readout of scene frame `rgb` at the current settings.

        Args:
            cache: `rgb` is a frame the source keeps (a short looping clip): keep its
                resized view too, so each frame is resized once, not once per loop.
        """
        width, height = self.framesize
        if not cache:
            return self._readout(self._view(rgb, width, height))
        key = (id(rgb), width, height, self.window, self.hmirror, self.vflip)
        hit = self._views.get(key)
        if hit is not None and hit[0] is rgb:
            view = hit[1]
        else:
            view = self._view(rgb, width, height)
            self._views[key] = (rgb, view)  # the source keeps rgb alive, so id() is unique
        return self._readout(view)

    def _view(self, rgb: np.ndarray, width: int, height: int) -> np.ndarray:
        import cv2

        if getattr(self.frames, "spans_sensor", True):
            # a scene spanning the sensor array: read out the window, then scale it
            src_h, src_w = rgb.shape[:2]
            crop_w = max(1, round(src_w * self.window[0]))
            crop_h = max(1, round(src_h * self.window[1]))
            x0, y0 = (src_w - crop_w) // 2, (src_h - crop_h) // 2
            view = rgb[y0:y0 + crop_h, x0:x0 + crop_w]
            if view.shape[1] != width or view.shape[0] != height:
                shrinking = view.shape[1] > width
                view = cv2.resize(view, (width, height), interpolation=cv2.INTER_AREA if shrinking else cv2.INTER_LINEAR)
        elif rgb.shape[1] != width or rgb.shape[0] != height:
            # a recording of the camera's view: resized exactly as `balloon eval` resizes it
            view = cv2.resize(rgb, (width, height), interpolation=cv2.INTER_AREA)
        else:
            view = rgb
        if self.hmirror:
            view = view[:, ::-1]
        if self.vflip:
            view = view[::-1]
        return view

    def _readout(self, view: np.ndarray) -> np.ndarray:
        import cv2

        factors = self.chip.channel_factors()
        if np.all(factors == 1.0):  # neutral registers: the scene as it is (bit for bit)
            scaled = np.ascontiguousarray(view)
        else:
            scaled = np.clip(view.astype(np.float32) * factors, 0, 255).astype(np.uint8)
        if self.pixformat == GRAYSCALE:
            gray = (scaled[..., 0] * 0.299 + scaled[..., 1] * 0.587 + scaled[..., 2] * 0.114)
            return np.clip(gray + 0.5, 0, 255).astype(np.uint8)
        # RGB565 by truncation: r >> 3 << 11 | g >> 2 << 5 | b >> 3 (OpenCV's "BGR565" packing
        # of an RGB-ordered image is exactly that).
        packed = cv2.cvtColor(scaled, cv2.COLOR_RGB2BGR565)
        return packed.view(np.uint16).reshape(scaled.shape[:2])
