# Fake `pyb` (MicroPython, replay harness): what the camera scripts touch. LEDs do nothing;
# UART(4) records what main.py writes (replay_state.uart_write) and reads what the run's
# scripted robot input put in its RX buffer (replay_state.uart_feed).
import replay_state


class LED:
    def __init__(self, n):
        pass

    def on(self):
        pass

    def off(self):
        pass

    def toggle(self):
        pass


def delay(ms):
    pass


class UART:
    # The Nicla's header UART, bus 4 only; every UART(4) object shares the one peripheral.
    RTS = 0x100
    CTS = 0x200

    def __init__(self, bus, *args, **kw):
        if bus != 4:
            raise ValueError("UART(%s) doesn't exist" % (bus,))
        self._bus = bus
        if args or kw:
            self.init(*args, **kw)

    def init(self, baudrate, bits=8, parity=None, stop=1, timeout=0, flow=0, timeout_char=0,
             read_buf_len=64, rxbuf=-1, **kw):
        t0 = replay_state.enter()
        size = read_buf_len if rxbuf is None or rxbuf < 0 else rxbuf
        replay_state.uart_init(baudrate, max(1, size))
        replay_state.leave(t0)

    def deinit(self):
        replay_state.uart_init(None, 0)

    def any(self):
        return len(replay_state.uart_rx)

    def read(self, nbytes=None):
        t0 = replay_state.enter()
        data = replay_state.uart_take(nbytes)
        replay_state.leave(t0)
        return data or None

    def readline(self):
        t0 = replay_state.enter()
        rx = replay_state.uart_rx
        n = len(rx)
        for i in range(n):
            if rx[i] == 10:
                n = i + 1
                break
        data = replay_state.uart_take(n)
        replay_state.leave(t0)
        return data or None

    def readinto(self, buf, nbytes=None):
        n = len(buf) if nbytes is None else min(len(buf), nbytes)
        data = self.read(n) if n > 0 else None
        if not data:
            return None
        for i in range(len(data)):
            buf[i] = data[i]
        return len(data)

    def readchar(self):
        data = replay_state.uart_take(1)
        return data[0] if data else -1

    def write(self, buf):
        t0 = replay_state.enter()
        data = buf.encode() if isinstance(buf, str) else bytes(buf)
        n = replay_state.uart_write(data)
        replay_state.leave(t0)
        return n

    def writechar(self, char):
        replay_state.uart_write(bytes([char & 0xFF]))

    def sendbreak(self):
        pass

    def txdone(self):
        return True
