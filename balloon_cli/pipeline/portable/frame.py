"""One frame's decisions after the measurements: track, choose, correct, report, boost.

The camera's main loop and the host :class:`~balloon_cli.pipeline.Detector` both do:

    filled = update_confidence(conf, means, params)   # then fill, binary, close, open
    blobs = ...find_blobs..., as (x, y, w, h, cx, cy, solidity, elongation) tuples
    state, out = decide_frame(conf, state, blobs, params, highlight)
"""

from .blobs import choose_blob
from .confidence import lock_boost
from .kalman import correct, kf_gate_point, kf_position, kf_radius, predict, smooth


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
