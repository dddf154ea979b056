# balloon main.py: the colour-balloon detector for the Arduino Nicla Vision (OpenMV 4.x).
# Rendered by balloon <version> from a profile (`balloon flash`); edit the profile and
# flash again rather than editing this file. The decision code below is the same text that
# `balloon eval` imports on the host (balloon_cli/pipeline/portable), inlined verbatim.
#
# USB output: one header line, then exactly one line per frame (nothing else in the loop):
#   BALLOON-MAIN {'format': 2, 'profile': ..., 'width': ..., 'height': ..., 'legacy': ...}
#   F,<n>,<dt_ms>,<trk>,<x>,<y>,<r>,<bx>,<by>,<bw>,<bh>,<score>,<check>
# n       frame number, 0 at boot
# dt_ms   milliseconds since the previous frame's snapshot (empty on frame 0)
# trk     1 while the tracker holds a lock after this frame, else 0
# x, y, r reported track position and uncertainty radius in pixels, str() of the value
#         (ints under legacy, floats otherwise); empty when trk is 0
# bx..bh  bounding box of the blob chosen this frame; score its score (str() of the float);
#         all five empty when no blob was chosen
# check   CRC-16/CCITT-FALSE of the bytes of the line before ",<check>" (drops garbled lines)
# USB output is off with [output] usb = false. With [output.uart] the same frame goes to the
# robot over the UART, as the 24-byte packet of balloon_cli.link (format "binary") or as the
# line above (format "line"), and the robot selects the target with "T<id>\n" (README, "The
# robot link"); a switch starts the new target with an empty confidence grid and no track.
# --- camera set-up shim (balloon <version>) ----------------------------------
# OpenMV v4.8+ has the csi.CSI object API; older firmware (and v4.6-4.7, where csi is only an
# alias) has the function-style sensor module. Bind the calls we need once.
try:
    import csi as _csi
    _cam = _csi.CSI()
    _RGB565 = _csi.RGB565
    _FRAMESIZE = getattr(_csi, 'HQVGA')
    _FOV_WIDE = _csi.IOCTL_SET_FOV_WIDE

    def cam_reset():
        _cam.reset()

    def cam_pixformat():
        _cam.pixformat(_RGB565)

    def cam_framesize():
        _cam.framesize(_FRAMESIZE)

    def cam_fov_wide(on):
        _cam.ioctl(_FOV_WIDE, on)

    def cam_snapshot():
        return _cam.snapshot()

    def cam_auto(awb, ae):
        _cam.auto_whitebal(awb)
        _cam.auto_exposure(ae)

    def write_reg(addr, value):
        _cam.__write_reg(addr, value)

    def read_reg(addr):
        return _cam.__read_reg(addr)
except (ImportError, AttributeError):
    import sensor as _sensor

    def cam_reset():
        _sensor.reset()

    def cam_pixformat():
        _sensor.set_pixformat(_sensor.RGB565)

    def cam_framesize():
        _sensor.set_framesize(getattr(_sensor, 'HQVGA'))

    def cam_fov_wide(on):
        _sensor.ioctl(_sensor.IOCTL_SET_FOV_WIDE, on)

    def cam_snapshot():
        return _sensor.snapshot()

    def cam_auto(awb, ae):
        _sensor.set_auto_whitebal(awb)
        _sensor.set_auto_exposure(ae)

    def write_reg(addr, value):
        _sensor.__write_reg(addr, value)

    def read_reg(addr):
        return _sensor.__read_reg(addr)

import time


def cam_frames(ms):
    # Keep the sensor streaming for ms milliseconds (its AWB/AE loops run per frame).
    start = time.ticks_ms()
    while time.ticks_diff(time.ticks_ms(), start) < ms:
        cam_snapshot()


def cam_setup():
    cam_reset()
    cam_pixformat()
    # FOV_WIDE only takes effect at the next framesize, so set it first; reset() clears it.
    cam_fov_wide(True)
    cam_framesize()
    cam_frames(1000)


def cam_lock_gains(g):
    # Freeze AWB/AE, then write the locked registers on page 0 (0xfe selects the page).
    cam_auto(False, False)
    write_reg(0xFE, 0)
    write_reg(0x03, (g["exposure"] >> 8) & 0x1F)
    write_reg(0x04, g["exposure"] & 0xFF)
    write_reg(0xB0, g["global_gain"])
    write_reg(0xB1, g["pre_gain"])
    write_reg(0xB2, g["post_gain"])
    write_reg(0xB3, g["r_gain"])
    write_reg(0xB4, g["g_gain"])
    write_reg(0xB5, g["b_gain"])
    write_reg(0xFE, 2)
    write_reg(0xD0, g["saturation"])
    write_reg(0xD1, g["saturation_cb"])
    write_reg(0xD2, g["saturation_cr"])
    write_reg(0xD3, g["contrast"])
    write_reg(0xD5, g["luma_offset"])
    write_reg(0xFE, 0)
    cam_frames(100)
