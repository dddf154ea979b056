"""Frozen oracle: the matrix implementation of the portable Kalman tracker's predict,
correct and smooth, copied verbatim from ``balloon_cli/pipeline/portable/kalman.py``
before they were rewritten in closed scalar form. ``test_kalman_closed_form`` proves
the closed form bit-identical to this. Do not edit: it is the reference.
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


def kf_matmul(a, b):
    n = len(b)
    m = len(b[0])
    out = []
    for i in range(len(a)):
        ai = a[i]
        row = []
        for j in range(m):
            acc = 0
            for k in range(n):
                acc += ai[k] * b[k][j]
            row.append(acc)
        out.append(row)
    return out


def kf_transpose(a):
    return [[a[i][j] for i in range(len(a))] for j in range(len(a[0]))]


def kf_transition(params):
    dt = params["dt"]
    return [[1.0, 0.0, dt, 0.0], [0.0, 1.0, 0.0, dt],
            [0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0]]


def predict(state, params):
    """X = A X; P = A P A^T + Q; v *= vel_decay; reset when trace(P[:2, :2]) > max_cov_trace.

    Legacy: runs even when not tracking, and updates the smoothed position with the
    prediction (starting at the first predicted position).
    """
    legacy = params["legacy"]
    if not legacy and not state.tracking:
        return state
    a = kf_transition(params)
    col = kf_matmul(a, [[v] for v in state.x])
    x = [col[0][0], col[1][0], col[2][0] * params["vel_decay"], col[3][0] * params["vel_decay"]]
    p = kf_matmul(kf_matmul(a, state.p), kf_transpose(a))
    q = params["q"]
    for i in range(4):
        p[i][i] = p[i][i] + q
    s = state.s
    if legacy:
        alpha = params["pos_smooth_alpha"]
        if s is None:
            s = [x[0], x[1]]
        else:
            s = [alpha * x[0] + (1 - alpha) * s[0], alpha * x[1] + (1 - alpha) * s[1]]
    tracking = state.tracking
    if p[0][0] + p[1][1] > params["max_cov_trace"]:
        if legacy:
            return KalmanState([0.0, 0.0, 0.0, 0.0], kf_identity(), s, False)
        return kf_new(params)
    return KalmanState(x, p, s, tracking)


def correct(state, z, params):
    """Kalman update with the measured centroid z = (x, y), then blend the velocity
    with the step the correction made: v = vel_alpha * step / dt + (1 - vel_alpha) * v.

    Not legacy: the first measurement (not tracking) initialises the state at z.
    """
    legacy = params["legacy"]
    if not legacy and not state.tracking:
        return KalmanState([float(z[0]), float(z[1]), 0.0, 0.0], kf_identity(),
                           [float(z[0]), float(z[1])], True)
    h = [[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0]]
    ht = kf_transpose(h)
    r = params["r"]
    s_mat = kf_matmul(kf_matmul(h, state.p), ht)
    s_mat[0][0] = s_mat[0][0] + r
    s_mat[1][1] = s_mat[1][1] + r
    det = s_mat[0][0] * s_mat[1][1] - s_mat[0][1] * s_mat[1][0]
    s_inv = [[s_mat[1][1] / det, -s_mat[0][1] / det], [-s_mat[1][0] / det, s_mat[0][0] / det]]
    k = kf_matmul(kf_matmul(state.p, ht), s_inv)
    x0 = state.x
    y0 = z[0] - x0[0]
    y1 = z[1] - x0[1]
    x = [x0[i] + (k[i][0] * y0 + k[i][1] * y1) for i in range(4)]
    kh = kf_matmul(k, h)
    eye = kf_identity()
    ikh = [[eye[i][j] - kh[i][j] for j in range(4)] for i in range(4)]
    p = kf_matmul(ikh, state.p)
    if not legacy:
        # (I - KH) P is symmetric in exact arithmetic; keep it so in floats.
        for i in range(4):
            for j in range(i + 1, 4):
                m = 0.5 * (p[i][j] + p[j][i])
                p[i][j] = m
                p[j][i] = m
    dt = params["dt"]
    alpha = params["vel_alpha"]
    vx_obs = (x[0] - x0[0]) / dt
    vy_obs = (x[1] - x0[1]) / dt
    x[2] = alpha * vx_obs + (1 - alpha) * x[2]
    x[3] = alpha * vy_obs + (1 - alpha) * x[3]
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
