# Fake OpenMV `sensor` (MicroPython, replay harness): set-up calls are accepted and ignored;
# snapshot() returns an image whose statistics come from the recording.
import replay_state
import image

RGB565 = 2
GRAYSCALE = 1
QQVGA = 4
QVGA = 5
HQVGA = 9
VGA = 8
IOCTL_SET_FOV_WIDE = 29
_size = (240, 160)
_SIZES = {QQVGA: (160, 120), QVGA: (320, 240), HQVGA: (240, 160), VGA: (640, 480)}


def reset():
    pass


def set_pixformat(fmt):
    pass


def set_framesize(size):
    global _size
    _size = _SIZES[size]


def ioctl(*args):
    return None


def set_auto_whitebal(on, *args, **kw):
    pass


def set_auto_exposure(on, *args, **kw):
    pass


def skip_frames(n=10, time=None):
    for _ in range(n):
        _snap()


def width():
    return _size[0]


def height():
    return _size[1]


def _snap():
    index = replay_state.snapshot_tick()
    t0 = replay_state.enter()
    img = image._Frame(_size, index)
    replay_state.leave(t0)
    return img


def snapshot():
    img = _snap()
    t0 = replay_state.enter()
    replay_state.snapshot_returned()
    replay_state.leave(t0)
    return img


def __write_reg(addr, value):
    return None


def __read_reg(addr):
    return 0
