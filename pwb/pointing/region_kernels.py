"""Compiled twins of the views' thresholding: the mask's box in one pass over the frame,
then the mask and the change image inside the box only.

Stage: pointing, speed (issue 15); as :mod:`pwb.pointing.kernels` (the same results,
checked by ``tests/pwb/pointing/test_kernels.py``). The reference
(:func:`pwb.pointing.shadow_view.analyze_shadow`, :func:`pwb.pointing.side_view.analyze_side`
with ``compiled=False``) thresholds the whole frame into a mask (``cv2.compare``), takes
the mask's bounding box (:func:`pwb.pointing.border.roi_of`) and computes the change image
inside it. Here:

- :func:`threshold_box` reads the frame and its per-camera threshold table once, writing
  nothing: the bounding box of ``image < table`` (or ``>``), exactly ``cv2.boundingRect``
  of the reference's mask;
- :func:`shadow_fill` and :func:`side_fill` write the mask (0/255, as ``cv2.compare``)
  and the change image (as :func:`~pwb.pointing.kernels.shadow_change_into` and
  :func:`~pwb.pointing.kernels.side_change_into`) inside the box grown by its margin, in
  one pass; outside it both are 0, as the reference's are (no pixel of the mask lies
  there).

A frame is most of what a pair reads from memory: one read of it instead of a compare
that also writes a full mask, and a second pass over that mask for its box.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def _box_lt(image, thr):
    """(x, y, w, h) of the pixels ``image < thr``: a count over each row, and over the
    rows that have any a count per column; the box's columns are the first and last
    counted (integer sums: they vectorise)."""
    h, w = image.shape
    y0, y1 = h, -1
    col = np.zeros(w, np.int32)
    for y in range(h):
        im, th = image[y], thr[y]
        n = 0
        for x in range(w):
            n += np.int32(im[x] < th[x])
        if n == 0:
            continue
        if y0 > y:
            y0 = y
        y1 = y
        for x in range(w):
            col[x] += np.int32(im[x] < th[x])
    return _box_of(col, y0, y1)


@njit(cache=True)
def _box_gt(image, thr):
    """As :func:`_box_lt` for ``image > thr``."""
    h, w = image.shape
    y0, y1 = h, -1
    col = np.zeros(w, np.int32)
    for y in range(h):
        im, th = image[y], thr[y]
        n = 0
        for x in range(w):
            n += np.int32(im[x] > th[x])
        if n == 0:
            continue
        if y0 > y:
            y0 = y
        y1 = y
        for x in range(w):
            col[x] += np.int32(im[x] > th[x])
    return _box_of(col, y0, y1)


@njit(cache=True, inline="always")
def _box_of(col, y0, y1):
    if y1 < 0:
        return 0, 0, 0, 0
    x0, x1 = 0, len(col) - 1
    while col[x0] == 0:
        x0 += 1
    while col[x1] == 0:
        x1 -= 1
    return x0, y0, x1 - x0 + 1, y1 - y0 + 1


def threshold_box(image: np.ndarray, thr: np.ndarray, above: bool) -> tuple[int, int, int, int]:
    """``cv2.boundingRect(cv2.compare(image, thr, CMP_GT if above else CMP_LT))``.

    Parameters
    ----------
    image, thr : (H, W) float32
        The frame and its per-camera threshold table (C-contiguous).
    above : bool
        True: the pixels brighter than the table (the side view), False: darker (the
        shadow view).

    Returns
    -------
    (x, y, w, h) : int
        All 0 when no pixel passes.
    """
    return _box_gt(image, thr) if above else _box_lt(image, thr)


@njit(cache=True)
def _shadow_fill(change, mask, image, inv, thr, r0, r1, c0, c1):
    one, zero = np.float32(1.0), np.float32(0.0)
    on, off = np.uint8(255), np.uint8(0)
    for y in range(r0, r1):  # row slices: each loop vectorises
        o, m, im = change[y, c0:c1], mask[y, c0:c1], image[y, c0:c1]
        iv, th = inv[y, c0:c1], thr[y, c0:c1]
        for x in range(c1 - c0):
            o[x] = (one if iv[x] > zero else zero) - im[x] * iv[x]
        for x in range(c1 - c0):
            m[x] = on if im[x] < th[x] else off


def shadow_fill(change: np.ndarray, mask: np.ndarray, image: np.ndarray, inv: np.ndarray,
                thr: np.ndarray, box: tuple[slice, slice]) -> None:
    """In place inside ``box``: ``mask = 255 * (image < thr)`` (uint8) and ``change`` as
    :func:`pwb.pointing.kernels.shadow_change_into` (float32, ``inv`` the inverse
    background)."""
    rows, cols = box
    _shadow_fill(change, mask, image, inv, thr, rows.start, rows.stop, cols.start, cols.stop)


@njit(cache=True)
def _side_fill(change, mask, image, background, thr, r0, r1, c0, c1, scale):
    z, one = np.float32(0.0), np.float32(1.0)
    on, off = np.uint8(255), np.uint8(0)
    for y in range(r0, r1):  # row slices: each loop vectorises
        o, m, im = change[y, c0:c1], mask[y, c0:c1], image[y, c0:c1]
        bg, th = background[y, c0:c1], thr[y, c0:c1]
        for x in range(c1 - c0):
            o[x] = min(max((im[x] - bg[x]) * scale, z), one)
        for x in range(c1 - c0):
            m[x] = on if im[x] > th[x] else off


def side_fill(change: np.ndarray, mask: np.ndarray, image: np.ndarray, background: np.ndarray,
              thr: np.ndarray, box: tuple[slice, slice], full_level: float) -> None:
    """In place inside ``box``: ``mask = 255 * (image > thr)`` (uint8) and ``change`` as
    :func:`pwb.pointing.kernels.side_change_into` (float32)."""
    rows, cols = box
    _side_fill(change, mask, image, background, thr, rows.start, rows.stop, cols.start,
               cols.stop, np.float32(1.0 / full_level))
