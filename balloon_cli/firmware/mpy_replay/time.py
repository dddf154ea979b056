# Fake `time` (MicroPython, replay harness): virtual milliseconds that step one frame per
# snapshot, so main.py's frame times are the recording's; clock() as OpenMV's.
import replay_state
import utime


def ticks_ms():
    return replay_state.now_ms()


def ticks_us():
    return replay_state.now_ms() * 1000


def ticks_diff(a, b):
    return a - b


def ticks_add(a, b):
    return a + b


def sleep_ms(ms):
    pass


def sleep_us(us):
    pass


def sleep(s):
    pass


class _Clock:
    def __init__(self):
        self._t = None
        self._fps = 0.0

    def tick(self):
        now = replay_state.now_ms()
        if self._t is not None and now > self._t:
            self._fps = 1000.0 / (now - self._t)
        self._t = now

    def fps(self):
        return self._fps


def clock():
    return _Clock()
