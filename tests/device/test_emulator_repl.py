"""Byte-exact transcripts of the emulated firmware's REPL (pyexec.c, device.md §3–4)."""

from __future__ import annotations

import pytest

from balloon_cli.device.emulator import Emulator, LinkDown
from balloon_cli.device.emulator.repl import BANNER

from .conftest import read_until

FRIENDLY = (b"OpenMV v4.8.1; MicroPython v1.25.0; Arduino Nicla Vision with STM32H747\r\n"
            b'Type "help()" for more information.\r\n>>> ')
RAW = b"raw REPL; CTRL-B to exit\r\n>"


@pytest.fixture
def link():
    board = Emulator()
    board.fs.remove("/flash/main.py")  # boot straight into the REPL: a deterministic transcript
    board.power_on()
    link = board.attach()
    yield link
    board.power_off()


def test_banner_text():
    assert BANNER == "OpenMV v4.8.1; MicroPython v1.25.0; Arduino Nicla Vision with STM32H747"


def test_friendly_and_raw_repl_transcript(link):
    link.write(b"\x02")  # ctrl-B at the friendly prompt: banner again
    assert read_until(link, b">>> ") == b"\r\n" + FRIENDLY
    link.write(b"1+2\r")  # echo, then the repr of the expression
    assert read_until(link, b">>> ") == b"1+2\r\n3\r\n>>> "
    link.write(b"\x01")  # ctrl-A: enter raw REPL
    assert read_until(link, b">") == b"\r\n" + RAW
    link.write(b"print('a\\nb')\x04")  # code, ctrl-D
    assert read_until(link, b">") == b"OKa\r\nb\r\n\x04\x04>"
    link.write(b"1/0\x04")
    assert read_until(link, b"\x04>") == (b"OK\x04Traceback (most recent call last):\r\n"
                                          b'  File "<stdin>", line 1, in <module>\r\n'
                                          b"ZeroDivisionError: divide by zero\r\n\x04>")
    link.write(b"\x01")  # ctrl-A inside raw REPL: banner again, no leading newline
    assert read_until(link, b">") == RAW
    link.write(b"\x04")  # ctrl-D on an empty line: soft reset, stays raw
    assert read_until(link, RAW) == b"OK\r\nMPY: soft reboot\r\n" + RAW
    link.write(b"\x02")  # ctrl-B: back to friendly
    assert read_until(link, b">>> ") == b"\r\n" + FRIENDLY


def test_raw_paste_transcript_with_window_increments(link):
    link.write(b"\x01")
    read_until(link, RAW)
    link.write(b"\x05A\x01")  # ctrl-E 'A' ctrl-A: raw-paste request
    assert read_until(link, b"\x80\x00\x01") == b"R\x01\x80\x00\x01"  # window 128, +1 window free
    code = b"x = '" + b"y" * 250 + b"'\nprint(len(x))"  # 265 bytes: two window increments
    link.write(code[:256])
    assert read_until(link, b"\x01\x01") == b"\x01\x01"
    link.write(code[256:] + b"\x04")
    assert read_until(link, b">") == b"\x04250\r\n\x04\x04>"


def test_raw_paste_refused_when_disabled():
    board = Emulator(raw_paste=False)
    board.fs.remove("/flash/main.py")
    board.power_on()
    link = board.attach()
    link.write(b"\x01")
    read_until(link, RAW)
    link.write(b"\x05A\x01")
    assert read_until(link, b">") == b"R\x00>"
    board.power_off()


def test_main_py_runs_at_power_on_and_ctrl_c_soft_reboots_into_repl():
    board = Emulator()
    board.fs.write_bytes("main.py", b"import time\nprint('main started')\nwhile True:\n    time.sleep_ms(10)\n")
    board.power_on()
    link = board.attach()
    link.write(b"\x03")
    out = read_until(link, b">>> ")
    assert out.startswith(b"Traceback (most recent call last):\r\n  File \"main.py\", line ")
    assert out.endswith(b"KeyboardInterrupt: \r\nMPY: soft reboot\r\n" + FRIENDLY)
    assert board.hardware.clock.ms > 0  # virtual time passed while it looped
    board.power_off()


def test_machine_reset_reboots_and_reruns_main():
    board = Emulator()
    board.fs.write_bytes("main.py", b"open('boots.txt', 'a').write('b')\n")
    board.power_on()
    link = board.attach()
    link.write(b"\x01")
    read_until(link, RAW)
    link.write(b"import machine\nmachine.reset()\x04")
    with pytest.raises(LinkDown):  # the USB link drops
        for _ in range(100):
            link.read(100, 0.05)
    new_link = board.attach()  # waits until the board has re-enumerated
    assert new_link.alive and board.boots == 2
    assert board.fs.read_bytes("boots.txt") == b"bb"
    board.power_off()


def test_set_line_coding_1200_sends_the_board_to_the_bootloader():
    board = Emulator()
    board.power_on()
    board.attach().set_baudrate(1200)
    assert not board.powered


def test_ide_baud_silences_the_repl():
    board = Emulator()
    board.fs.remove("/flash/main.py")
    board.power_on()
    link = board.attach()
    link.set_baudrate(921_600)
    link.write(b"\x02")
    assert link.read(100, 0.2) == b""
    link.set_baudrate(115_200)
    link.write(b"\x02")
    assert read_until(link, b">>> ").endswith(FRIENDLY)
    board.power_off()
