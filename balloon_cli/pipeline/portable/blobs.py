"""Blob filtering, scoring and the choice of the target.

A blob is a tuple ``(x, y, w, h, cx, cy, solidity, elongation)`` as ``find_blobs``
reports it (ints for the box and centroid, floats for the shape measures).
"""

import math

from .confidence import blob_confidence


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
