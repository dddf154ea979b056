"""GRAYSCALE ``binary / erode / dilate / open / close`` and ``draw_rectangle(fill=True)``.

Firmware rules: the window is (2k + 1)^2; a pixel counts as set if non-zero;
coordinates are clamped at the borders (replicate, so border pixels can count
several times); every output pixel reads only the unmodified input. Erode writes
0 or keeps the original value, dilate writes 255 or keeps it. With threshold t:
erode clears a pixel when fewer than n - t window pixels are set, dilate sets it
when more than t are (n = (2k + 1)^2). threshold 0 is the usual min/max filter,
done with OpenCV (``BORDER_REPLICATE``); on 0/255 masks ``close``/``open`` are just two
OpenCV passes.
"""

from __future__ import annotations

from functools import lru_cache

import cv2
import numpy as np
from numpy.typing import NDArray

__all__ = ["binary", "close", "dilate", "erode", "fill_rect", "open_"]


def _gray(img: NDArray[np.uint8]) -> NDArray[np.uint8]:
    arr = np.asarray(img)
    if arr.ndim != 2 or arr.dtype != np.uint8:
        raise ValueError(f"expected an (H, W) uint8 GRAYSCALE image, got {arr.dtype} {arr.shape}")
    return arr


def _check_k(k: int) -> int:
    if int(k) < 0:
        raise ValueError(f"kernel size must be >= 0, got {k}")
    return int(k)


@lru_cache(maxsize=16)
def _kernel(k: int) -> NDArray[np.uint8]:
    kernel = np.ones((2 * k + 1, 2 * k + 1), np.uint8)
    kernel.setflags(write=False)
    return kernel


def _set255(g: NDArray[np.uint8]) -> NDArray[np.uint8]:
    """255 where g is non-zero; ``g`` itself when it is already a 0/255 mask."""
    set255 = cv2.threshold(g, 0, 255, cv2.THRESH_BINARY)[1]
    # On a 0/255 mask the result equals g: then erode/dilate need no AND/OR with g.
    return g if cv2.countNonZero(cv2.bitwise_xor(set255, g)) == 0 else set255


def _set_count(set_mask: NDArray[np.uint8], k: int) -> NDArray[np.int32]:
    """Number of set pixels in each clamped (2k+1)^2 window."""
    # Pad by replication explicitly: it is exact for windows larger than the image too.
    padded = np.pad(set_mask, k, mode="edge").astype(np.int32)
    integral = cv2.integral(padded.astype(np.uint8), sdepth=cv2.CV_32S)
    h, w = set_mask.shape
    d = 2 * k + 1
    return (integral[d : d + h, d : d + w] - integral[:h, d : d + w] - integral[d : d + h, :w] + integral[:h, :w]).astype(
        np.int32
    )


def binary(gray: NDArray[np.uint8], lo: int, hi: int) -> NDArray[np.uint8]:
    """``img.binary([(lo, hi)])`` on GRAYSCALE: 255 where lo <= p <= hi, else 0.

    Args:
        gray: (H, W) uint8 image.
        lo, hi: inclusive threshold range.

    Returns:
        New (H, W) uint8 0/255 mask.
    """
    g = _gray(gray)
    return np.where((g >= lo) & (g <= hi), np.uint8(255), np.uint8(0)).astype(np.uint8)


def erode(gray: NDArray[np.uint8], k: int, threshold: int = 0) -> NDArray[np.uint8]:
    """``img.erode(k, threshold=t)``: clear pixels with fewer than n - t set window pixels.

    Args:
        gray: (H, W) uint8 image (not modified).
        k: kernel size; the window is (2k + 1) x (2k + 1).
        threshold: the firmware's ``threshold=`` keyword (0 = all window pixels set).

    Returns:
        New (H, W) uint8 image: 0 where cleared, the original value elsewhere.
    """
    g = _gray(gray)
    k = _check_k(k)
    if threshold == 0:
        # keep iff the whole clamped window is set: min filter of the 0/255 set mask, then AND.
        set255 = _set255(g)
        keep = cv2.erode(set255, _kernel(k), borderType=cv2.BORDER_REPLICATE)
        return keep if set255 is g and k else cv2.bitwise_and(g, keep)
    set_mask = (g > 0).view(np.uint8)
    n = (2 * k + 1) ** 2
    keep = _set_count(set_mask, k) >= n - int(threshold)
    return np.where(keep, g, np.uint8(0)).astype(np.uint8)


