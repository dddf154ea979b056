# MicroPython side of the replay harness (balloon_cli/firmware/replay.py): the state the
# fake camera modules share. Runs under the `micropython` command, not CPython.
#
# The host wrote one JSON line per loop frame: what the camera's image calls return on that
# frame (cell A/B means, the blobs of each filled-cell mask, the L maximum of each blob box).
# A snapshot is bound to the next line the first time a statistic is read from it, so the
# set-up's snapshots (which read nothing) do not use up frames. The wall time of everything
# the fakes do is counted apart, so the time main.py spends between two loop snapshots,
# minus that, is its own work.
#
# The header UART (pyb.UART(4)/machine.UART(4)): every write is kept with the number of
# snapshots main.py had taken then (skip_frames' excluded, as balloon sim counts them) and
# written to the UART output file at the end, one line per write: "<snapshots> <hex>". The
# optional input file says what the robot sends: "<k> <hex>" lines, delivered into the RX
# buffer (read_buf_len bytes, the rest lost) just before snapshot k is returned.
import binascii
import json
import utime

FPS = 10
_data = None
_ms = 0
spent_us = 0
_marks = []          # per snapshot: (ticks_us when it was taken, spent_us then)
_bound = []          # indexes of the snapshots bound to a recorded frame
taken = 0            # snapshots returned to main.py
uart_rx = bytearray()
_uart_baud = None    # None: UART(4) not initialised
_uart_buf_len = 64
_uart_out = []       # per write: (taken, bytes)
_uart_in = {}        # snapshot k -> bytes the robot sends before it is returned
_uart_path = None


class ReplayEnd(Exception):
    pass


class ReplayMismatch(Exception):
    pass


def open_data(path):
    global _data
    _data = open(path)


def now_ms():
    return _ms


def enter():
    return utime.ticks_us()


def leave(t0):
    global spent_us
    spent_us += utime.ticks_diff(utime.ticks_us(), t0)


def snapshot_tick():
    # Called first thing by every snapshot: mark it, step the virtual clock one frame.
    global _ms
    _marks.append((utime.ticks_us(), spent_us))
    _ms += 1000 // FPS
    return len(_marks) - 1


def bind(index):
    # The first statistic of snapshot `index`: its frame's answers, or the end.
    line = _data.readline()
    if not line:
        raise ReplayEnd()
    _bound.append(index)
    return json.loads(line)


def report():
    # Per loop frame: microseconds of main.py's own work from its snapshot to the next one
    # (wall time minus the fakes').
    own = []
    for i in _bound:
        if i + 1 < len(_marks):
            (t0, s0), (t1, s1) = _marks[i], _marks[i + 1]
            own.append(utime.ticks_diff(t1, t0) - (s1 - s0))
    print("REPLAY-END", len(_bound), own)


def open_uart(out_path, in_path):
    global _uart_path
    _uart_path = out_path
    if in_path:
        with open(in_path) as f:
            for line in f:
                k, _, data = line.strip().partition(" ")
                if k:
                    _uart_in[int(k)] = binascii.unhexlify(data)


def uart_init(baud, buf_len):
    global _uart_baud, _uart_buf_len, uart_rx
    _uart_baud = baud
    _uart_buf_len = buf_len
    uart_rx = bytearray()


def uart_write(data):
    if _uart_baud is None:
        return None       # not initialised: the STM32 port's write answers None
    if data:
        _uart_out.append((taken, data))
    return len(data)


def uart_take(n):
    global uart_rx
    if n is None or n > len(uart_rx):
        n = len(uart_rx)
    data = bytes(uart_rx[:n])
    uart_rx = uart_rx[n:]
    return data


def snapshot_returned():
    # Called by sensor.snapshot() just before it returns: the robot's scripted bytes first.
    global taken
    data = _uart_in.get(taken)
    if data and _uart_baud is not None:
        room = _uart_buf_len - len(uart_rx)
        if room > 0:
            uart_rx.extend(data[:room])
    taken += 1


def write_uart():
    if _uart_path is None:
        return
    with open(_uart_path, "w") as f:
        for k, data in _uart_out:
            f.write("%d %s\n" % (k, binascii.hexlify(data).decode()))
