"""``sensor`` (function API, every 4.x) and ``csi`` (v4.8 ``csi.CSI()`` object API) on a GC2145.

Mirrors the Nicla's driver (device.md §6): unsupported setters print the firmware's red
warning and return None; the gain/exposure/RGB-gain getters raise RuntimeError;
``set_auto_exposure``/``set_auto_whitebal`` only toggle the AEC/AWB bits; ``IOCTL_SET_FOV_WIDE``
takes effect at the next ``set_framesize``; ``reset()`` reloads the register table.
"""

from __future__ import annotations

from ..camera import BAYER, GRAYSCALE, JPEG, RGB565, YUV422
from .factory import new_module

FRAMESIZES = {
    "QQCIF": (88, 72), "QCIF": (176, 144), "CIF": (352, 288), "QQSIF": (88, 60), "QSIF": (176, 120),
    "SIF": (352, 240), "QQQQVGA": (40, 30), "QQQVGA": (80, 60), "QQVGA": (160, 120), "QVGA": (320, 240),
    "VGA": (640, 480), "HQQQQVGA": (30, 20), "HQQQVGA": (60, 40), "HQQVGA": (120, 80), "HQVGA": (240, 160),
    "HVGA": (480, 320), "B64X32": (64, 32), "B64X64": (64, 64), "B128X64": (128, 64),
    "B128X128": (128, 128), "B160X160": (160, 160), "B320X320": (320, 320), "LCD": (128, 160),
    "QQVGA2": (128, 160), "WVGA": (720, 480), "WVGA2": (752, 480), "SVGA": (800, 600), "XGA": (1024, 768),
    "WXGA": (1280, 768), "SXGA": (1280, 1024), "SXGAM": (1280, 960), "UXGA": (1600, 1200),
    "HD": (1280, 720), "FHD": (1920, 1080),
}
FRAMESIZE_IDS = {name: i + 1 for i, name in enumerate(FRAMESIZES)}
PIXFORMATS = {"RGB565": RGB565, "GRAYSCALE": GRAYSCALE, "BAYER": BAYER, "YUV422": YUV422, "JPEG": JPEG}
IOCTLS = {"IOCTL_SET_READOUT_WINDOW": 0x02, "IOCTL_GET_READOUT_WINDOW": 0x03,
          "IOCTL_SET_FOV_WIDE": 0x04, "IOCTL_GET_FOV_WIDE": 0x05}
GC2145_ID = 0x21
NOT_SUPPORTED = "The requested operation is not supported by the image sensor."
_RED, _RESET = "\x1b[31m", "\x1b[0m"


class _Driver:
    """The operations both modules share, on the board's :class:`Camera`."""

    def __init__(self, runtime) -> None:
        self.runtime = runtime
        self.camera = runtime.hardware.camera

    def warn(self, control: str) -> None:
        self.runtime.stdout.write(f"{_RED}WARNING: {control} control is not supported by this image sensor.{_RESET}\n")

    def reset(self) -> None:
        self.camera.reset()
        self.runtime.board.check()

    def set_pixformat(self, fmt: int) -> None:
        if fmt not in (RGB565, GRAYSCALE):
            raise ValueError("Pixel format is not supported")
        self.camera.pixformat = fmt

    def set_framesize(self, framesize: int) -> None:
        for name, ident in FRAMESIZE_IDS.items():
            if ident == framesize:
                width, height = FRAMESIZES[name]
                if width > 1600 or height > 1200:
                    raise ValueError("Frame size is not supported")
                self.camera.set_framesize(width, height)
                return
        raise ValueError("Invalid frame size")

    def get_framesize(self) -> int:
        for name, size in FRAMESIZES.items():
            if size == self.camera.framesize:
                return FRAMESIZE_IDS[name]
        return 0

    def snapshot(self):
        frame = self.camera.snapshot()
        self.runtime.board.check()
        return self.runtime.load_module("image").Image._wrap(frame)

    def skip_frames(self, n: int | None = None, time: int | None = None) -> None:
        if n is None and time is None:
            time = 300
        start = self.camera.clock.ms
        count = 0
        while True:
            if n is not None and count >= n:
                break
            if n is None and self.camera.clock.ms - start >= time:
                break
            self.camera.skip()
            self.runtime.board.check()
            count += 1

    def set_auto_gain(self, enable, gain_db=None, gain_db_ceiling=None) -> None:
        self.warn("Auto Gain")  # the GC2145 driver has no set_auto_gain

    def set_auto_exposure(self, enable, exposure_us=None) -> None:
        self.camera.chip.set_ae(bool(enable))  # exposure_us is ignored by the driver

    def set_auto_whitebal(self, enable, rgb_gain_db=None) -> None:
        self.camera.chip.set_awb(bool(enable))  # rgb_gain_db is ignored by the driver

    def unsupported_getter(self, *args, **kwargs):
        raise RuntimeError(NOT_SUPPORTED)

    def ioctl(self, request: int, *args):
        if request == IOCTLS["IOCTL_SET_FOV_WIDE"]:
            self.camera.fov_wide = bool(args[0]) if args else True
            return None
        if request == IOCTLS["IOCTL_GET_FOV_WIDE"]:
            return self.camera.fov_wide
        if request == IOCTLS["IOCTL_GET_READOUT_WINDOW"]:
            w, h = self.camera.window
            return (0, 0, round(w * 1600), round(h * 1200))
        if request == IOCTLS["IOCTL_SET_READOUT_WINDOW"]:
            return None
        raise RuntimeError("Sensor control failed.")

    def write_reg(self, addr: int, value: int) -> None:
        # The firmware's GC2145 path passes 8-bit address and data (uint8_t) to the I2C write
        # and ignores its result: a 16-bit address such as the seed's 0x3212 (meant for
        # another sensor) writes its low byte (0x12), as on the board.
        self.camera.chip.write(int(addr) & 0xFF, int(value) & 0xFF)

    def read_reg(self, addr: int) -> int:
        return self.camera.chip.read(int(addr) & 0xFF)

    def width(self) -> int:
        return self.camera.framesize[0] if self.camera.framesize else 0

    def height(self) -> int:
        return self.camera.framesize[1] if self.camera.framesize else 0

    def set_hmirror(self, enable) -> None:
        self.camera.hmirror = bool(enable)

    def set_vflip(self, enable) -> None:
        self.camera.vflip = bool(enable)


