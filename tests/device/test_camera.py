"""The emulated GC2145 and the fake sensor/csi/time/image modules (device.md §6)."""

from __future__ import annotations

import time

import numpy as np
import pytest

from balloon_cli.device import RemoteError, open_transport
from balloon_cli.device.emulator.camera import RGB565, Camera
from balloon_cli.device.emulator.gc2145 import EXPOSURE_DEFAULT, GAIN_DEFAULT, GC2145
from balloon_cli.device.emulator.hardware import VirtualClock

WARNING = b"\x1b[31mWARNING: Auto Gain control is not supported by this image sensor.\x1b[0m\r\n"
SETUP = ("import sensor, time\nsensor.reset()\nsensor.set_pixformat(sensor.RGB565)\n"
         "sensor.set_framesize(sensor.QVGA)\n")


def write_exposure(chip: GC2145, lines: int) -> None:
    chip.write(0xFE, 0)
    chip.write(0x03, lines >> 8)
    chip.write(0x04, lines & 0xFF)


def test_page_select_register_keeps_pages_apart():
    chip = GC2145()
    chip.write(0xFE, 1)
    chip.write(0xB0, 0x12)  # page 1 (lens shading), not the global gain
    assert chip.read(0xFE) == 1 and chip.read(0xB0) == 0x12
    chip.write(0xFE, 0)
    assert chip.read(0xB0) == GAIN_DEFAULT
    chip.write(0xFE, 0x80)  # bit7: soft reset
    chip.write(0xFE, 1)
    assert chip.read(0xB0) == 0


def test_auto_exposure_drifts_back_to_neutral_only_while_enabled():
    chip = GC2145()
    write_exposure(chip, 2 * EXPOSURE_DEFAULT)
    chip.set_ae(False)
    chip.advance(5000)
    assert chip.exposure_lines == 2 * EXPOSURE_DEFAULT  # frozen: stays where it was written
    chip.set_ae(True)
    chip.advance(100)
    partial = chip.exposure_lines
    assert EXPOSURE_DEFAULT < partial < 2 * EXPOSURE_DEFAULT
    chip.advance(10_000)
    assert chip.exposure_lines == EXPOSURE_DEFAULT


def test_auto_white_balance_drifts_channel_gains():
    chip = GC2145()
    chip.write(0xFE, 0)
    chip.write(0xB3, 0x60)
    chip.set_awb(False)
    chip.advance(3000)
    assert chip.read(0xB3) == 0x60
    chip.set_awb(True)
    chip.advance(10_000)
    assert chip.read(0xB3) == 0x40


