# Fake OpenMV `image` (MicroPython, replay harness). A snapshot's get_statistics and a mask's
# find_blobs answer from the recording; drawing on the frame and the mask's morphology are
# accepted and ignored (the recorded blobs are those of the closed and opened mask).
import replay_state

GRAYSCALE = 1
RGB565 = 2


class _Stats:
    def __init__(self, a, b, lbox):
        self._a = a
        self._b = b
        self._lbox = lbox

    def a_mean(self):
        return self._a

    def b_mean(self):
        return self._b

    def _l(self, i, what):
        if self._lbox is None:
            raise replay_state.ReplayMismatch(what + " of a box the host did not record")
        return self._lbox[i]

    def l_max(self):
        return self._l(0, "l_max")

    def l_mean(self):
        return self._l(1, "l_mean")


def _key(roi):
    return "%d,%d,%d,%d" % (roi[0], roi[1], roi[2], roi[3])


class _Frame:
    def __init__(self, size, index):
        self._size = size
        self._index = index
        self._answers = None

    def width(self):
        return self._size[0]

    def height(self):
        return self._size[1]

    def get_statistics(self, roi=None, **kw):
        t0 = replay_state.enter()
        if self._answers is None:
            self._answers = replay_state.bind(self._index)
            image_state["frame"] = self._answers
        ans = self._answers
        cw = ans["cell"][0]
        ch = ans["cell"][1]
        x, y, w, h = roi[0], roi[1], roi[2], roi[3]
        a = b = None
        named = ans.get("rois", {}).get(_key(roi))
        if named is not None:       # a script's own cells (the sampler's block)
            a, b = named
        elif w == cw and h == ch and x % cw == 0 and y % ch == 0:
            a, b = ans["means"][y // ch][x // cw]
        # a blob box may be cell-sized and aligned: it gets its recorded L values too
        s = _Stats(a, b, ans["lbox"].get(_key(roi)))
        replay_state.leave(t0)
        return s

    get_stats = get_statistics

    def draw_cross(self, *args, **kw):
        return self

    def draw_circle(self, *args, **kw):
        return self

    def draw_string(self, *args, **kw):
        return self

    def draw_rectangle(self, *args, **kw):
        return self


image_state = {"frame": None}


class _Blob:
    def __init__(self, t):
        self._t = t

    def x(self):
        return self._t[0]

    def y(self):
        return self._t[1]

    def w(self):
        return self._t[2]

    def h(self):
        return self._t[3]

    def cx(self):
        return self._t[4]

    def cy(self):
        return self._t[5]

    def solidity(self):
        return self._t[6]

    def elongation(self):
        return self._t[7]


class Image:
    # The detector's GRAYSCALE mask: remembers the cells drawn since clear().
    def __init__(self, w, h, fmt=GRAYSCALE, **kw):
        self._cells = []

    def clear(self):
        t0 = replay_state.enter()
        self._cells = []
        replay_state.leave(t0)
        return self

    def draw_rectangle(self, x, y, w, h, color=255, fill=False, **kw):
        t0 = replay_state.enter()
        self._cells.append("%d,%d" % (x, y))
        replay_state.leave(t0)
        return self

    def binary(self, thresholds, **kw):
        return self

    def close(self, k, **kw):
        return self

    def open(self, k, **kw):
        return self

    def find_blobs(self, thresholds, **kw):
        t0 = replay_state.enter()
        cells = sorted(self._cells)
        key = ";".join(cells)
        table = image_state["frame"]["blobs"]
        if key not in table:
            replay_state.leave(t0)
            raise replay_state.ReplayMismatch("a mask the host did not see: " + key)
        out = [_Blob(t) for t in table[key]]
        replay_state.leave(t0)
        return out