def dilate(gray: NDArray[np.uint8], k: int, threshold: int = 0) -> NDArray[np.uint8]:
    """``img.dilate(k, threshold=t)``: set pixels with more than t set window pixels.

    Args:
        gray: (H, W) uint8 image (not modified).
        k: kernel size; the window is (2k + 1) x (2k + 1).
        threshold: the firmware's ``threshold=`` keyword (0 = any window pixel set).

    Returns:
        New (H, W) uint8 image: 255 where set, the original value elsewhere.
    """
    g = _gray(gray)
    k = _check_k(k)
    if threshold == 0:
        # set iff any clamped window pixel is set: max filter of the 0/255 set mask, then OR.
        set255 = _set255(g)
        on = cv2.dilate(set255, _kernel(k), borderType=cv2.BORDER_REPLICATE)
        return on if set255 is g and k else cv2.bitwise_or(g, on)
    set_mask = (g > 0).view(np.uint8)
    on = _set_count(set_mask, k) > int(threshold)
    return np.where(on, np.uint8(255), g).astype(np.uint8)


def _binary_pair(gray: NDArray[np.uint8], k: int, first_dilate: bool) -> NDArray[np.uint8] | None:
    """close/open with threshold 0 and k > 0 of a 0/255 mask in two OpenCV passes, else None."""
    g = _gray(gray)
    if k <= 0 or _set255(g) is not g:
        return None
    kernel = _kernel(k)
    if first_dilate:
        return cv2.erode(cv2.dilate(g, kernel, borderType=cv2.BORDER_REPLICATE), kernel, borderType=cv2.BORDER_REPLICATE)
    return cv2.dilate(cv2.erode(g, kernel, borderType=cv2.BORDER_REPLICATE), kernel, borderType=cv2.BORDER_REPLICATE)


def open_(gray: NDArray[np.uint8], k: int, threshold: int = 0) -> NDArray[np.uint8]:
    """``img.open(k, threshold=t)`` = erode then dilate.

    Args:
        gray: (H, W) uint8 image (not modified).
        k: kernel size.
        threshold: see :func:`erode` / :func:`dilate`.

    Returns:
        New (H, W) uint8 image.
    """
    if threshold == 0:
        fast = _binary_pair(gray, _check_k(k), first_dilate=False)
        if fast is not None:
            return fast
    return dilate(erode(gray, k, threshold), k, threshold)


def close(gray: NDArray[np.uint8], k: int, threshold: int = 0) -> NDArray[np.uint8]:
    """``img.close(k, threshold=t)`` = dilate then erode.

    Args:
        gray: (H, W) uint8 image (not modified).
        k: kernel size.
        threshold: see :func:`erode` / :func:`dilate`.

    Returns:
        New (H, W) uint8 image.
    """
    if threshold == 0:
        fast = _binary_pair(gray, _check_k(k), first_dilate=True)
        if fast is not None:
            return fast
    return erode(dilate(gray, k, threshold), k, threshold)


def fill_rect(gray: NDArray[np.uint8], x: int, y: int, w: int, h: int, value: int = 255) -> NDArray[np.uint8]:
    """``draw_rectangle(x, y, w, h, value, fill=True)`` in place, clipped to the image.

    Args:
        gray: (H, W) uint8 image, modified in place.
        x, y, w, h: rectangle; fills columns x .. x+w-1 and rows y .. y+h-1.
        value: fill value 0..255.

    Returns:
        The same array, for chaining.
    """
    g = _gray(gray)
    H, W = g.shape
    x0, y0 = max(int(x), 0), max(int(y), 0)
    x1, y1 = min(int(x) + int(w), W), min(int(y) + int(h), H)
    if x1 > x0 and y1 > y0:
        g[y0:y1, x0:x1] = value
    return g
