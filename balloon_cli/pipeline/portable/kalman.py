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

import math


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
