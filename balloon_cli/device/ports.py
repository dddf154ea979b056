"""Finding and opening the camera's serial port (USB VID:PID rules of device.md §5).

Selection order: an explicit ``--port`` value, then the ``BALLOON_PORT`` environment variable,
then auto-detection among ``serial.tools.list_ports`` entries that look like a Nicla Vision (or
another OpenMV camera). ``list_ports`` is injectable everywhere so the rules are testable.
"""

from __future__ import annotations

import errno
import logging
import os
from dataclasses import dataclass
from typing import Callable, Iterable, Mapping

import serial

from .errors import DeviceError

log = logging.getLogger(__name__)

ENV_PORT = "BALLOON_PORT"
DEFAULT_BAUDRATE = 115_200
ARDUINO_VID = 0x2341
NICLA_PID_LOW_BYTE = 0x5F
NICLA_DFU_PID = 0x035F
OPENMV_OLD = (0x1209, 0xABD1)  # OpenMV Cams, firmware <= v4.5
OPENMV_VID = 0x37C5  # OpenMV Cams, firmware >= v4.6

REFUSED_BAUDRATES = {
    1200: "1200 baud is the USB 'touch' that reboots the Nicla Vision into its DFU bootloader",
    921_600: "921600 baud switches OpenMV firmware from the REPL to the IDE debug protocol",
    12_000_000: "12000000 baud switches OpenMV firmware from the REPL to the IDE debug protocol",
}

ListPorts = Callable[[], Iterable]


@dataclass(frozen=True)
class CameraPort:
    """One serial port that looks like an OpenMV camera.

    Attributes:
        device: what to pass to ``--port`` (``/dev/ttyACM0``, ``COM5``, ``emu://…``).
        vid, pid: USB vendor and product id.
        serial_number: the USB serial (the MCU's unique id), used to reconnect after a reset.
        description: the OS's description of the port.
    """

    device: str
    vid: int
    pid: int
    serial_number: str | None = None
    description: str = ""
    manufacturer: str | None = None
    product: str | None = None

    @property
    def board(self) -> str:
        """``"Nicla Vision"`` or ``"OpenMV Cam"``."""
        return "Nicla Vision" if self.vid == ARDUINO_VID else "OpenMV Cam"

    def describe(self) -> str:
        """One line for listings, e.g. ``/dev/ttyACM0 (Nicla Vision 2341:045F, serial 3E00…)``."""
        serial_text = f", serial {self.serial_number}" if self.serial_number else ""
        return f"{self.device} ({self.board} {self.vid:04X}:{self.pid:04X}{serial_text})"


def is_camera(vid: int | None, pid: int | None) -> bool:
    """True for a Nicla Vision running OpenMV (any Arduino PID with low byte 0x5F except DFU),
    or an OpenMV Cam (1209:ABD1, 37C5:*).

    Example:
        >>> is_camera(0x2341, 0x045F), is_camera(0x2341, 0x035F), is_camera(0x2341, 0x045B)
        (True, False, False)
    """
    if vid is None or pid is None:
        return False
    if vid == ARDUINO_VID:
        return (pid & 0xFF) == NICLA_PID_LOW_BYTE and pid != NICLA_DFU_PID
    return (vid, pid) == OPENMV_OLD or vid == OPENMV_VID


def _default_list_ports() -> list:
    from serial.tools import list_ports

    return list(list_ports.comports())


def list_cameras(list_ports: ListPorts | None = None) -> list[CameraPort]:
    """The connected cameras, sorted by device name.

    Args:
        list_ports: returns pyserial ``ListPortInfo``-like objects (default:
            ``serial.tools.list_ports.comports``; pass ``emulator.comports`` for emulated boards).

    Example:
        >>> from balloon_cli.device.emulator import Emulator, comports
        >>> board = Emulator(); board.power_on()
        >>> [c.board for c in list_cameras(comports)]
        ['Nicla Vision']
        >>> board.power_off()
    """
    ports = (list_ports or _default_list_ports)()
    cameras = [
        CameraPort(device=p.device, vid=p.vid, pid=p.pid, serial_number=getattr(p, "serial_number", None),
                   description=getattr(p, "description", "") or "", manufacturer=getattr(p, "manufacturer", None),
                   product=getattr(p, "product", None))
        for p in ports if is_camera(getattr(p, "vid", None), getattr(p, "pid", None))
    ]
    return sorted(cameras, key=lambda c: c.device)


