"""The emulated camera's header UART (UART4): the script's ``pyb.UART``/``machine.UART``, the
wire to the robot (``board.uart``), its host end through ``emu://nicla?serial=UID&bus=uart``,
and the second pty of ``balloon emulate``."""

from __future__ import annotations

import itertools
import signal
import subprocess
import sys
import time

import pytest
import serial
from serial.serialutil import SerialException

from balloon_cli.device import RemoteError, open_transport
from balloon_cli.device.emulator import registry
from balloon_cli.device.emulator.faults import FaultInjector, Faults
from balloon_cli.device.emulator.uart import HOST_BUFFER_LIMIT, UartConfig, UartWire, garble

_uids = itertools.count(0x200)
OPEN = "import pyb, machine, time\nu = pyb.UART(4, {baud})\n"


@pytest.fixture
def camera():
    """A board opened with keep=1 (as a robot test bench would) and its USB serial."""
    uid = f"3E00310019513330323{next(_uids):05X}"
    transport = open_transport(f"emu://nicla?uid={uid}&keep=1", timeout=5.0)
    yield transport, uid
    transport.close()


def robot_port(uid: str, options: str = "", **kwargs) -> serial.SerialBase:
    """The robot's end of the camera's UART."""
    kwargs.setdefault("timeout", 0.5)
    return serial.serial_for_url(f"emu://nicla?serial={uid}&bus=uart{options}", **kwargs)


def test_the_script_and_the_robot_talk_over_the_uart(camera):
    transport, uid = camera
    robot = robot_port(uid, baudrate=115200)
    transport.exec(OPEN.format(baud=115200))
    assert transport.eval("u.write(b'F,1,120,80\\n')") == 11
    assert transport.eval("u.write('text\\n')") == 5     # a str is written as UTF-8
    assert robot.readline() == b"F,1,120,80\n" and robot.readline() == b"text\n"
    assert robot.write(b"ARM\nrest") == 8
    assert transport.eval("u.any()") == 8
    assert transport.eval("u.readline()") == b"ARM\n"
    assert transport.eval("u.read(2)") == b"re"
    assert transport.eval("u.read()") == b"st"
    assert transport.eval("u.read()") is None and transport.eval("u.readline()") is None
    robot.write(b"xyz")
    assert transport.eval("(lambda b: (u.readinto(b), bytes(b)))(bytearray(5))") == \
        (3, b"xyz\x00\x00")
    board = transport.port.emulator
    assert board.uart.tx_bytes == 16 and board.uart.rx_bytes == 11
    robot.close()


def test_uart_objects_behave_as_on_the_stm32_port(camera):
    transport, uid = camera
    transport.exec("import pyb, machine, time")
    assert transport.eval("pyb.UART is machine.UART")
    assert transport.eval("repr(pyb.UART(4))") == "UART(4)"          # not initialised yet
    assert transport.eval("pyb.UART(4).write(b'x')") is None         # TX never ready: None
    transport.exec("u = machine.UART(4, 57600, timeout=50, timeout_char=3, flow=0, tx=1)")
    assert transport.eval("repr(pyb.UART(4))") == (
        "UART(4, baudrate=57600, bits=8, parity=None, stop=1, flow=0, timeout=50, "
        "timeout_char=3, rxbuf=64)")                                 # one shared peripheral
    # a read that finds too few bytes waits its timeout (virtual time), then takes what is there
    assert transport.eval("(lambda t: (u.read(5), time.ticks_diff(time.ticks_us(), t)))"
                          "(time.ticks_us())") == (None, 50_000)
    with pytest.raises(RemoteError, match="TypeError: 'baudrate' argument required"):
        transport.exec("u.init(bits=8)")
    with pytest.raises(RemoteError, match="unsupported combination of bits and parity"):
        transport.exec("u.init(9600, bits=7)")
    transport.exec("u.deinit()")
    assert transport.eval("u.write(b'x')") is None and transport.eval("u.any()") == 0


