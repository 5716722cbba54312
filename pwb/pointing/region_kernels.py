"""Compiled twins of the views' thresholding: the mask's box in one pass over the frame,
then the mask and the change image inside the box only.

Stage: pointing, speed (issue 15); as :mod:`pwb.pointing.kernels` (the same results,
checked by ``tests/pwb/pointing/test_kernels.py``). The reference
(:func:`pwb.pointing.shadow_view.analyze_shadow`, :func:`pwb.pointing.side_view.analyze_side`
with ``compiled=False``) thresholds the whole frame into a mask (``cv2.compare``), takes
the mask's bounding box (:func:`pwb.pointing.change_buffer.roi_of`) and computes the change image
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

:func:`contour_arm` is the body of :func:`pwb.pointing.border.analyze_border`'s loop over
the traced contours (its step-by-step twin :func:`pwb.pointing.border.contour_arm_reference`):
pixel count, the border's runs touched, the farthest point, in one call per contour;
:func:`contour_arm_tip` the same with the fingertip refined in that call (the shadow
view's: :func:`pwb.pointing.line_kernels.refine_tip` of the farthest point).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from pwb.pointing.line_kernels import _refine_tip, contour_scan, farthest

#: Stretches of rows :func:`_box_lt` reads side by side: a frame comes
#: from memory (the camera's), and several streams of rows keep more of it in flight.
_STREAMS = 4


@njit(cache=True, inline="always")
def _count_lt(im, th, col, w):
    """Pixels ``im < th`` of one row; with any, each is counted in ``col`` (integer
    sums: they vectorise)."""
    n = 0
    for x in range(w):
        n += np.int32(im[x] < th[x])
    if n:
        for x in range(w):
            col[x] += np.int32(im[x] < th[x])
    return n


@njit(cache=True)
def _box_lt(image, thr):
    """(x, y, w, h) of the pixels ``image < thr`` (``thr < image`` with the two swapped,
    the side view's ``>``): a count over each row, and over the
    rows that have any a count per column; the box's columns are the first and last
    counted. The rows are read in ``_STREAMS`` stretches side by side (the box does not
    depend on their order)."""
    h, w = image.shape
    y0, y1 = h, -1
    col = np.zeros(w, np.int32)
    step = (h + _STREAMS - 1) // _STREAMS
    for i in range(step):
        for s in range(_STREAMS):
            y = s * step + i
            if y < h and _count_lt(image[y], thr[y], col, w):
                y0 = min(y0, y)
                y1 = max(y1, y)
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
    return _box_lt(thr, image) if above else _box_lt(image, thr)


@njit(cache=True)
def _zero_rest(a, prev, r0, r1, c0, c1):
    """Zero ``a`` on the box ``prev`` ``(r0, r1, c0, c1)`` outside the box given."""
    p0, p1, q0, q1 = prev
    for y in range(p0, p1):
        row = a[y]
        if r0 <= y < r1:
            for x in range(q0, min(q1, c0)):
                row[x] = 0
            for x in range(max(q0, c1), q1):
                row[x] = 0
        else:
            for x in range(q0, q1):
                row[x] = 0


@njit(cache=True)
def _shadow_fill(change, mask, image, inv, thr, r0, r1, c0, c1, prev_c, prev_m):
    _zero_rest(change, prev_c, r0, r1, c0, c1)
    _zero_rest(mask, prev_m, r0, r1, c0, c1)
    one, zero = np.float32(1.0), np.float32(0.0)
    on, off = np.uint8(255), np.uint8(0)
    for y in range(r0, r1):  # row slices: each loop vectorises
        o, m, im = change[y, c0:c1], mask[y, c0:c1], image[y, c0:c1]
        iv, th = inv[y, c0:c1], thr[y, c0:c1]
        for x in range(c1 - c0):
            o[x] = (one if iv[x] > zero else zero) - im[x] * iv[x]
        for x in range(c1 - c0):
            m[x] = on if im[x] < th[x] else off


def _buffers(shape, box, buffer):
    """The change image and the mask to fill, each with the box it is nonzero on."""
    if buffer is None:
        return (np.zeros(shape, np.float32), (0, 0, 0, 0), np.zeros(shape, np.uint8),
                (0, 0, 0, 0))
    change, prev_c = buffer.swap(shape, box)
    mask, prev_m = buffer.mask_buffer().swap(shape, box)
    return change, prev_c, mask, prev_m


def shadow_fill(image: np.ndarray, inv: np.ndarray, thr: np.ndarray,
                box: tuple[slice, slice], buffer=None) -> tuple[np.ndarray, np.ndarray]:
    """The shadow's change image and mask, both 0 outside ``box``: inside it
    ``mask = 255 * (image < thr)`` (uint8) and the change as
    :func:`pwb.pointing.kernels.shadow_change_into` (float32, ``inv`` the inverse
    background).

    Parameters
    ----------
    buffer : pwb.pointing.change_buffer.ChangeBuffer, optional
        Where both are built (only the part of the last box outside this one re-zeroed);
        else new arrays.

    Returns
    -------
    change : (H, W) float32
    mask : (H, W) uint8
    """
    rows, cols = box
    change, prev_c, mask, prev_m = _buffers(image.shape, box, buffer)
    _shadow_fill(change, mask, image, inv, thr, rows.start, rows.stop, cols.start, cols.stop,
                 prev_c, prev_m)
    return change, mask


@njit(cache=True)
def _side_fill(change, mask, image, background, thr, r0, r1, c0, c1, scale, prev_c, prev_m):
    _zero_rest(change, prev_c, r0, r1, c0, c1)
    _zero_rest(mask, prev_m, r0, r1, c0, c1)
    z, one = np.float32(0.0), np.float32(1.0)
    on, off = np.uint8(255), np.uint8(0)
    for y in range(r0, r1):  # row slices: each loop vectorises
        o, m, im = change[y, c0:c1], mask[y, c0:c1], image[y, c0:c1]
        bg, th = background[y, c0:c1], thr[y, c0:c1]
        for x in range(c1 - c0):
            o[x] = min(max((im[x] - bg[x]) * scale, z), one)
        for x in range(c1 - c0):
            m[x] = on if im[x] > th[x] else off


def side_fill(image: np.ndarray, background: np.ndarray, thr: np.ndarray,
              box: tuple[slice, slice], full_level: float, buffer=None
              ) -> tuple[np.ndarray, np.ndarray]:
    """The side view's change image and mask, both 0 outside ``box``: inside it
    ``mask = 255 * (image > thr)`` (uint8) and the change as
    :func:`pwb.pointing.kernels.side_change_into` (float32); ``buffer`` as
    :func:`shadow_fill`."""
    rows, cols = box
    change, prev_c, mask, prev_m = _buffers(image.shape, box, buffer)
    _side_fill(change, mask, image, background, thr, rows.start, rows.stop, cols.start,
               cols.stop, np.float32(1.0 / full_level), prev_c, prev_m)
    return change, mask


@njit(cache=True)
def _grown(x, y, w, h, margin, H, W):
    """:func:`pwb.pointing.change_buffer.grown_box` as ``(r0, r1, c0, c1)``."""
    if w == 0 or h == 0:
        return 0, 0, 0, 0
    return max(y - margin, 0), min(y + h + margin, H), max(x - margin, 0), min(x + w + margin, W)


@njit(cache=True)
def _shadow_regions(change, mask, image, inv, thr, margin, prev_c, prev_m):
    x, y, w, h = _box_lt(image, thr)
    r0, r1, c0, c1 = _grown(x, y, w, h, margin, image.shape[0], image.shape[1])
    _shadow_fill(change, mask, image, inv, thr, r0, r1, c0, c1, prev_c, prev_m)
    return x, y, w, h, r0, r1, c0, c1


@njit(cache=True)
def _side_regions(change, mask, image, background, thr, margin, scale, prev_c, prev_m):
    x, y, w, h = _box_lt(thr, image)
    r0, r1, c0, c1 = _grown(x, y, w, h, margin, image.shape[0], image.shape[1])
    _side_fill(change, mask, image, background, thr, r0, r1, c0, c1, scale, prev_c, prev_m)
    return x, y, w, h, r0, r1, c0, c1


def _current(shape, buffer):
    """The change image and the mask to fill, each with the box it is nonzero on (the
    box filled told to ``buffer`` after, :func:`_filled`)."""
    if buffer is None:
        return (np.zeros(shape, np.float32), (0, 0, 0, 0), np.zeros(shape, np.uint8),
                (0, 0, 0, 0))
    change, prev_c = buffer.current(shape)
    mask, prev_m = buffer.mask_buffer().current(shape)
    return change, prev_c, mask, prev_m


def _filled(out, buffer):
    x, y, w, h, r0, r1, c0, c1 = out
    roi = (slice(r0, r1), slice(c0, c1))
    if buffer is not None:
        buffer.filled(roi)
        buffer.mask_buffer().filled(roi)
    return (x, y, w, h), roi


def shadow_regions(image: np.ndarray, inv: np.ndarray, thr: np.ndarray, margin: int,
                   buffer=None) -> tuple[tuple[int, int, int, int], tuple[slice, slice],
                                         np.ndarray, np.ndarray]:
    """:func:`threshold_box` (below ``thr``), its box grown by ``margin``
    (:func:`pwb.pointing.change_buffer.grown_box`) and :func:`shadow_fill` there, in one call.

    Returns
    -------
    box : (x, y, w, h) int
    roi : (rows, cols) slices
    change : (H, W) float32
    mask : (H, W) uint8
    """
    change, prev_c, mask, prev_m = _current(image.shape, buffer)
    box, roi = _filled(_shadow_regions(change, mask, image, inv, thr, int(margin), prev_c,
                                       prev_m), buffer)
    return box, roi, change, mask


def side_regions(image: np.ndarray, background: np.ndarray, thr: np.ndarray, margin: int,
                 full_level: float, buffer=None
                 ) -> tuple[tuple[int, int, int, int], tuple[slice, slice], np.ndarray,
                            np.ndarray]:
    """:func:`threshold_box` (above ``thr``), its box grown by ``margin`` and
    :func:`side_fill` there, in one call; returns as :func:`shadow_regions`."""
    change, prev_c, mask, prev_m = _current(image.shape, buffer)
    box, roi = _filled(_side_regions(change, mask, image, background, thr, int(margin),
                                     np.float32(1.0 / full_level), prev_c, prev_m), buffer)
    return box, roi, change, mask


@njit(cache=True)
def _border_runs(line, prof, level, off, n):
    """(K, 2) int64 runs and (K, 2) float64 sub-pixel spans of :func:`border_runs`, of
    ``line`` and ``prof`` the stretch from ``off`` of lines ``n`` long that are 0 beyond it
    (indices and ends as the whole lines'; the whole lines: 0 and their length)."""
    m = len(line)
    runs = np.empty((m // 2 + 1, 2), np.int64)
    k = 0
    x = 0
    while x < m:
        if line[x] != 0:
            s = x
            while x + 1 < m and line[x + 1] != 0:
                x += 1
            runs[k, 0], runs[k, 1] = s + off, x + off
            k += 1
        x += 1
    spans = np.empty((k, 2))
    lv = np.float32(level)
    tiny = np.float32(1e-9)
    z = np.float32(0.0)
    for i in range(k):
        s, e = runs[i, 0], runs[i, 1]
        lo, hi = s - 0.5, e + 0.5
        if s > 0:
            a, b = prof[s - 1 - off] if s > off else z, prof[s - off]
            d = b - a
            lo = (s - 1) + np.float64((lv - a) / (tiny if tiny > d else d))
        if e < n - 1:
            a, b = prof[e - off], prof[e + 1 - off] if e + 1 - off < m else z
            d = a - b
            hi = e + np.float64((a - lv) / (tiny if tiny > d else d))
        spans[i, 0], spans[i, 1] = lo, hi
    return runs[:k].copy(), spans


def border_runs(line: np.ndarray, prof: np.ndarray, level: float
                ) -> tuple[list[tuple[int, int]], list[tuple[float, float]]]:
    """The runs of nonzero ``line`` and their sub-pixel spans along ``prof``:
    :func:`pwb.pointing.border._runs` and :func:`~pwb.pointing.border._refine_run` of each
    (the fraction in float32, as numpy computes it on the float32 profile).

    Parameters
    ----------
    line : (N,) uint8
        The mask along the border.
    prof : (N,) float32
        The change image along the border.
    level : float

    Returns
    -------
    runs : list of (int, int)
        Inclusive ``(start, end)``, in order.
    spans : list of (float, float)
    """
    runs, spans = _border_runs(line, prof, float(level), 0, len(line))
    return [tuple(r) for r in runs.tolist()], [tuple(sp) for sp in spans.tolist()]


def border_runs_in(line: np.ndarray, prof: np.ndarray, level: float, lo: int, hi: int
                   ) -> tuple[list[list[int]], list[list[float]]]:
    """:func:`border_runs` of lines that are 0 (both) outside ``[lo, hi)``, reading only
    that stretch (a column of a frame is a cache line a pixel: the side view's border),
    each run and span a list.

    The same indices and spans as :func:`border_runs` of the whole lines."""
    runs, spans = _border_runs(line[lo:hi], prof[lo:hi], float(level), lo, len(line))
    return runs.tolist(), spans.tolist()


#: :func:`contour_arm` states: a region too small, touching no usable stretch of the
#: border, touching it in several (two arms merged), one arm.
SMALL, UNTOUCHED, MERGED, ARM = 0, 1, 2, 3


@njit(cache=True)
def contour_arm(pts, axis, line, prof, level, lo, hi, min_area_px, min_segment_px,
                join_segments):
    """One traced contour of :func:`pwb.pointing.border.analyze_border` in one call: its
    pixel count (:func:`pwb.pointing.line_kernels.contour_scan`'s area plus half its
    boundary), the border's runs it touches (:func:`border_runs_in` of ``line``, ``prof``
    at ``level`` in ``[lo, hi)``) that are at least ``min_segment_px`` long, and the
    contour point farthest from the middle of their extent
    (:func:`pwb.pointing.line_kernels.farthest`).

    Returns
    -------
    (state, area, lo, hi, k)
        ``state`` one of ``SMALL, UNTOUCHED, MERGED, ARM``; ``lo, hi`` the sub-pixel
        extent along the border (the first touched span's start, the last's end) and
        ``k`` the farthest point's index (ARM only).
    """
    poly_area, n_on, lo_b, hi_b = contour_scan(pts, axis)
    area = int(poly_area + 0.5 * len(pts) + 1)
    if area < min_area_px:
        return SMALL, area, 0.0, 0.0, 0
    first, last, count = -1, -1, 0
    if n_on:
        runs, spans = _border_runs(line[lo:hi], prof[lo:hi], level, lo, len(line))
        for j in range(len(runs)):
            if (runs[j, 0] <= hi_b and runs[j, 1] >= lo_b
                    and spans[j, 1] - spans[j, 0] >= min_segment_px):
                if first < 0:
                    first = j
                last = j
                count += 1
    if count == 0:
        return UNTOUCHED, area, 0.0, 0.0, 0
    if count > 1 and not join_segments:
        return MERGED, area, 0.0, 0.0, 0
    s0, s1 = spans[first, 0], spans[last, 1]
    mid = 0.5 * (s0 + s1)
    if axis == 1:
        k = farthest(pts, mid, 0.0)
    else:
        k = farthest(pts, 0.0, mid)
    return ARM, area, s0, s1, k


@njit(cache=True)
def contour_arm_tip(pts, axis, line, prof, level, lo, hi, min_area_px, min_segment_px,
                    join_segments, img, offs, ts, step):
    """:func:`contour_arm` and, for an arm, its refined fingertip in the same call:
    :func:`pwb.pointing.line_kernels.refine_tip` of ``img`` (float32, the change image)
    from the touching segment's middle (on the border) to the farthest contour point,
    with its lateral offsets ``offs`` and steps ``ts`` of ``step`` px (``across_px`` 2).

    Returns
    -------
    (state, area, lo, hi, k, tip_x, tip_y)
        As :func:`contour_arm`, and the refined tip (0, 0 unless ``state`` is ARM).
    """
    state, area, s0, s1, k = contour_arm(pts, axis, line, prof, level, lo, hi, min_area_px,
                                         min_segment_px, join_segments)
    tx, ty = 0.0, 0.0
    if state == ARM:
        mid = 0.5 * (s0 + s1)
        ox, oy = (mid, 0.0) if axis == 1 else (0.0, mid)
        tx, ty = _refine_tip(img, ox, oy, np.float64(pts[k, 0]), np.float64(pts[k, 1]),
                             level, offs, ts, step, 2.0)
    return state, area, s0, s1, k, tx, ty