# --- end of the shim ---------------------------------------------------------------------
# CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF) of the line's bytes: the check field the host
# verifies (balloon_cli/firmware/linecheck.py). A 16-entry table, one nibble at a time.
_CRC_NIB = [0x0000, 0x1021, 0x2042, 0x3063, 0x4084, 0x50A5, 0x60C6, 0x70E7,
            0x8108, 0x9129, 0xA14A, 0xB16B, 0xC18C, 0xD1AD, 0xE1CE, 0xF1EF]


def crc16(data):
    crc = 0xFFFF
    t = _CRC_NIB
    for byte in data:
        crc = ((crc << 4) & 0xFFFF) ^ t[(crc >> 12) ^ (byte >> 4)]
        crc = ((crc << 4) & 0xFFFF) ^ t[(crc >> 12) ^ (byte & 15)]
    return crc
# The robot link (balloon_cli/link.py has the byte table and the host decoder; the C one is
# firmware_templates/balloon_link.h). One 24-byte little-endian packet per frame over UART:
#   BA 11 | ver=1 | flags (bit0 tracking, bit1 blob) | target | dt ms (<= 255) | frame u16 |
#   x i16 | y i16 | r u16 (1/16 px, round(v*16) clamped; 0 when not tracking) |
#   bx by bw bh u16 (0 when no blob) | CRC-16/CCITT-FALSE of the 22 bytes before it
# and the command line from the robot: "T<id>\n" (or \r\n), one digit 0..7, selects a target.
# Needs crc16() (_crc16.py.j2, included before this).
import struct


def link_q16(v, lo, hi):
    # round(v * 16) clamped to lo..hi; NaN -> 0 (never raises on a float or an int)
    v = v * 16
    if v >= hi:
        return hi
    if v <= lo:
        return lo
    if v != v:
        return 0
    return round(v)


def link_packet(n, dt, tracking, x, y, r, box, target):
    flags = 0
    qx = 0
    qy = 0
    qr = 0
    if tracking:
        flags = 1
        qx = link_q16(x, -32768, 32767)
        qy = link_q16(y, -32768, 32767)
        qr = link_q16(r, 0, 65535)
    bx = 0
    by = 0
    bw = 0
    bh = 0
    if box is not None:
        flags |= 2
        bx = box[0]
        by = box[1]
        bw = box[2]
        bh = box[3]
    if dt is None or dt < 0:
        dt = 0
    elif dt > 255:
        dt = 255
    body = struct.pack("<BBBBBBHhhHHHHH", 0xBA, 0x11, 1, flags, target, dt, n & 0xFFFF,
                       qx, qy, qr, bx, by, bw, bh)
    return body + struct.pack("<H", crc16(body))


def link_poll(uart, pending):
    # Read the command bytes waiting on `uart`; returns (the id of the last valid T<id> line
    # completed, or -1; the unfinished line to pass back next frame, at most 32 bytes).
    n = uart.any()
    if not n:
        return -1, pending
    data = uart.read(n)
    if not data:
        return -1, pending
    buf = bytes(pending) + data
    found = -1
    start = 0
    while True:
        i = buf.find(b"\n", start)
        if i < 0:
            break
        m = i - start
        if m == 3 and buf[i - 1] == 13:
            m = 2
        if m == 2 and buf[start] == 84:
            d = buf[start + 1] - 48
            if 0 <= d < 8:
                found = d
        start = i + 1
    rest = buf[start:]
    if len(rest) > 32:
        rest = rest[-32:]
    return found, rest

import image

PROFILE = 'balloons'
GAINS = None
# One parameter dict per colour target (they differ only in the colour model), by target id.
TARGET_NAMES = ['green', 'purple']
TARGETS = [{'legacy': False, 'width': 240, 'height': 160, 'grid_rows': 12, 'grid_cols': 18, 'cell_w': 13, 'cell_h': 13, 'mean': [-12.330472103004292, 16.646638054363375], 'precision': [[0.04682776803537824, 0.019681723803804632], [0.019681723803804632, 0.02329706948756467]], 'threshold': 0.12962962962962962, 'decay': 0.7, 'close': 2, 'open': 2, 'pixels_threshold': 50, 'area_threshold': 50, 'merge': True, 'margin': 0, 'aspect_min': 0.5, 'aspect_max': 2.0, 'solidity_min': 0.4, 'elongation_max': 0.8, 'near_radius': 20.0, 'near_boost': 1.8, 'lock_boost': True, 'highlight_min': 85, 'l_mean_max': 67, 'dt': 0.025, 'q': 3.0, 'r': 10.0, 'vel_alpha': 0.6, 'vel_decay': 0.98, 'pos_smooth_alpha': 0.8, 'max_cov_trace': 400.0, 'components': [[-12.330472103004292, 16.646638054363375, 0.2163972459052523, 0.09095182205979695, 0.12257583592033017]], 'background': [[-1.0835507516461673, 3.4744067586035534, 0.24271873108764588, 0.018267979751419958, 0.1383747661526406]], 'bg_weight': 2.5, 'threshold_m2': 5.596991885890475}, {'legacy': False, 'width': 240, 'height': 160, 'grid_rows': 12, 'grid_cols': 18, 'cell_w': 13, 'cell_h': 13, 'mean': [6.932114882506528, -8.718015665796345], 'precision': [[0.08329316168776517, 0.04939968382322416], [0.04939968382322416, 0.046833918375086714]], 'threshold': 0.12962962962962962, 'decay': 0.7, 'close': 2, 'open': 2, 'pixels_threshold': 50, 'area_threshold': 50, 'merge': True, 'margin': 0, 'aspect_min': 0.5, 'aspect_max': 2.0, 'solidity_min': 0.4, 'elongation_max': 0.8, 'near_radius': 20.0, 'near_boost': 1.8, 'lock_boost': True, 'highlight_min': 85, 'l_mean_max': 64, 'dt': 0.025, 'q': 3.0, 'r': 10.0, 'vel_alpha': 0.6, 'vel_decay': 0.98, 'pos_smooth_alpha': 0.8, 'max_cov_trace': 400.0, 'components': [[6.932114882506528, -8.718015665796345, 0.28860554687629475, 0.17116678580123892, 0.132422995788343]], 'background': [[-2.723289124668435, 5.4840318302387265, 0.20324845768293806, 0.05474317955402562, 0.12131540313408767]], 'bg_weight': 2.5, 'threshold_m2': 5.596991885890475}]
ACTIVE = 0
OUTPUT = {'usb': True, 'uart': {'bus': 4, 'baud': 115200, 'format': 'binary'}}

