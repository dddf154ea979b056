"""The one parameter dict the portable decisions read, built from a profile.

The dict holds only numbers, bools and lists of numbers, so it can be embedded
into the camera's ``main.py`` with ``repr()`` and read back with ``ast.literal_eval``.
"""

from __future__ import annotations

from typing import Any

from balloon_cli.errors import ProfileError
from balloon_cli.profile import Profile

#: Keys of the dict, in the order they are emitted.
PARAM_KEYS = (
    "legacy", "width", "height", "grid_rows", "grid_cols", "cell_w", "cell_h",
    "mean", "precision", "threshold", "decay",
    "close", "open", "pixels_threshold", "area_threshold", "merge", "margin",
    "aspect_min", "aspect_max", "solidity_min", "elongation_max",
    "near_radius", "near_boost", "lock_boost", "highlight_min", "l_mean_max",
    "dt", "q", "r", "vel_alpha", "vel_decay", "pos_smooth_alpha", "max_cov_trace",
)
#: Keys appended after :data:`PARAM_KEYS` when the colour model is not the plain gaussian
#: (``mixture``, or any model with a ``[colour.background]``); the plain gaussian's dict is
#: exactly :data:`PARAM_KEYS`, so its main.py and decisions are unchanged.
MODEL_PARAM_KEYS = ("components", "background", "bg_weight", "threshold_m2")


def params_from_profile(profile: Profile, target: str | int | None = None) -> dict[str, Any]:
    """Build the decision parameters of `profile` (numbers, bools and lists only).

    Args:
        profile: a profile with a ``[colour]`` model.
        target: the colour target (name or id; None: the active one). Targets share every
            parameter but the colour model's.

    Returns:
        A dict with the keys of :data:`PARAM_KEYS`; e.g. ``params["cell_w"]`` is
        ``width // grid_cols`` in pixels.

    Raises:
        ProfileError: without a colour model, or when the grid does not fit the frame.

    Example:
        >>> params_from_profile(p)["threshold"]  # doctest: +SKIP
        0.12962962962962962
    """
    colour = profile.require_colour(target)
    det, trk = profile.detector, profile.tracker
    legacy = bool(profile.profile.legacy)
    width, height = profile.camera.resolution_wh
    cell_w, cell_h = width // det.grid_cols, height // det.grid_rows
    if cell_w < 1 or cell_h < 1:
        raise ProfileError(
            f"the {det.grid_rows}x{det.grid_cols} grid cannot divide the "
            f"{profile.camera.framesize} frame ({width}x{height}): cells must be at least "
            f"1 pixel", hint="lower detector.grid_rows / detector.grid_cols")
    prec = colour.precision
    # The seed computes T = 0.35 * (1.0 / SENSITIVITY); keep its float under legacy.
    threshold = (det.threshold_factor * (1.0 / det.sensitivity)) if legacy else det.threshold
    out: dict[str, Any] = {
        "legacy": legacy,
        "width": int(width),
        "height": int(height),
        "grid_rows": int(det.grid_rows),
        "grid_cols": int(det.grid_cols),
        "cell_w": int(cell_w),
        "cell_h": int(cell_h),
        "mean": [float(colour.mean[0]), float(colour.mean[1])],
        "precision": [[float(prec[0][0]), float(prec[0][1])],
                      [float(prec[1][0]), float(prec[1][1])]],
        "threshold": float(threshold),
        "decay": float(det.decay),
        "close": int(det.close),
        "open": int(det.open),
        "pixels_threshold": int(det.pixels_threshold),
        "area_threshold": int(det.area_threshold),
        "merge": bool(det.merge),
        "margin": int(det.margin),
        "aspect_min": float(det.aspect_min),
        "aspect_max": float(det.aspect_max),
        "solidity_min": float(det.solidity_min),
        "elongation_max": float(det.elongation_max),
        "near_radius": float(det.near_radius),
        "near_boost": float(det.near_boost),
        "lock_boost": bool(det.lock_boost),
        # The seed has no second stage: legacy = true never checks highlights.
        "highlight_min": 0 if legacy else int(det.highlight_min),
        "l_mean_max": 0 if legacy else int(colour.l_mean_max),
        "dt": float(trk.dt),
        "q": float(trk.q),
        "r": float(trk.r),
        "vel_alpha": float(trk.vel_alpha),
        "vel_decay": float(trk.vel_decay),
        "pos_smooth_alpha": float(trk.pos_smooth_alpha),
        "max_cov_trace": float(trk.max_cov_trace),
    }
    assert tuple(out) == PARAM_KEYS
    if not colour.is_plain_gaussian:
        from balloon_cli.colour.mixture import model_params

        out.update(model_params(colour, out["threshold"]))
        assert tuple(out) == PARAM_KEYS + MODEL_PARAM_KEYS
    return out