def _constants() -> dict:
    names = dict(PIXFORMATS)
    names.update(FRAMESIZE_IDS)
    names.update(IOCTLS)
    names["GC2145"] = GC2145_ID
    return names


def make_sensor(runtime):
    d = _Driver(runtime)
    module = new_module(
        "sensor", reset=d.reset, set_pixformat=d.set_pixformat, get_pixformat=lambda: d.camera.pixformat,
        set_framesize=d.set_framesize, get_framesize=d.get_framesize, snapshot=d.snapshot,
        skip_frames=d.skip_frames, set_auto_gain=d.set_auto_gain, get_gain_db=d.unsupported_getter,
        set_auto_exposure=d.set_auto_exposure, get_exposure_us=d.unsupported_getter,
        set_auto_whitebal=d.set_auto_whitebal, get_rgb_gain_db=d.unsupported_getter, ioctl=d.ioctl,
        width=d.width, height=d.height, get_id=lambda: GC2145_ID, set_hmirror=d.set_hmirror,
        set_vflip=d.set_vflip, get_hmirror=lambda: d.camera.hmirror, get_vflip=lambda: d.camera.vflip,
        set_brightness=lambda *a: d.warn("Brightness"), set_contrast=lambda *a: d.warn("Contrast"),
        set_saturation=lambda *a: d.warn("Saturation"), set_gainceiling=lambda *a: d.warn("Gain ceiling"),
        sleep=lambda enable: None, shutdown=lambda enable: None, flush=lambda: None,
        set_windowing=lambda *a: None, get_fb=lambda: None, **_constants(),
    )
    module.__dict__["__write_reg"] = d.write_reg
    module.__dict__["__read_reg"] = d.read_reg
    return module


def make_csi(runtime):
    class CSI:
        """v4.8 object API: ``csi0 = csi.CSI(); csi0.reset(); csi0.pixformat(csi.RGB565)`` …"""

        def __init__(self, cid=-1, delays=True, fb_size=None):
            self._d = _Driver(runtime)

        def reset(self, hard=True):
            self._d.reset()

        def pixformat(self, fmt=None):
            if fmt is None:
                return self._d.camera.pixformat
            self._d.set_pixformat(fmt)

        def framesize(self, size=None):
            if size is None:
                return self._d.get_framesize()
            self._d.set_framesize(size)

        def snapshot(self, time=None, frames=None, update=True, blocking=True):
            if time or frames:
                self._d.skip_frames(frames, time)
            return self._d.snapshot()

        def auto_gain(self, enable, gain_db=None, gain_db_ceiling=None):
            self._d.set_auto_gain(enable, gain_db, gain_db_ceiling)

        def auto_exposure(self, enable, exposure_us=None):
            self._d.set_auto_exposure(enable, exposure_us)

        def auto_whitebal(self, enable, rgb_gain_db=None):
            self._d.set_auto_whitebal(enable, rgb_gain_db)

        gain_db = exposure_us = rgb_gain_db = lambda self, *a, **k: self._d.unsupported_getter()

        def ioctl(self, request, *args):
            return self._d.ioctl(request, *args)

        def width(self):
            return self._d.width()

        def height(self):
            return self._d.height()

        def hmirror(self, enable=None):
            if enable is None:
                return self._d.camera.hmirror
            self._d.set_hmirror(enable)

        def vflip(self, enable=None):
            if enable is None:
                return self._d.camera.vflip
            self._d.set_vflip(enable)

        def id(self):
            return GC2145_ID

        def __repr__(self):
            return "<CSI GC2145>"

    setattr(CSI, "__write_reg", lambda self, addr, value: self._d.write_reg(addr, value))
    setattr(CSI, "__read_reg", lambda self, addr: self._d.read_reg(addr))
    return new_module("csi", CSI=CSI, **_constants())