# The seed's white-balance gains written to 0xAD/0xAE/0xAF (page 0; unverified registers).
R_GAIN = 84
G_GAIN = 64
B_GAIN = 88


def cam_skip(n):
    for _ in range(n):
        cam_snapshot()


def isp_setup():
    # The seed's ISP register block (gamma, colour correction, edge enhancement, ABS,
    # saturation); 0xFE selects the page. Skip 2 frames after each page block.
    write_reg(0xFE, 0)
    write_reg(0x80, 0b01111110)
    write_reg(0x81, 0b01010100)
    write_reg(0x82, 0b00000100)
    write_reg(0x9A, 0b00001111)
    cam_skip(2)
    write_reg(0xFE, 2)
    write_reg(0x90, 0b11101101)
    write_reg(0x91, 0b11000000)
    write_reg(0x96, 0b00001100)
    write_reg(0x97, 0x88)
    write_reg(0x9B, 0b00100010)
    write_reg(0xFE, 0)
    cam_skip(2)
    write_reg(0xFE, 1)
    write_reg(0x9A, 0b11110111)
    write_reg(0x9D, 0xFF)
    write_reg(0xFE, 0)
    cam_skip(2)
    cam_auto(False, False)
    write_reg(0xFE, 0)
    write_reg(0xB3, 64)
    write_reg(0xB4, 64)
    write_reg(0xB5, 64)
    write_reg(0xAD, R_GAIN)
    write_reg(0xAE, G_GAIN)
    write_reg(0xAF, B_GAIN)
    cam_skip(2)
    cam_auto(False, True)
    write_reg(0xFE, 1)
    write_reg(0x13, 120)
    write_reg(0xFE, 0)
    cam_skip(2)
    write_reg(0xFE, 2)
    write_reg(0xD0, 72)
    write_reg(0xD1, 56)
    write_reg(0xD2, 56)
    write_reg(0xD3, 40)
    write_reg(0xD5, 0)
    write_reg(0xFE, 0)
    cam_skip(2)


# --- balloon portable decisions (generated; edit balloon_cli/pipeline/portable)
import math

# --- confidence.py
"""The per-cell colour confidence grid: update with decay, blob average, lock boost.

The grid is a list of rows (lists of floats), ``params["grid_rows"]`` x
``params["grid_cols"]``; it persists across frames and is updated in place.
"""


def new_confidence_grid(params):
    """A grid of zeros, ``grid_rows`` lists of ``grid_cols`` floats."""
    return [[0.0] * params["grid_cols"] for _ in range(params["grid_rows"])]


def colour_confidence(a, b, params):
    """confidence = 1 / (1 + m/2 + m*m/8), m = squared Mahalanobis distance of (a, b).

    Args:
        a, b: the cell's mean A and B (integers on the board).
        params: needs ``mean`` [a, b] and ``precision`` [[p00, p01], [p10, p11]].
    """
    mean = params["mean"]
    p = params["precision"]
    da = a - mean[0]
    db = b - mean[1]
    # The seed's expression, term for term (so float rounding matches it too).
    m = da * (p[0][0] * da + p[0][1] * db) + db * (p[1][0] * da + p[1][1] * db)
    return 1 / (1 + 0.5 * m + 0.125 * m * m)


