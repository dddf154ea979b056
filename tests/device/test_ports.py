"""Port selection rules (device.md §5) with an injected list_ports."""

from __future__ import annotations

import errno
from types import SimpleNamespace

import pytest
import serial

from balloon_cli.device import DeviceError, choose_port, list_cameras, open_port
from balloon_cli.device.emulator import Emulator, comports
from balloon_cli.device.ports import CameraPort, find_by_serial, is_camera


def port(device, vid, pid, serial_number=None):
    return SimpleNamespace(device=device, vid=vid, pid=pid, serial_number=serial_number,
                           description="", manufacturer=None, product=None)


NICLA_OLD = port("/dev/ttyACM0", 0x2341, 0x045F, "AAA")
NICLA_NEW = port("/dev/ttyACM1", 0x2341, 0x055F, "BBB")
NICLA_DFU = port("/dev/ttyACM2", 0x2341, 0x035F)
PORTENTA = port("/dev/ttyACM3", 0x2341, 0x045B)
OPENMV_H7 = port("/dev/ttyACM4", 0x37C5, 0x1204)
FTDI = port("/dev/ttyUSB0", 0x0403, 0x6001)
NO_USB = SimpleNamespace(device="/dev/ttyS0", vid=None, pid=None)


@pytest.mark.parametrize(("vid", "pid", "expected"), [
    (0x2341, 0x045F, True), (0x2341, 0x055F, True), (0x2341, 0x025F, True), (0x2341, 0x035F, False),
    (0x2341, 0x045B, False), (0x2341, 0x0466, False), (0x1209, 0xABD1, True), (0x37C5, 0x1204, True),
    (0x0483, 0xDF11, False), (None, None, False),
])
def test_vid_pid_rule(vid, pid, expected):
    assert is_camera(vid, pid) is expected


def test_list_cameras_filters_and_returns_frozen_dataclasses():
    cams = list_cameras(lambda: [FTDI, NICLA_NEW, NO_USB, PORTENTA, NICLA_DFU, NICLA_OLD])
    assert [c.device for c in cams] == ["/dev/ttyACM0", "/dev/ttyACM1"]
    assert cams[0] == CameraPort("/dev/ttyACM0", 0x2341, 0x045F, "AAA")
    with pytest.raises(AttributeError):
        cams[0].device = "x"  # type: ignore[misc]
    assert cams[0].describe() == "/dev/ttyACM0 (Nicla Vision 2341:045F, serial AAA)"


def test_zero_candidates_is_an_error_with_a_hint():
    with pytest.raises(DeviceError, match="no camera found") as info:
        choose_port(env={}, list_ports=lambda: [FTDI, PORTENTA])
    assert "--port" in info.value.hint and "emu://nicla" in info.value.hint


def test_dfu_only_is_explained():
    with pytest.raises(DeviceError, match="DFU bootloader"):
        choose_port(env={}, list_ports=lambda: [NICLA_DFU])


def test_one_candidate_is_chosen():
    assert choose_port(env={}, list_ports=lambda: [FTDI, NICLA_OLD]) == "/dev/ttyACM0"
    assert choose_port("auto", env={}, list_ports=lambda: [OPENMV_H7]) == "/dev/ttyACM4"


def test_two_candidates_list_them_and_ask_for_port():
    with pytest.raises(DeviceError) as info:
        choose_port(env={}, list_ports=lambda: [NICLA_OLD, NICLA_NEW])
    assert info.value.message == ("2 cameras found: /dev/ttyACM0 (Nicla Vision 2341:045F, serial AAA), "
                                  "/dev/ttyACM1 (Nicla Vision 2341:055F, serial BBB)")
    assert info.value.hint == "pass --port DEVICE to choose one"


def test_precedence_explicit_then_env_then_autodetect():
    never = lambda: pytest.fail("list_ports must not be called")  # noqa: E731
    assert choose_port("/dev/ttyX", env={"BALLOON_PORT": "/dev/ttyY"}, list_ports=never) == "/dev/ttyX"
    assert choose_port(None, env={"BALLOON_PORT": " /dev/ttyY "}, list_ports=never) == "/dev/ttyY"
    assert choose_port(None, env={"BALLOON_PORT": ""}, list_ports=lambda: [NICLA_OLD]) == "/dev/ttyACM0"


def test_env_is_read_from_os_environ_by_default(monkeypatch):
    monkeypatch.setenv("BALLOON_PORT", "emu://nicla")
    assert choose_port() == "emu://nicla"


def test_emulated_boards_look_like_a_nicla_to_list_ports():
    board = Emulator(pid=0x055F)
    board.power_on()
    (cam,) = list_cameras(comports)
    assert (cam.vid, cam.pid, cam.serial_number) == (0x2341, 0x055F, board.serial_number)
    assert len(cam.serial_number) == 24
    assert find_by_serial(board.serial_number.lower(), comports) == cam.device
    board.power_off()
    assert list_cameras(comports) == []


@pytest.mark.parametrize(("exc", "message", "hint_word"), [
    (serial.SerialException(errno.EACCES, "could not open port /dev/ttyACM0: [Errno 13] Permission denied"),
     "permission denied opening /dev/ttyACM0", "dialout"),
    (serial.SerialException("Could not exclusively lock port /dev/ttyACM0: [Errno 11]"),
     "/dev/ttyACM0 is busy", "another program"),
    (serial.SerialException(errno.ENOENT, "could not open port /dev/ttyACM0: [Errno 2] No such file"),
     "no such port /dev/ttyACM0", "balloon ports"),
])
def test_open_errors_are_translated(monkeypatch, exc, message, hint_word):
    class Failing:
        def __init__(self, *a, **k):
            pass

        def open(self):
            raise exc

    monkeypatch.setattr(serial, "serial_for_url", lambda *a, **k: Failing())
    with pytest.raises(DeviceError) as info:
        open_port("/dev/ttyACM0")
    assert info.value.message == message
    assert hint_word in info.value.hint


def test_open_port_refuses_1200_before_touching_the_port(monkeypatch):
    monkeypatch.setattr(serial, "serial_for_url", lambda *a, **k: pytest.fail("must not open"))
    with pytest.raises(DeviceError, match="DFU bootloader"):
        open_port("/dev/ttyACM0", 1200)
