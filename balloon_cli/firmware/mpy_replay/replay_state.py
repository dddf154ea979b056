# MicroPython side of the replay harness (balloon_cli/firmware/replay.py): the state the
# fake camera modules share. Runs under the `micropython` command, not CPython.
#
# The host wrote one JSON line per loop frame: what the camera's image calls return on that
# frame (cell A/B means, the blobs of each filled-cell mask, the L maximum of each blob box).
# A snapshot is bound to the next line the first time a statistic is read from it, so the
# set-up's snapshots (which read nothing) do not use up frames. The wall time of everything
# the fakes do is counted apart, so the time main.py spends between two loop snapshots,
# minus that, is its own work.
import json
import utime

FPS = 10
_data = None
_ms = 0
spent_us = 0
_marks = []          # per snapshot: (ticks_us when it was taken, spent_us then)
_bound = []          # indexes of the snapshots bound to a recorded frame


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