@pytest.mark.parametrize("expr", ["pyb.UART(2, 115200)", "machine.UART(1)", "machine.UART(0)"])
def test_only_bus_4_exists(camera, expr):
    transport, _ = camera
    transport.exec("import pyb, machine")
    bus = expr.split("(")[1].split(",")[0].rstrip(")")
    with pytest.raises(RemoteError) as info:
        transport.exec(expr)
    assert info.value.last_line == f"ValueError: UART({bus}) doesn't exist"


def test_the_rx_buffer_overflows_at_read_buf_len(camera):
    transport, uid = camera
    robot = robot_port(uid, baudrate=115200)
    transport.exec(OPEN.format(baud=115200))
    data = bytes(range(100))
    robot.write(data)
    wire = transport.port.emulator.uart
    assert transport.eval("u.any()") == 64 and wire.rx_overflow == 36
    assert transport.eval("u.read()") == data[:64]             # the first ones, the rest lost
    transport.exec("u.init(115200, read_buf_len=16)")
    robot.write(data)
    assert transport.eval("u.read()") == data[:16] and wire.rx_overflow == 36 + 84
    transport.exec("u.deinit()")
    robot.write(b"lost")                                       # nobody listens on the camera
    assert wire.rx_disabled == 4
    robot.close()


def test_bytes_are_lost_when_no_host_end_is_plugged_in(camera):
    transport, uid = camera
    wire = transport.port.emulator.uart
    transport.exec(OPEN.format(baud=115200))
    assert transport.eval("u.write(b'0123456789')") == 10      # no flow control: no waiting
    assert wire.tx_lost == 10
    robot = robot_port(uid, baudrate=115200, timeout=0.1)
    assert robot.read(100) == b""                               # they went nowhere
    transport.exec("u.write(b'seen')")
    assert robot.read(100) == b"seen"
    robot.close()
    transport.exec("u.write(b'after')")
    assert wire.tx_lost == 15 and wire.tx_bytes == 19


@pytest.mark.parametrize("baud, size", [(115200, 1152), (9600, 96), (921600, 9216)])
def test_a_write_takes_its_transmit_time_on_the_virtual_clock(camera, baud, size):
    transport, uid = camera
    robot = robot_port(uid, baudrate=baud)
    transport.exec(OPEN.format(baud=baud))
    clock = transport.port.emulator.hardware.clock
    before = clock.ms
    took = transport.eval(f"(lambda t: (u.write(b'x' * {size}), "
                          f"time.ticks_diff(time.ticks_us(), t)))(time.ticks_us())")
    assert took == (size, 100_000)                  # 10 bits a byte: 0.1 s at every rate
    assert clock.ms - before == pytest.approx(size * 10 / baud * 1000)
    assert robot.read(size) == b"x" * size
    robot.close()


def test_a_wrong_baud_rate_reads_garbage_both_ways(camera):
    transport, uid = camera
    robot = robot_port(uid)                         # pyserial's default: 9600 baud
    assert robot.baudrate == 9600
    transport.exec(OPEN.format(baud=115200))
    message = b"F,12,1,160,80,14\n"
    transport.exec(f"u.write({message!r})")
    got = robot.read(len(message))
    assert len(got) == len(message) and got != message
    assert got == garble(message, 115200, 9600)     # deterministic
    robot.write(b"ARM\n")
    assert transport.eval("u.read()") == garble(b"ARM\n", 9600, 115200) != b"ARM\n"
    robot.baudrate = 115200                          # the right --baud: clean again
    transport.exec(f"u.write({message!r})")
    assert robot.read(len(message)) == message
    robot.baudrate = 112_000                         # 3 % off: a UART still reads it
    transport.exec(f"u.write({message!r})")
    assert robot.read(len(message)) == message
    robot.close()