def choose_port(port: str | None = None, *, env: Mapping[str, str] | None = None,
                list_ports: ListPorts | None = None) -> str:
    """Pick the port to open: ``port`` (unless None/"auto"), then ``$BALLOON_PORT``, then the one
    connected camera.

    Raises:
        DeviceError: no camera, or more than one (the message lists them).

    Example:
        >>> choose_port("emu://nicla")
        'emu://nicla'
    """
    if port and port != "auto":
        log.info("port %s (from --port)", port)
        return port
    env = os.environ if env is None else env
    if env.get(ENV_PORT, "").strip():
        log.info("port %s (from $%s)", env[ENV_PORT].strip(), ENV_PORT)
        return env[ENV_PORT].strip()
    ports = list((list_ports or _default_list_ports)())
    cameras = list_cameras(lambda: ports)
    if len(cameras) == 1:
        log.info("port %s (auto-detected: %s)", cameras[0].device, cameras[0].describe())
        return cameras[0].device
    if not cameras:
        in_dfu = [p.device for p in ports
                  if getattr(p, "vid", None) == ARDUINO_VID and getattr(p, "pid", None) == NICLA_DFU_PID]
        if in_dfu:
            raise DeviceError("no camera found: a Nicla Vision is in its DFU bootloader",
                              "press its reset button once (or re-flash OpenMV), then retry")
        raise DeviceError(
            "no camera found",
            f"plug the Nicla Vision in with a data USB cable, or pass --port (or set {ENV_PORT}); "
            "to use the emulator pass --port emu://nicla",
        )
    listing = ", ".join(c.describe() for c in cameras)
    raise DeviceError(f"{len(cameras)} cameras found: {listing}", "pass --port DEVICE to choose one")


def check_baudrate(baudrate: int) -> None:
    """Refuse the baud rates that take the camera out of its REPL.

    Raises:
        DeviceError: for 1200 (bootloader), 921600 or 12000000 (IDE debug protocol).
    """
    if baudrate in REFUSED_BAUDRATES:
        raise DeviceError(f"refusing to open the camera at {baudrate} baud: {REFUSED_BAUDRATES[baudrate]}",
                          f"use the default {DEFAULT_BAUDRATE} baud")


def open_port(device: str, baudrate: int = DEFAULT_BAUDRATE, *, timeout: float = 0.05,
              check: bool = True):
    """Open ``device`` (a path or any pyserial URL, including ``emu://``) for the raw REPL.

    ``check=False`` skips the refusal of the camera's special USB rates (for a UART, where
    921600 is only a line rate).

    Returns:
        an open pyserial port object.

    Raises:
        DeviceError: a refused baud rate, no such port, permission denied (with the ``dialout``
            hint on Linux), or the port is busy.
    """
    if check:
        check_baudrate(baudrate)
    from . import protocol_emu  # noqa: F401  (registers emu:// even if only this module is used)

    try:
        port = serial.serial_for_url(device, baudrate=baudrate, timeout=timeout, exclusive=True,
                                     do_not_open=True)
        port.open()
        from .trace import TracedPort, tracing

        sink = tracing()
        return TracedPort(port, sink) if sink is not None else port
    except ValueError as exc:
        raise DeviceError(f"cannot open {device}: {exc}", "pass a device path like /dev/ttyACM0 or a URL like emu://nicla") from None
    except (serial.SerialException, OSError) as exc:
        raise _open_error(device, exc) from None


def _open_error(device: str, exc: Exception) -> DeviceError:
    code = getattr(exc, "errno", None)
    text = str(exc)
    if code in (errno.EACCES, errno.EPERM) or "Permission denied" in text:
        return DeviceError(
            f"permission denied opening {device}",
            "on Linux add yourself to the dialout group (sudo usermod -aG dialout $USER), then log out and in",
        )
    if code == errno.EBUSY or "exclusively lock" in text or "busy" in text.lower():
        return DeviceError(f"{device} is busy",
                           "it may be in use by another program (OpenMV IDE, mpremote, a serial monitor)")
    if code in (errno.ENOENT, errno.ENODEV, errno.ENXIO) or "No such file" in text:
        return DeviceError(f"no such port {device}", "check the cable, or list cameras with 'balloon ports'")
    return DeviceError(f"cannot open {device}: {text}")


def find_by_serial(serial_number: str, list_ports: ListPorts | None = None) -> str | None:
    """The device of the connected camera with this USB serial number, or None."""
    for camera in list_cameras(list_ports):
        if camera.serial_number and camera.serial_number.upper() == serial_number.upper():
            return camera.device
    return None