def update_confidence(conf, means, params):
    """Fold one frame's cell means into the grid; say which cells to fill in the mask.

    A cell whose confidence exceeds ``params["threshold"]`` gains it (capped at 1.0;
    the seed adds it twice, ``legacy``) and is filled; any other cell decays by
    ``params["decay"]``.

    Args:
        conf: the persistent grid, updated in place.
        means: ``grid_rows`` rows of ``grid_cols`` (a, b) pairs.
        params: the parameter dict.

    Returns:
        The list of (row, col) cells to fill, in raster order.
    """
    if "components" in params:
        return update_confidence_models(conf, means, params)
    threshold = params["threshold"]
    decay = params["decay"]
    twice = params["legacy"]
    # colour_confidence inlined (same expression, same rounding): this loop runs for
    # every cell of every frame, on the camera too.
    ma, mb = params["mean"]
    (p00, p01), (p10, p11) = params["precision"]
    cols = params["grid_cols"]
    filled = []
    # Each value is read into a local once (a, b, v), so that the host's compiled build
    # does this arithmetic on C doubles; the operations are the same either way.
    for r in range(params["grid_rows"]):
        row = conf[r]
        mrow = means[r]
        for c in range(cols):
            ab = mrow[c]
            a = ab[0]
            b = ab[1]
            da = a - ma
            db = b - mb
            m = da * (p00 * da + p01 * db) + db * (p10 * da + p11 * db)
            k = 1 / (1 + 0.5 * m + 0.125 * m * m)
            v = row[c]
            if k > threshold:
                v = min(v + k, 1.0)
                if twice:
                    v = min(v + k, 1.0)
                row[c] = v
                filled.append((r, c))
            else:
                row[c] = v * decay
    return filled


def update_confidence_models(conf, means, params):
    """:func:`update_confidence` for a ``mixture`` and/or a background model.

    Each component is ``[ma, mb, u00, u01, u11]``: its mean and the upper Cholesky factor U
    of its precision (P = U^T U), so the squared Mahalanobis distance is
    ``(u00*da + u01*db)**2 + (u11*db)**2``. A cell's distance m is the smallest over
    ``params["components"]``; it passes when ``m < params["threshold_m2"]`` (the same as
    confidence(m) > threshold) unless a component of ``params["background"]`` is closer
    than ``params["bg_weight"] * m`` (the loop stops at the first such one). Only a cell that
    passes evaluates the background and its confidence 1 / (1 + m/2 + m*m/8).
    """
    limit_m = params["threshold_m2"]
    decay = params["decay"]
    twice = params["legacy"]
    comps = params["components"]
    bg = params["background"]
    bg_weight = params["bg_weight"]
    cols = params["grid_cols"]
    filled = []
    for r in range(params["grid_rows"]):
        row = conf[r]
        mrow = means[r]
        for c in range(cols):
            ab = mrow[c]
            a = ab[0]
            b = ab[1]
            m = 1e30
            for q in comps:
                da = a - q[0]
                db = b - q[1]
                u = q[2] * da + q[3] * db
                v = q[4] * db
                d = u * u + v * v
                if d < m:
                    m = d
            ok = m < limit_m
            if ok and bg:
                bound = bg_weight * m
                for q in bg:
                    da = a - q[0]
                    db = b - q[1]
                    u = q[2] * da + q[3] * db
                    v = q[4] * db
                    if u * u + v * v < bound:
                        ok = False
                        break
            v = row[c]
            if ok:
                k = 1 / (1 + 0.5 * m + 0.125 * m * m)
                v = min(v + k, 1.0)
                if twice:
                    v = min(v + k, 1.0)
                row[c] = v
                filled.append((r, c))
            else:
                row[c] = v * decay
    return filled


def cell_rect(r, c, params):
    """The (x, y, w, h) pixel rectangle of cell (r, c)."""
    cw = params["cell_w"]
    ch = params["cell_h"]
    return (c * cw, r * ch, cw, ch)