def test_garble_samples_each_frame_at_the_readers_rate():
    assert garble(b"hello", 57600, 57600) == b"hello"
    assert garble(bytes(range(256)), 115200, 9600) == b"\xff" * 256   # all idle line
    # twice as fast: bit i is read from the sender's bit (2i + 3) // 4 (0: the start bit)
    expected = bytes(sum(((b >> ((2 * i + 3) // 4 - 1)) & 1 if (2 * i + 3) // 4 else 0) << i
                         for i in range(8)) for b in range(256))
    assert garble(bytes(range(256)), 57600, 115200) == expected
    assert garble(bytes(range(256)), 115200, 113000) == bytes(range(256))


@pytest.mark.parametrize("options", [{"drop": 0.3, "seed": 5}, {"garbage": 0.2, "seed": 2},
                                     {"corrupt": 0.5, "seed": 1}])
def test_faults_on_the_url_apply_to_the_uart_link(camera, options):
    transport, uid = camera
    query = "".join(f"&{k}={v}" for k, v in options.items())
    robot = robot_port(uid, query, baudrate=115200, timeout=0.2)
    transport.exec(OPEN.format(baud=115200))
    data = bytes(range(256)) * 2
    transport.exec(f"u.write({data!r})")
    got = b""
    while chunk := robot.read(1000):
        got += chunk
    assert got == FaultInjector(Faults(**options)).apply(data) != data
    robot.close()


def test_disconnect_after_cuts_the_uart_link(camera):
    transport, uid = camera
    robot = robot_port(uid, "&disconnect_after=10", baudrate=115200)
    transport.exec(OPEN.format(baud=115200))
    transport.exec("u.write(b'0123456789abcdef')")
    assert robot.read(100) == b"0123456789"
    with pytest.raises(SerialException, match="disconnected"):
        robot.read(1)
    assert transport.eval("u.write(b'more')") == 4         # the camera does not notice
    assert transport.port.emulator.uart.tx_lost == 4


def test_the_wire_survives_resets_the_uart_peripheral_does_not(camera):
    transport, uid = camera
    board = transport.port.emulator
    robot = robot_port(uid, baudrate=115200)
    transport.fs_put("main.py", b"import pyb\nu = pyb.UART(4, 115200)\nu.write(b'boot\\n')\n")
    transport.exec(OPEN.format(baud=115200) + "u.write(b'before\\n')")
    robot.write(b"pending")                        # in the camera's RX buffer
    transport.hard_reset()                         # machine.reset()
    transport.reconnect(timeout=5.0)
    assert board.boots == 2 and robot.is_open
    assert robot.readline() == b"before\n" and robot.readline() == b"boot\n"
    # main.py ended: the soft reboot into the REPL de-initialised the UART (uart_deinit_all)
    transport.exec("import pyb")
    assert transport.eval("repr(pyb.UART(4))") == "UART(4)"
    transport.exec("u = pyb.UART(4, 115200)")
    assert transport.eval("u.any()") == 0          # b"pending" went with the MCU's RX buffer
    robot.write(b"after reset\n")
    assert transport.eval("u.readline()") == b"after reset\n"
    transport.soft_reset()                         # uart_deinit_all() on a soft reset too
    transport.exec("import pyb")
    assert transport.eval("repr(pyb.UART(4))") == "UART(4)"
    transport.exec("u = pyb.UART(4, 115200)\nu.write(b'still here\\n')")
    assert robot.readline() == b"still here\n"
    robot.close()


def test_a_new_host_end_unplugs_the_old_one(camera):
    transport, uid = camera
    first = robot_port(uid, baudrate=115200)
    second = robot_port(uid, baudrate=115200)
    transport.exec(OPEN.format(baud=115200) + "u.write(b'hi')")
    assert second.read(2) == b"hi"
    with pytest.raises(SerialException):
        first.read(1)
    second.close()
    assert transport.port.emulator.powered               # closing the UART leaves the board on


def test_the_host_buffer_keeps_the_oldest_64_kib(camera):
    transport, uid = camera
    robot = robot_port(uid, baudrate=921600)
    transport.exec(OPEN.format(baud=921600) + "u.write(bytes(i & 0xFF for i in range(70000)))")
    wire = transport.port.emulator.uart
    assert robot.in_waiting == HOST_BUFFER_LIMIT
    assert wire.host_overflow == 70000 - HOST_BUFFER_LIMIT
    assert robot.read(4) == b"\x00\x01\x02\x03"
    robot.close()


def test_bus_uart_urls_say_what_they_need(camera):
    _, uid = camera
    with pytest.raises(SerialException, match=r"bus=uart needs serial=UID of a running "
                                              r"emulated board \(one opened with keep=1"):
        serial.serial_for_url("emu://nicla?bus=uart", baudrate=115200)
    with pytest.raises(SerialException, match="no emulated camera with serial number "
                                              "3E00310019513330323FFFFF is plugged in"):
        serial.serial_for_url("emu://nicla?serial=3E00310019513330323FFFFF&bus=uart")
    with pytest.raises(SerialException, match=r"bad value 'can' for option 'bus' \(bus is "
                                              r"usb or uart\)"):
        serial.serial_for_url(f"emu://nicla?serial={uid}&bus=can")
    with pytest.raises(SerialException, match="'video' makes a new board"):
        serial.serial_for_url(f"emu://nicla?serial={uid}&bus=uart&video=x.mp4")
    usb = serial.serial_for_url(f"emu://nicla?serial={uid}&bus=usb", timeout=0.1)
    assert usb.emulator is registry.find(uid)            # bus=usb: today's behaviour
    usb.close()


def test_the_wire_on_its_own():
    wire = UartWire()                                     # no board: no clock to advance
    assert wire.transmit(b"x") is None
    wire.configure(UartConfig(115200))
    assert UartConfig(115200).transmit_ms(1152) == pytest.approx(100.0)
    assert UartConfig(115200, bits=8, parity=0, stop=2).frame_bits == 12
    seen = []
    wire.attach(on_data=seen.append)
    assert wire.transmit(b"ab") == 2 and wire.transmit(b"c") == 1
    assert seen == [b"ab", b"c"]
    link = wire.attach(baudrate=115200)
    link.write(b"hello")
    assert wire.rx_any() == 5 and wire.receive(2) == b"he" and wire.receive_line() == b"llo"
    wire.transmit(b"zz")
    assert link.in_waiting == 2 and link.read(10, 0) == b"zz" and link.read(10, 0) == b""


def test_balloon_emulate_serves_the_uart_on_a_second_pty():
    proc = subprocess.Popen([sys.executable, "-m", "balloon_cli", "emulate", "--virtual-time"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        usb = proc.stdout.readline().strip()
        label, _, uart = proc.stdout.readline().strip().partition(": ")
        assert usb.startswith("/dev/") and label == "UART4 (robot side)"
        assert uart.startswith("/dev/") and uart != usb
        robot = serial.Serial(uart, 115200, timeout=5)
        with open_transport(usb) as transport:
            transport.exec(OPEN.format(baud=115200) + "u.write(b'F,1,2,3\\n')")
            assert robot.readline() == b"F,1,2,3\n"
            robot.write(b"ping\n")
            deadline = time.monotonic() + 5
            while transport.eval("u.any()") < 5 and time.monotonic() < deadline:
                time.sleep(0.02)
            assert transport.eval("u.read()") == b"ping\n"
            robot.baudrate = 9600                     # the pty's baud rate is the robot's
            deadline = time.monotonic() + 5           # (the bridge polls it)
            while True:
                transport.exec("u.write(b'F,1,2,3\\n')")
                got = robot.read(8)
                if got != b"F,1,2,3\n" or time.monotonic() > deadline:
                    break
            assert got == garble(b"F,1,2,3\n", 115200, 9600)
        robot.close()
    finally:
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=10)
    assert proc.returncode == 0, err
    assert "emulator stopped" in err
