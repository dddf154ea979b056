"""The synthetic clip of the `balloon view` tests."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

REPO = Path(__file__).resolve().parents[2]
GREY_BGR = (128, 128, 128)
GREEN_BGR = (60, 170, 40)  # inside profiles/green-samples.toml's model, as the Nicla sees it
#: The clip's still green patch, in frame pixels (x0, y0, x1, y1): the drags go inside it.
PATCH = (88, 49, 144, 91)


def clip_frame(i: int) -> np.ndarray:
    """240x160: a still green patch and a green disc sweeping along the bottom, on grey."""
    f = np.full((160, 240, 3), GREY_BGR, np.uint8)
    x0, y0, x1, y1 = PATCH
    cv2.rectangle(f, (x0, y0), (x1 - 1, y1 - 1), GREEN_BGR, -1)
    cv2.circle(f, (20 + (7 * i) % 200, 130), 14, GREEN_BGR, -1)
    return f
