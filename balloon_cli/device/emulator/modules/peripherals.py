"""``time``, ``machine``, ``pyb`` and ``omv`` on the emulated Nicla (virtual time)."""

from __future__ import annotations

import weakref

from ..signals import OPENMV_VERSION, HardReset, PowerOff
from ..uart import DEFAULT_READ_BUF_LEN, UART_BUS, UartConfig
from .factory import new_module

TICKS_PERIOD = 1 << 30  # MicroPython ticks wrap at 2**30
_EPOCH_2025 = 788_918_400  # seconds from 2000-01-01 (MicroPython epoch) to 2025-01-01


def make_time(runtime):
    clock = runtime.hardware.clock
    board = runtime.board

    def ticks_ms():
        return int(clock.ms) % TICKS_PERIOD

    def ticks_us():
        return int(clock.ms * 1000) % TICKS_PERIOD

    def ticks_diff(end, start):
        half = TICKS_PERIOD // 2
        return ((end - start + half) % TICKS_PERIOD) - half

    def ticks_add(ticks, delta):
        return (ticks + delta) % TICKS_PERIOD

    def sleep_ms(ms):
        clock.sleep_ms(max(0, ms))
        board.check()

    def sleep_us(us):
        clock.sleep_ms(max(0, us) / 1000.0)
        board.check()

    def sleep(seconds):
        clock.sleep_ms(max(0.0, float(seconds)) * 1000.0)
        board.check()

    class Clock:
        """OpenMV ``time.clock()``: tick() starts a frame, fps() measures since that tick."""

        def __init__(self):
            self._t0 = clock.ms
            self._avg = 0.0

        def tick(self):
            self._t0 = clock.ms

        def fps(self):
            elapsed = clock.ms - self._t0
            return 1000.0 / elapsed if elapsed > 0 else 0.0

        def avg(self):
            return clock.ms - self._t0

        def reset(self):
            self.tick()

        def __repr__(self):
            return "<clock>"

    def localtime(secs=None):
        secs = int(_EPOCH_2025 + clock.ms // 1000) if secs is None else int(secs)
        import time as _t

        tm = _t.gmtime(secs + 946_684_800)
        return (tm.tm_year, tm.tm_mon, tm.tm_mday, tm.tm_hour, tm.tm_min, tm.tm_sec, tm.tm_wday, tm.tm_yday)

    return new_module(
        "time", ticks_ms=ticks_ms, ticks_us=ticks_us, ticks_cpu=ticks_us, ticks_diff=ticks_diff,
        ticks_add=ticks_add, sleep_ms=sleep_ms, sleep_us=sleep_us, sleep=sleep, clock=Clock,
        time=lambda: int(_EPOCH_2025 + clock.ms // 1000), time_ns=lambda: int((_EPOCH_2025 * 1000 + clock.ms) * 1e6),
        localtime=localtime, gmtime=localtime,
    )


def _hard_reset(runtime):
    runtime.board.request_hard_reset()
    raise HardReset()


_REQUIRED = object()
#: One UART class per VM, shared by ``machine`` and ``pyb`` (``pyb.UART is machine.UART``).
_UART_CLASSES: "weakref.WeakKeyDictionary" = weakref.WeakKeyDictionary()


def make_uart_class(runtime):
    """``machine.UART`` (the STM32 port's ``pyb.UART`` is the same class) on the board's wire.

    Only bus 4 (the header's) exists. ``UART(4)`` alone gives the peripheral as it is
    (every ``UART(4)`` object shares it); with more arguments it is initialised. Writes are
    synchronous and never wait for a receiver (see :mod:`balloon_cli.device.emulator.uart`);
    a read whose bytes are not all waiting lets ``timeout`` ms of virtual time pass first,
    then takes what is there.
    """
    cached = _UART_CLASSES.get(runtime)
    if cached is not None:
        return cached
    wire = runtime.board.uart
    board = runtime.board

    def wait(config):
        if config is not None and config.timeout > 0:
            runtime.hardware.clock.sleep_ms(config.timeout)
            board.check()

    class UART:
        """A UART of the Nicla Vision (bus 4 only)."""

        RTS, CTS = 0x100, 0x200
        IRQ_RXIDLE = 0x10

        def __init__(self, bus, *args, **kwargs):
            if isinstance(bus, bool) or bus != UART_BUS:
                raise ValueError(f"UART({bus}) doesn't exist")
            self._bus = bus
            if args or kwargs:
                self.init(*args, **kwargs)

        def init(self, baudrate=_REQUIRED, bits=8, parity=None, stop=1, *, timeout=0, flow=0,
                 timeout_char=0, read_buf_len=DEFAULT_READ_BUF_LEN, rxbuf=-1, **_ignored):
            if baudrate is _REQUIRED:
                raise TypeError("'baudrate' argument required")
            baudrate = int(baudrate)
            if baudrate <= 0:
                raise ValueError(f"set baudrate {baudrate} is not within 5% of desired value")
            if parity not in (None, 0, 1):
                raise ValueError(f"invalid parity {parity}")
            if (bits, parity is None) not in ((8, True), (9, True), (7, False), (8, False)):
                raise ValueError("unsupported combination of bits and parity")
            size = read_buf_len if rxbuf is None or rxbuf < 0 else rxbuf
            wire.configure(UartConfig(
                baudrate, bits, parity, 1 if stop == 1 else 2, max(0, int(timeout)),
                max(0, int(timeout_char)), max(1, int(size))))  # 0: the data register's byte

        def deinit(self):
            wire.deinit()

        def any(self):
            return wire.rx_any()

        def read(self, nbytes=None):
            if nbytes is not None and nbytes <= 0:
                return b""
            config = wire.config
            if nbytes is None or wire.rx_any() < nbytes:
                wait(config)  # read() takes everything until the timeout
            return wire.receive(nbytes) or None

        def readline(self):
            config = wire.config
            if not wire.has_line():
                wait(config)
            return wire.receive_line() or None

        def readinto(self, buf, nbytes=None):
            n = len(buf) if nbytes is None else min(len(buf), nbytes)
            data = self.read(n) if n > 0 else None
            if not data:
                return None
            buf[:len(data)] = data
            return len(data)

        def write(self, buf):
            data = buf.encode("utf-8") if isinstance(buf, str) else bytes(buf)
            return wire.transmit(data)

        def writechar(self, char):
            wire.transmit(bytes([char & 0xFF]))

        def readchar(self):
            config = wire.config
            if not wire.rx_any():
                wait(config)
            data = wire.receive(1)
            return data[0] if data else -1

        def sendbreak(self):
            config = wire.config
            if config is not None:
                runtime.hardware.clock.advance(13 * 1000.0 / config.baudrate)

        def txdone(self):
            return True

        def flush(self):
            pass

        def __repr__(self):
            c = wire.config
            if c is None:
                return f"UART({self._bus})"
            parity = "None" if c.parity is None else c.parity
            return (f"UART({self._bus}, baudrate={c.baudrate}, bits={c.bits}, parity={parity}, "
                    f"stop={c.stop}, flow=0, timeout={c.timeout}, "
                    f"timeout_char={c.timeout_char}, rxbuf={c.read_buf_len})")

    _UART_CLASSES[runtime] = UART
    return UART


def make_machine(runtime):
    class Pin:
        OUT, IN, PULL_UP, PULL_DOWN = 1, 0, 1, 2

        def __init__(self, name, mode=0, pull=None, value=0):
            self.name, self._value = name, value

        def value(self, v=None):
            if v is None:
                return self._value
            self._value = 1 if v else 0

        def on(self):
            self._value = 1

        def off(self):
            self._value = 0

    def bootloader():
        runtime.board.request_hard_reset()
        runtime.board._stop = True
        raise PowerOff()

    return new_module(
        "machine", reset=lambda: _hard_reset(runtime), soft_reset=lambda: (_ for _ in ()).throw(SystemExit()),
        unique_id=lambda: bytes.fromhex(runtime.board.serial_number), freq=lambda *a: 480_000_000,
        idle=lambda: runtime.board.check(), bootloader=bootloader, Pin=Pin,
        lightsleep=lambda ms=0: runtime.hardware.clock.sleep_ms(ms),
        UART=make_uart_class(runtime),
        deepsleep=lambda ms=0: _hard_reset(runtime),
        disable_irq=lambda: 0, enable_irq=lambda state=0: None, reset_cause=lambda: 1,
    )


def make_pyb(runtime):
    hw = runtime.hardware

    class LED:
        """LED(1) red, LED(2) green, LED(3) blue."""

        def __init__(self, n):
            if n not in hw.leds:
                raise ValueError(f"LED({n}) doesn't exist")
            self._n = n

        def on(self):
            hw.leds[self._n] = True

        def off(self):
            hw.leds[self._n] = False

        def toggle(self):
            hw.leds[self._n] = not hw.leds[self._n]
            hw.led_toggles += 1

        def intensity(self, value=None):
            if value is None:
                return 255 if hw.leds[self._n] else 0
            hw.leds[self._n] = value > 0

        def __repr__(self):
            return f"LED({self._n})"

    time = make_time(runtime)

    def elapsed_millis(start):
        return time.ticks_diff(time.ticks_ms(), start)

    return new_module(
        "pyb", LED=LED, hard_reset=lambda: _hard_reset(runtime), delay=time.sleep_ms,
        udelay=time.sleep_us, millis=time.ticks_ms, micros=time.ticks_us,
        elapsed_millis=elapsed_millis, unique_id=lambda: bytes.fromhex(runtime.board.serial_number),
        freq=lambda *a: (480_000_000, 240_000_000, 120_000_000, 120_000_000),
        UART=make_uart_class(runtime),
    )


def make_omv(runtime):
    major, minor, patch = OPENMV_VERSION
    return new_module(
        "omv", version_major=lambda: major, version_minor=lambda: minor, version_patch=lambda: patch,
        version_string=lambda: f"{major}.{minor}.{patch}", arch=lambda: "NICLAV H7 1024",
        board_type=lambda: "NICLAV", board_id=lambda: runtime.board.serial_number,
        disable_fb=lambda *a: False, enable_fb=lambda *a: True,
    )