def blob_confidence(conf, x, y, w, h, params):
    """avg_conf: the mean confidence of the cells under a blob's bounding box.

    Rows ``y // cell_h`` .. ``min(rows, (y + h) // cell_h + 1) - 1`` and columns
    likewise (the seed's ranges: they reach the cell holding pixel y + h). 0.0 if
    no cell is covered.
    """
    ch = params["cell_h"]
    cw = params["cell_w"]
    total = 0.0
    count = 0
    for r in range(y // ch, min(params["grid_rows"], (y + h) // ch + 1)):
        row = conf[r]
        for c in range(x // cw, min(params["grid_cols"], (x + w) // cw + 1)):
            total += row[c]
            count += 1
    if count > 0:
        total /= count
    return total


def lock_boost(conf, x, y, params):
    """"Stay locked": set the 3x3 cells around pixel (x, y) to full confidence.

    The cell is (int(y) // cell_h, int(x) // cell_w), clamped into the grid.
    """
    rows = params["grid_rows"]
    cols = params["grid_cols"]
    row = max(0, min(rows - 1, int(y) // params["cell_h"]))
    col = max(0, min(cols - 1, int(x) // params["cell_w"]))
    for dr in range(-1, 2):
        for dc in range(-1, 2):
            rr = row + dr
            cc = col + dc
            if 0 <= rr < rows and 0 <= cc < cols:
                conf[rr][cc] = min(conf[rr][cc] + 1.0, 1.0)

# --- blobs.py
"""Blob filtering, scoring and the choice of the target.

A blob is a tuple ``(x, y, w, h, cx, cy, solidity, elongation)`` as ``find_blobs``
reports it (ints for the box and centroid, floats for the shape measures).
"""




def blob_shape_ok(blob, params):
    """Aspect w/h within [aspect_min, aspect_max], solidity >= solidity_min and
    elongation <= elongation_max (OpenMV's elongation is in [0, 1])."""
    aspect = blob[2] / blob[3]
    return (params["aspect_min"] <= aspect <= params["aspect_max"]
            and blob[6] >= params["solidity_min"]
            and blob[7] <= params["elongation_max"])


def blob_score(blob, conf, point, params):
    """score = area (w*h) x avg_conf, x near_boost if the centroid is closer than
    near_radius to ``point`` (the tracker's prediction, or None)."""
    x = blob[0]
    y = blob[1]
    w = blob[2]
    h = blob[3]
    score = (w * h) * blob_confidence(conf, x, y, w, h, params)
    if point is not None:
        dist = math.sqrt((blob[4] - point[0]) ** 2 + (blob[5] - point[1]) ** 2)
        if dist < params["near_radius"]:
            score *= params["near_boost"]
    return score


def choose_blob(blobs, conf, point, params, highlight=None):
    """The target: the shape-filtered blob with the highest score > 0 (first on ties).

    The second stage, with a ``highlight`` function (blob -> ``(l_max, l_mean)`` of the
    frame inside the blob's bounding box, ``get_statistics(roi=box)`` on the camera) and
    ``params["highlight_min"] > 0`` or ``params["l_mean_max"] > 0``: the candidates are
    tried from the highest score down, and the first whose box holds an L of at least
    ``highlight_min`` and whose mean L is at most ``l_mean_max`` (when > 0) wins. A foil
    balloon always shows a specular highlight, and mirrors its darker surroundings over
    most of its surface; a wall, floor, window or curtain patch whose colour passes the
    model lacks the first, or is bright all over. Usually the best candidate passes, so
    this costs one ``get_statistics`` of one blob's box per frame.

    Returns:
        (index into ``blobs``, score), or (-1, 0.0) when none qualifies.
    """
    need = params["highlight_min"]
    ceiling = params["l_mean_max"]
    check = highlight is not None and (need > 0 or ceiling > 0)
    scored = []
    for i in range(len(blobs)):
        blob = blobs[i]
        if blob_shape_ok(blob, params):
            score = blob_score(blob, conf, point, params)
            if score > 0.0:
                scored.append((score, i))
    while len(scored) > 0:
        k = 0
        for j in range(1, len(scored)):
            if scored[j][0] > scored[k][0]:
                k = j
        top = scored.pop(k)
        if not check:
            return (top[1], top[0])
        lit = highlight(blobs[top[1]])
        if lit[0] >= need and (ceiling <= 0 or lit[1] <= ceiling):
            return (top[1], top[0])
    return (-1, 0.0)

# --- kalman.py
"""Constant-velocity Kalman tracker, state [x, y, vx, vy], written state-in/state-out.

``predict(state, params) -> state`` and ``correct(state, z, params) -> state`` never
modify their input. They are written out entry by entry (no list matrices, so the
host's compiled build runs in C doubles), and give the seed's floats bit for bit: the
seed multiplied 4x4 lists, each entry ``acc = 0; acc += a[i][k] * b[k][j]`` for k in
order. With A and H made of literal 0.0 and 1.0, for finite values a ``0.0 * v`` term
is +-0.0 and never changes the sum (which is never -0.0), and ``1.0 * v == v``; so an
entry is ``0.0 + t1 + t2 ...`` over its other terms, left to right. The leading
``0.0 +`` is kept: it turns a -0.0 first term into +0.0, as ``0 + t`` did.
(``tests/pipeline/test_kalman_closed_form.py`` checks this against the matrix code.)

Default (fixed) behaviour vs the seed (``params["legacy"]``):
- the state starts at the first measurement (X = [zx, zy, 0, 0], P = I), not at 0;
- nothing is predicted or smoothed while not tracking;
- the smoothed position starts at the first measurement and follows this frame's
  final estimate (:func:`smooth`), instead of the prediction before the correction.
"""



class KalmanState:
    """x: [x, y, vx, vy]; p: 4x4 covariance (list of rows); s: smoothed [sx, sy] or
    None; tracking: True once a measurement has been taken and not lost since."""

    def __init__(self, x, p, s, tracking):
        self.x = x
        self.p = p
        self.s = s
        self.tracking = tracking


def kf_identity():
    return [[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0],
            [0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0]]


def kf_new(params):
    """The state at start and after a reset: X = 0, P = I, not tracking."""
    return KalmanState([0.0, 0.0, 0.0, 0.0], kf_identity(), None, False)


def predict(state, params):
    """X = A X; P = A P A^T + Q; v *= vel_decay; reset when trace(P[:2, :2]) > max_cov_trace.

    A = [[1, 0, dt, 0], [0, 1, 0, dt], [0, 0, 1, 0], [0, 0, 0, 1]], Q = q I.
    Legacy: runs even when not tracking, and updates the smoothed position with the
    prediction (starting at the first predicted position).
    """
    legacy = params["legacy"]
    if not legacy and not state.tracking:
        return state
    dt = params["dt"]
    q = params["q"]
    vel_decay = params["vel_decay"]
    x0, x1, x2, x3 = state.x
    p0, p1, p2, p3 = state.p
    p00, p01, p02, p03 = p0
    p10, p11, p12, p13 = p1
    p20, p21, p22, p23 = p2
    p30, p31, p32, p33 = p3
    # A X, then the velocity decay
    px = 0.0 + x0 + dt * x2
    py = 0.0 + x1 + dt * x3
    x = [px, py, (0.0 + x2) * vel_decay, (0.0 + x3) * vel_decay]
    # A P (row i of A picks rows i and i + 2 of P)
    a00 = 0.0 + p00 + dt * p20
    a01 = 0.0 + p01 + dt * p21
    a02 = 0.0 + p02 + dt * p22
    a03 = 0.0 + p03 + dt * p23
    a10 = 0.0 + p10 + dt * p30
    a11 = 0.0 + p11 + dt * p31
    a12 = 0.0 + p12 + dt * p32
    a13 = 0.0 + p13 + dt * p33
    a20 = 0.0 + p20
    a21 = 0.0 + p21
    a22 = 0.0 + p22
    a23 = 0.0 + p23
    a30 = 0.0 + p30
    a31 = 0.0 + p31
    a32 = 0.0 + p32
    a33 = 0.0 + p33
    # (A P) A^T + Q: column j of A^T picks columns j and j + 2 of A P (never -0.0,
    # so no leading 0.0 is needed), then q on the diagonal
    t00 = a00 + a02 * dt + q
    t11 = a11 + a13 * dt + q
    p = [[t00, a01 + a03 * dt, a02, a03],
         [a10 + a12 * dt, t11, a12, a13],
         [a20 + a22 * dt, a21 + a23 * dt, a22 + q, a23],
         [a30 + a32 * dt, a31 + a33 * dt, a32, a33 + q]]
    s = state.s
    if legacy:
        alpha = params["pos_smooth_alpha"]
        if s is None:
            s = [px, py]
        else:
            sx = s[0]
            sy = s[1]
            s = [alpha * px + (1 - alpha) * sx, alpha * py + (1 - alpha) * sy]
    tracking = state.tracking
    if t00 + t11 > params["max_cov_trace"]:
        if legacy:
            return KalmanState([0.0, 0.0, 0.0, 0.0], kf_identity(), s, False)
        return kf_new(params)
    return KalmanState(x, p, s, tracking)


def correct(state, z, params):
    """Kalman update with the measured centroid z = (x, y), then blend the velocity
    with the step the correction made: v = vel_alpha * step / dt + (1 - vel_alpha) * v.

    H = [[1, 0, 0, 0], [0, 1, 0, 0]], R = r I; K = P H^T (H P H^T + R)^-1,
    X += K (z - H X), P = (I - K H) P.
    Not legacy: the first measurement (not tracking) initialises the state at z.
    """
    legacy = params["legacy"]
    if not legacy and not state.tracking:
        return KalmanState([float(z[0]), float(z[1]), 0.0, 0.0], kf_identity(),
                           [float(z[0]), float(z[1])], True)
    r = params["r"]
    x0, x1, x2, x3 = state.x
    p0, p1, p2, p3 = state.p
    p00, p01, p02, p03 = p0
    p10, p11, p12, p13 = p1
    p20, p21, p22, p23 = p2
    p30, p31, p32, p33 = p3
    # P H^T: the first two columns of P (its top 2x2 is also H P H^T)
    h00 = 0.0 + p00
    h01 = 0.0 + p01
    h10 = 0.0 + p10
    h11 = 0.0 + p11
    h20 = 0.0 + p20
    h21 = 0.0 + p21
    h30 = 0.0 + p30
    h31 = 0.0 + p31
    # S = H P H^T + R and its inverse
    s00 = h00 + r
    s11 = h11 + r
    det = s00 * s11 - h01 * h10
    i00 = s11 / det
    i01 = -h01 / det
    i10 = -h10 / det
    i11 = s00 / det
    # K = (P H^T) S^-1
    k00 = 0.0 + h00 * i00 + h01 * i10
    k01 = 0.0 + h00 * i01 + h01 * i11
    k10 = 0.0 + h10 * i00 + h11 * i10
    k11 = 0.0 + h10 * i01 + h11 * i11
    k20 = 0.0 + h20 * i00 + h21 * i10
    k21 = 0.0 + h20 * i01 + h21 * i11
    k30 = 0.0 + h30 * i00 + h31 * i10
    k31 = 0.0 + h30 * i01 + h31 * i11
    # X + K y, y = z - H X
    zx = z[0]
    zy = z[1]
    y0 = zx - x0
    y1 = zy - x1
    u0 = x0 + (k00 * y0 + k01 * y1)
    u1 = x1 + (k10 * y0 + k11 * y1)
    u2 = x2 + (k20 * y0 + k21 * y1)
    u3 = x3 + (k30 * y0 + k31 * y1)
    # I - K H: K H is [K, 0] (exactly +0.0 in columns 2, 3)
    m00 = 1.0 - k00
    m01 = 0.0 - k01
    m10 = 0.0 - k10
    m11 = 1.0 - k11
    m20 = 0.0 - k20
    m21 = 0.0 - k21
    m30 = 0.0 - k30
    m31 = 0.0 - k31
    # (I - K H) P: rows 0 and 1 of P, plus row i itself for i = 2, 3 (the 1.0 of I)
    n00 = 0.0 + m00 * p00 + m01 * p10
    n01 = 0.0 + m00 * p01 + m01 * p11
    n02 = 0.0 + m00 * p02 + m01 * p12
    n03 = 0.0 + m00 * p03 + m01 * p13
    n10 = 0.0 + m10 * p00 + m11 * p10
    n11 = 0.0 + m10 * p01 + m11 * p11
    n12 = 0.0 + m10 * p02 + m11 * p12
    n13 = 0.0 + m10 * p03 + m11 * p13
    n20 = 0.0 + m20 * p00 + m21 * p10 + p20
    n21 = 0.0 + m20 * p01 + m21 * p11 + p21
    n22 = 0.0 + m20 * p02 + m21 * p12 + p22
    n23 = 0.0 + m20 * p03 + m21 * p13 + p23
    n30 = 0.0 + m30 * p00 + m31 * p10 + p30
    n31 = 0.0 + m30 * p01 + m31 * p11 + p31
    n32 = 0.0 + m30 * p02 + m31 * p12 + p32
    n33 = 0.0 + m30 * p03 + m31 * p13 + p33
    if not legacy:
        # (I - KH) P is symmetric in exact arithmetic; keep it so in floats.
        n01 = 0.5 * (n01 + n10)
        n10 = n01
        n02 = 0.5 * (n02 + n20)
        n20 = n02
        n03 = 0.5 * (n03 + n30)
        n30 = n03
        n12 = 0.5 * (n12 + n21)
        n21 = n12
        n13 = 0.5 * (n13 + n31)
        n31 = n13
        n23 = 0.5 * (n23 + n32)
        n32 = n23
    p = [[n00, n01, n02, n03], [n10, n11, n12, n13],
         [n20, n21, n22, n23], [n30, n31, n32, n33]]
    # blend the velocity with the correction's step
    dt = params["dt"]
    alpha = params["vel_alpha"]
    vx_obs = (u0 - x0) / dt
    vy_obs = (u1 - x1) / dt
    u2 = alpha * vx_obs + (1 - alpha) * u2
    u3 = alpha * vy_obs + (1 - alpha) * u3
    x = [u0, u1, u2, u3]
    return KalmanState(x, p, state.s, True)


def smooth(state, params):
    """End of a frame (not legacy): move the smoothed position towards the estimate.

    s = alpha * (x, y) + (1 - alpha) * s while tracking; s starts at the first
    measurement (set by :func:`correct`). Legacy: unchanged (the seed smooths in
    :func:`predict`).
    """
    if params["legacy"] or not state.tracking:
        return state
    alpha = params["pos_smooth_alpha"]
    s = state.s
    x = state.x
    if s is None:
        s = [x[0], x[1]]
    else:
        s = [alpha * x[0] + (1 - alpha) * s[0], alpha * x[1] + (1 - alpha) * s[1]]
    return KalmanState(state.x, state.p, s, state.tracking)


def kf_position(state, params):
    """The reported position: legacy (int(sx), int(sy)) (truncated), else (sx, sy)."""
    s = state.s
    if params["legacy"]:
        return (int(s[0]), int(s[1]))
    return (s[0], s[1])


def kf_radius(state, params):
    """Uncertainty radius sqrt(P00 + P11); legacy truncates it to an int."""
    r = math.sqrt(state.p[0][0] + state.p[1][1])
    if params["legacy"]:
        return int(r)
    return r


def kf_gate_point(state, params):
    """The point the near-prediction boost measures from, or None when not tracking.

    Legacy: the truncated smoothed position; otherwise the predicted (x, y).
    """
    if not state.tracking:
        return None
    if params["legacy"]:
        return kf_position(state, params)
    return (state.x[0], state.x[1])

# --- frame.py
"""One frame's decisions after the measurements: track, choose, correct, report, boost.

The camera's main loop and the host :class:`~balloon_cli.pipeline.Detector` both do:

    filled = update_confidence(conf, means, params)   # then fill, binary, close, open
    blobs = ...find_blobs..., as (x, y, w, h, cx, cy, solidity, elongation) tuples
    state, out = decide_frame(conf, state, blobs, params, highlight)
"""



def decide_frame(conf, state, blobs, params, highlight=None):
    """Predict, choose the target among ``blobs``, correct, report and boost.

    Args:
        conf: the confidence grid after this frame's update (the lock boost is
            applied to it in place).
        state: the :class:`KalmanState` from the previous frame.
        blobs: this frame's blob tuples, in ``find_blobs`` order.
        params: the parameter dict.
        highlight: blob -> (largest L, mean L) inside its box (see ``choose_blob``), or
            None to choose without the second stage.

    Returns:
        (state, (index, score, x, y, radius)): index of the chosen blob or -1, its
        score, and the reported track position and radius, or None for x, y and
        radius when not tracking.

    Legacy: the reported point is the smoothed prediction made before the
    correction, and the lock boost is applied whenever tracking, even with no blob.
    """
    state = predict(state, params)
    point = kf_gate_point(state, params)
    chosen = choose_blob(blobs, conf, point, params, highlight)
    index = chosen[0]
    if index >= 0:
        blob = blobs[index]
        state = correct(state, (blob[4], blob[5]), params)
    state = smooth(state, params)
    if not state.tracking:
        return (state, (index, chosen[1], None, None, None))
    pos = kf_position(state, params)
    radius = kf_radius(state, params)
    if params["lock_boost"] and (params["legacy"] or index >= 0):
        lock_boost(conf, pos[0], pos[1], params)
    return (state, (index, chosen[1], pos[0], pos[1], radius))


# --- the detector loop ----------------------------------------------------------------------
def run():
    active = ACTIVE
    p = TARGETS[active]
    rows = p["grid_rows"]
    cols = p["grid_cols"]
    cw = p["cell_w"]
    ch = p["cell_h"]
    k_close = p["close"]
    k_open = p["open"]
    px_min = p["pixels_threshold"]
    area_min = p["area_threshold"]
    merge = p["merge"]
    margin = p["margin"]
    rois = [[(c * cw, r * ch, cw, ch) for c in range(cols)] for r in range(rows)]
    on = [(127, 255)]
    mask = image.Image(p["width"], p["height"], image.GRAYSCALE)
    conf = new_confidence_grid(p)
    state = kf_new(p)
    clock = time.clock()
    usb = OUTPUT["usb"]
    uart = None
    binary = False
    pending = b""
    if OUTPUT["uart"] is not None:
        from pyb import UART
        uart = UART(OUTPUT["uart"]["bus"], OUTPUT["uart"]["baud"])
        binary = OUTPUT["uart"]["format"] == "binary"
    print("BALLOON-MAIN", repr({"format": 2, "profile": PROFILE, "width": p["width"],
                                "height": p["height"], "legacy": p["legacy"],
                                "targets": TARGET_NAMES, "target": active}))
    n = 0
    last = None
    while True:
        clock.tick()
        img = cam_snapshot()
        now = time.ticks_ms()
        dt_ms = None if last is None else time.ticks_diff(now, last)
        dt = "" if dt_ms is None else str(dt_ms)
        last = now
        # measure: the A/B means of every grid cell (integers on the board)
        means = []
        for roi_row in rois:
            mrow = []
            for roi in roi_row:
                s = img.get_statistics(roi=roi)
                mrow.append((s.a_mean(), s.b_mean()))
            means.append(mrow)
        filled = update_confidence(conf, means, p)
        mask.clear()
        for cell in filled:
            mask.draw_rectangle(cell[1] * cw, cell[0] * ch, cw, ch, color=255, fill=True)
        mask.binary(on)
        if k_close > 0:
            mask.close(k_close)
        if k_open > 0:
            mask.open(k_open)
        blobs = []
        for b in mask.find_blobs(on, pixels_threshold=px_min, area_threshold=area_min,
                                 merge=merge, margin=margin):
            blobs.append((b.x(), b.y(), b.w(), b.h(), b.cx(), b.cy(), b.solidity(),
                          b.elongation()))
        # decide: the same code as balloon eval; the second stage reads the L maximum and
        # mean of a candidate's box from this frame (before the overlays are drawn on it)
        highlight = None
        if p["highlight_min"] > 0 or p["l_mean_max"] > 0:   # the active target's
            def highlight(box):
                s = img.get_statistics(roi=(box[0], box[1], box[2], box[3]))
                return (s.l_max(), s.l_mean())
        state, out = decide_frame(conf, state, blobs, p, highlight)
        index = out[0]
        if usb or not binary:
            line = "F," + str(n) + "," + dt + ","
            if state.tracking:
                line += "1," + str(out[2]) + "," + str(out[3]) + "," + str(out[4]) + ","
            else:
                line += "0,,,,"
            if index >= 0:
                b = blobs[index]
                line += (str(b[0]) + "," + str(b[1]) + "," + str(b[2]) + "," + str(b[3]) + ","
                         + str(out[1]))
            else:
                line += ",,,,"
            line += "," + str(crc16(line.encode()))
            if usb:
                print(line)
        if uart is not None:
            # 8N1 without flow control: the write never waits for a reader (README)
            if binary:
                box = None if index < 0 else blobs[index]
                uart.write(link_packet(n, dt_ms, state.tracking, out[2], out[3], out[4], box,
                                       active))
            else:
                uart.write(line + "\n")
            chosen, pending = link_poll(uart, pending)
            if 0 <= chosen < len(TARGETS) and chosen != active:
                active = chosen
                p = TARGETS[active]
                conf = new_confidence_grid(p)
                state = kf_new(p)
                if usb:
                    print("BALLOON-TARGET", repr({"frame": n + 1, "target": active,
                                                  "name": TARGET_NAMES[active]}))
        # the seed's overlays: cross at the track, uncertainty circle, frame rate
        if state.tracking:
            tx = int(out[2])
            ty = int(out[3])
            img.draw_cross(tx, ty, color=(255, 0, 0), size=5)
            img.draw_circle(tx, ty, int(out[4]), color=(0, 0, 255))
        img.draw_string(2, 2, "FPS %.1f" % clock.fps(), color=(255, 255, 255))
        n += 1


cam_setup()
isp_setup()
if GAINS is not None:
    cam_lock_gains(GAINS)
run()
