"""What the emulated camera sees: a looping video file, or a synthetic scene (RGB888 frames)."""

from __future__ import annotations

import math

import numpy as np

DEFAULT_FPS = 30.0
#: Decoded frames kept per video (about 230 kB each at 320x240).
CACHED_FRAMES = 128


class VideoFrames:
    """Frames of a video file or of images, looped forever, decoded as ``balloon eval`` does.

    A video goes through ``cv2.VideoCapture``; an image sequence pattern
    (``frames/image_%04d.jpg``), a directory or a glob of images is listed by
    :func:`balloon_cli.video.open_source` (natural order, gaps allowed) and each file read with
    ``cv2.imread``, so the emulated camera sees exactly the pixels `balloon eval` sees.

    Such a recording is the camera's view at the script's frame size and field of view, so
    the camera resizes it (``cv2.INTER_AREA``) instead of cropping a readout window from it
    (``spans_sensor`` is False).

    Args:
        path: a video file, an image-sequence pattern, a directory or a glob of images.
        fps: frames per second in virtual time (default: the video's, else 30).

    Raises:
        ValueError: the file cannot be opened or has no frames.
    """

    spans_sensor = False

    def __init__(self, path: str, fps: float | None = None) -> None:
        import cv2

        self._cv2 = cv2
        self.path = path
        self._cache: dict[int, np.ndarray] = {}
        self._files = _image_files(path)
        if self._files is not None:
            self.fps = float(fps or DEFAULT_FPS)
            self._length = len(self._files)
            self._next = 0
            self._last_index = 0
            self._last = self._read_file(0)
            return
        self._cap = cv2.VideoCapture(path)
        if not self._cap.isOpened():
            raise ValueError(f"cannot open video {path!r}")
        file_fps = self._cap.get(cv2.CAP_PROP_FPS) or 0.0
        self.fps = float(fps or (file_fps if 0 < file_fps < 1000 else DEFAULT_FPS))
        self._next = 0  # index of the frame the capture reads next (within one loop)
        self._length: int | None = None
        self._last: np.ndarray | None = None
        self._last_index = -1
        first = self._read()
        if first is None:
            raise ValueError(f"video {path!r} has no frames")
        self._last, self._last_index = first, 0

    def _read(self) -> np.ndarray | None:
        ok, bgr = self._cap.read()
        if not ok or bgr is None:
            return None
        self._next += 1
        return self._cv2.cvtColor(bgr, self._cv2.COLOR_BGR2RGB)

    def _rewind(self) -> None:
        self._cap.release()
        self._cap = self._cv2.VideoCapture(self.path)
        self._next = 0

    def _read_file(self, index: int) -> np.ndarray:
        bgr = self._cv2.imread(self._files[index], self._cv2.IMREAD_COLOR)
        if bgr is None:
            raise ValueError(f"cannot decode image {self._files[index]}")
        return self._cv2.cvtColor(bgr, self._cv2.COLOR_BGR2RGB)

    def frame(self, index: int) -> np.ndarray:
        """Frame ``index`` (modulo the video's length), RGB uint8 (H, W, 3).

        The first CACHED_FRAMES frames are kept once decoded, so a short looping clip is
        decoded once (and the same index always gives the same array object).
        """
        if self._length is not None:
            index %= self._length
        cached = self._cache.get(index)
        if cached is not None:
            return cached
        frame = self._decode(index)
        if index < CACHED_FRAMES:
            self._cache[index] = frame
        return frame

    def keeps(self, index: int) -> bool:
        """True when frame `index` stays cached (the same array every time it is asked for)."""
        if self._length is not None:
            index %= self._length
        return index in self._cache

    def _decode(self, index: int) -> np.ndarray:
        if index == self._last_index and self._last is not None:
            return self._last
        if self._files is not None:
            self._last, self._last_index = self._read_file(index), index
            return self._last
        if index < self._next - 1 or (self._length is None and index < self._last_index):
            self._rewind()
        while self._next <= index:
            frame = self._read()
            if frame is None:
                self._length = self._next
                index %= self._length
                self._rewind()
                continue
            self._last, self._last_index = frame, self._next - 1
        return self._last

    def close(self) -> None:
        if self._files is None:
            self._cap.release()


def _image_files(path: str) -> list[str] | None:
    """The image files `path` names as `balloon eval` lists them, or None for a video."""
    from balloon_cli.errors import VideoError
    from balloon_cli.video import open_source

    try:
        source = open_source(path)
    except VideoError as exc:
        raise ValueError(str(exc)) from None
    return list(source.files) if source.kind == "images" else None


class SyntheticFrames:
    """A deterministic scene: a grey wall and floor, a green and a red balloon drifting around.

    Frames are 640×480 RGB uint8, a pure function of the frame index.
    """

    width, height = 640, 480
    spans_sensor = True  # the scene fills the sensor array: the readout window crops it

    def __init__(self, fps: float | None = None) -> None:
        self.fps = float(fps or DEFAULT_FPS)
        y = np.linspace(0.0, 1.0, self.height, dtype=np.float32)[:, None, None]
        x = np.linspace(0.0, 1.0, self.width, dtype=np.float32)[None, :, None]
        wall = np.array([168, 164, 156], np.float32) * (0.85 + 0.15 * x)
        floor = np.array([110, 96, 80], np.float32) * (0.9 + 0.1 * x)
        self._background = np.where(y < 0.7, wall, floor).astype(np.uint8)
        yy, xx = np.mgrid[0:self.height, 0:self.width]
        self._yy, self._xx = yy.astype(np.float32), xx.astype(np.float32)

    def balloons(self, index: int) -> list[tuple[float, float, float, tuple[int, int, int]]]:
        """(cx, cy, radius, rgb) of each balloon in frame ``index``."""
        t = index / self.fps
        green = (320 + 200 * math.sin(0.7 * t), 200 + 90 * math.sin(1.1 * t + 0.5), 48.0, (40, 170, 60))
        red = (320 + 220 * math.cos(0.5 * t), 150 + 60 * math.cos(0.9 * t), 36.0, (200, 40, 40))
        return [green, red]

    def frame(self, index: int) -> np.ndarray:
        img = self._background.copy()
        for cx, cy, r, rgb in self.balloons(index):
            x0, x1 = max(0, int(cx - r)), min(self.width, int(cx + r) + 2)
            y0, y1 = max(0, int(cy - r)), min(self.height, int(cy + r) + 2)
            if x0 >= x1 or y0 >= y1:
                continue
            d2 = (self._xx[y0:y1, x0:x1] - cx) ** 2 + (self._yy[y0:y1, x0:x1] - cy) ** 2
            inside = d2 <= r * r
            shade = np.clip(1.15 - 0.35 * np.sqrt(d2 / (r * r)), 0.6, 1.15)[..., None]
            colour = np.clip(np.array(rgb, np.float32) * shade, 0, 255).astype(np.uint8)
            img[y0:y1, x0:x1][inside] = colour[inside]
        return img

    def close(self) -> None:
        pass


def open_frames(video: str | None, fps: float | None = None):
    """A frame source: ``VideoFrames(video)`` or ``SyntheticFrames()`` when video is None."""
    return SyntheticFrames(fps) if video is None else VideoFrames(video, fps)
