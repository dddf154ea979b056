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