def test_registers_scale_the_frames():
    camera = Camera(VirtualClock())
    camera.reset()
    camera.pixformat = RGB565
    camera.set_framesize(160, 120)
    camera.chip.set_ae(False)
    base = camera.snapshot()
    write_exposure(camera.chip, EXPOSURE_DEFAULT // 2)
    darker = camera.snapshot()
    green = lambda f: ((f >> 5) & 0x3F).astype(float).mean()  # noqa: E731
    assert green(darker) == pytest.approx(green(base) / 2, rel=0.08)
    camera.chip.write(0xB5, 0x20)  # halve blue
    bluer = camera.snapshot()
    assert (bluer & 0x1F).mean() < (darker & 0x1F).mean()


def test_fov_wide_applies_at_the_next_framesize():
    camera = Camera(VirtualClock())
    camera.reset()
    camera.set_framesize(320, 240)
    assert camera.window == (0.6, 0.6)
    camera.fov_wide = True
    assert camera.window == (0.6, 0.6)
    camera.set_framesize(320, 240)
    assert camera.window == (1.0, 1.0)
    camera.reset()
    assert camera.fov_wide is False


def test_snapshot_advances_virtual_time_one_frame():
    clock = VirtualClock()
    camera = Camera(clock, fps=20)
    camera.reset()
    camera.pixformat = RGB565
    camera.set_framesize(80, 60)
    t0 = clock.ms
    for _ in range(10):
        camera.snapshot()
    assert clock.ms - t0 == pytest.approx(500, abs=50)


def test_setter_warnings_and_getter_errors_over_the_repl(transport):
    out, err = transport.exec_raw(SETUP + "sensor.set_auto_gain(False)\nprint(sensor.set_auto_gain(True, gain_db=3))")
    assert err == b""
    assert out == WARNING + WARNING + b"None\r\n"
    assert transport.exec("sensor.set_auto_gain(False)") == b"WARNING: Auto Gain control is not supported by this image sensor.\n"
    for getter in ("get_gain_db", "get_exposure_us", "get_rgb_gain_db"):
        with pytest.raises(RemoteError) as info:
            transport.exec(f"sensor.{getter}()")
        assert info.value.exc_type == "RuntimeError"
        assert info.value.exc_message == "The requested operation is not supported by the image sensor."


def test_auto_exposure_setter_only_toggles_the_aec_bit(transport):
    transport.exec(SETUP + "sensor.__write_reg(0xfe, 1)\nsensor.set_auto_exposure(False, exposure_us=1000)")
    assert transport.eval("sensor.__read_reg(0xfe)") == 0  # the driver selects page 0 itself
    assert transport.eval("sensor.__read_reg(0xb6) & 1") == 0
    assert transport.eval("(sensor.__read_reg(0x03) << 8) | sensor.__read_reg(0x04)") == EXPOSURE_DEFAULT
    transport.exec("sensor.set_auto_whitebal(False, rgb_gain_db=(1, 2, 3))")
    assert transport.eval("(sensor.__read_reg(0x82) >> 1) & 1") == 0
    transport.exec("sensor.reset()")  # reloads the default table
    assert transport.eval("(sensor.__read_reg(0xb6) & 1, (sensor.__read_reg(0x82) >> 1) & 1)") == (1, 1)


def test_gain_lock_like_the_seed_freezes_written_registers(transport):
    transport.exec(SETUP + "sensor.skip_frames(time=2000)\nsensor.set_auto_whitebal(False)\n"
                   "sensor.set_auto_exposure(False)\nsensor.__write_reg(0xfe, 0)\n"
                   "sensor.__write_reg(0xb0, 0x70)\nsensor.skip_frames(time=2000)")
    assert transport.eval("sensor.__read_reg(0xb0)") == 0x70
    transport.exec("sensor.set_auto_exposure(True)\nsensor.skip_frames(time=3000)")
    assert transport.eval("sensor.__read_reg(0xb0)") == GAIN_DEFAULT


def test_csi_object_api(transport):
    transport.exec("import csi\nc = csi.CSI()\nc.reset()\nc.pixformat(csi.RGB565)\n"
                   "c.ioctl(csi.IOCTL_SET_FOV_WIDE, True)\nc.framesize(csi.HQVGA)\nimg = c.snapshot(time=100)")
    assert transport.eval("(img.width(), img.height(), c.__read_reg(0xb0))") == (240, 160, GAIN_DEFAULT)
    with pytest.raises(RemoteError, match="not supported by the image sensor"):
        transport.exec("c.gain_db()")
    assert b"WARNING: Auto Gain" in transport.exec("c.auto_gain(False)")


def test_time_is_virtual_and_deterministic(transport, monkeypatch):
    slept = []  # wall-time sleeps anywhere in this process (the emulator runs in it)
    real_sleep = time.sleep
    monkeypatch.setattr(time, "sleep", lambda s: (slept.append(s), real_sleep(s))[1])
    value = transport.eval("(lambda t, a: (t.sleep_ms(60_000), t.ticks_diff(t.ticks_ms(), a))[1])"
                           "(__import__('time'), __import__('time').ticks_ms())")
    assert value == 60_000
    assert transport.port.emulator.hardware.clock.ms >= 60_000
    assert not [s for s in slept if s >= 1.0]  # the minute passed in virtual time only
    assert transport.eval("__import__('time').ticks_add(2**30 - 1, 2)") == 1
    fps = transport.eval("(lambda s, c: (s.reset(), s.set_pixformat(s.RGB565), s.set_framesize(s.QQVGA),"
                         " [c.tick() or s.snapshot() for _ in range(3)], c.fps())[4])"
                         "(__import__('sensor'), __import__('time').clock())")
    assert fps == pytest.approx(30.0)  # the default virtual frame rate, one frame per tick


def test_clock_fps_measures_virtual_frame_rate():
    with open_transport("emu://nicla?fps=15", timeout=5.0) as t:
        t.exec(SETUP + "clock = time.clock()\nfor i in range(5):\n    clock.tick()\n    img = sensor.snapshot()")
        assert t.eval("round(clock.fps())") == 15


def test_boards_identify_as_nicla(transport):
    assert transport.eval("__import__('omv').board_type()") == "NICLAV"
    assert transport.eval("__import__('omv').arch()") == "NICLAV H7 1024"
    assert transport.eval("__import__('omv').version_string()") == "4.8.1"
    uid = transport.eval("__import__('machine').unique_id()")
    assert uid.hex().upper() == transport.serial_number
    transport.exec("import pyb\nled = pyb.LED(3)\nled.on()\nled.toggle()\nled.toggle()")
    assert transport.port.emulator.hardware.leds[3] is True


def test_image_module_uses_imlib_statistics(transport):
    from balloon_cli import imlib

    transport.exec(SETUP + "img = sensor.snapshot()\ns = img.get_statistics(roi=(10, 20, 30, 40))")
    board = transport.port.emulator
    got = transport.eval("(s.l_mean(), s.a_mean(), s.b_mean())")
    frame = transport.eval("bytes(img.bytearray())")
    rgb565 = np.frombuffer(frame, "<u2").reshape(240, 320)
    ref = imlib.statistics(imlib.rgb565_to_lab(rgb565), (10, 20, 30, 40))
    assert got == (ref.l_mean, ref.a_mean, ref.b_mean)
    assert board.hardware.camera.frame_count >= 1


def test_mask_morphology_and_find_blobs(transport):
    transport.exec("import image\nm = image.Image(80, 60, image.GRAYSCALE)\nm.clear()\n"
                   "m.draw_rectangle(10, 10, 20, 16, 255, fill=True)\nm.draw_rectangle(50, 30, 3, 3, 255, fill=True)\n"
                   "m.binary([(127, 255)])\nm.close(2)\nm.open(2)\n"
                   "bs = m.find_blobs([(127, 255)], pixels_threshold=50, area_threshold=50, merge=True)")
    blobs = transport.eval("[(b.x(), b.y(), b.w(), b.h(), b.pixels(), b.area(), b.cx(), b.cy(), b.rect()) for b in bs]")
    assert blobs == [(10, 10, 20, 16, 320, 320, 20, 18, (10, 10, 20, 16))]
    assert transport.eval("[(b.density(), b.solidity(), 0 <= b.elongation() <= 1) for b in bs]") == [(1.0, 1.0, True)]


def test_compress_base64_and_save_bmp(transport):
    transport.exec(SETUP + "import binascii\nimg = sensor.snapshot()\nj = img.compress(quality=60)\n"
                   "b64 = binascii.b2a_base64(j)\nimg.save('/flash/snap.bmp')")
    assert transport.eval("bytes(j[:2])") == b"\xff\xd8"
    bmp = transport.port.emulator.fs.read_bytes("snap.bmp")
    assert bmp[:2] == b"BM" and len(bmp) == 14 + 40 + 12 + 320 * 240 * 2
