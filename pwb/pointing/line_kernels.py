"""Compiled twins of the searches along one image line: the fingertip's sub-pixel edge and
the side view's crossings of the light's rays.

Stage: pointing, speed (issue 15); as :mod:`pwb.pointing.kernels` (the same bilinear
samples, the same results to float rounding, checked by
``tests/pwb/pointing/test_kernels.py``), for

- :func:`refine_tip` of :func:`pwb.pointing.border.refine_tip`;
- :func:`local_tip` of :func:`pwb.pointing.side_view.local_tip`;
- :func:`first_crossing` of :func:`pwb.pointing.side_view.first_crossing`;
- :func:`last_exit` of :func:`pwb.pointing.side_view.last_exit`;
- :func:`knot_interp`, the light lines' interpolation matrix applied to the knots;
- :func:`contour_scan` and :func:`farthest`, a traced region's area, its points on the
  border and its farthest point (:func:`pwb.pointing.border.analyze_border`).
- :func:`mask_box`, ``cv2.boundingRect`` of a mask (:func:`pwb.pointing.change_buffer.roi_of`).
"""

from __future__ import annotations

import math
import sys

import numpy as np
from numba import njit

from pwb.pointing.kernels import _arange, _bl, _f32


@njit(cache=True)
def _refine_tip(img, ox, oy, tx, ty, level, offs, ts, step, across_px):
    """(x, y) of :func:`refine_tip` (``tip`` itself where it gives the pixel tip)."""
    dx, dy = tx - ox, ty - oy
    n = math.hypot(dx, dy)
    if n < 1e-6:
        return tx, ty
    dx, dy = dx / n, dy / n
    px, py = -dy, dx
    # lateral: change-weighted centre of a profile across the axis, one pixel behind the tip
    ws = 0.0
    wo = 0.0
    for o in offs:
        v = max(_bl(img, (tx - dx) + o * px, (ty - dy) + o * py) - 0.05, 0.0)
        ws += v
        wo += o * v
    lat = wo / ws if ws > 1e-6 else 0.0
    lat = min(max(lat, -across_px), across_px)
    bx, by = tx + lat * px, ty + lat * py
    # along: the first sample at or above level, then the first one below it after that
    k = -1
    prev = 0.0
    for i in range(len(ts)):
        v = _bl(img, bx + ts[i] * dx, by + ts[i] * dy)
        if k < 0:
            if v >= level:
                k = i
        elif v < level:
            t = ts[0] + (i - 1 + (prev - level) / max(prev - v, 1e-9)) * step
            return bx + t * dx, by + t * dy
        prev = v
    if k < 0:
        return tx, ty
    return bx, by


def refine_tip(change: np.ndarray, origin: np.ndarray, tip: np.ndarray, level: float,
               *, reach_px: float = 4.0, step_px: float = 0.125,
               across_px: float = 2.0) -> np.ndarray:
    """:func:`pwb.pointing.border.refine_tip`, compiled (same parameters and result)."""
    offs = _arange(-across_px - 1.0, across_px + 1.0, 0.5)
    ts = _arange(-float(reach_px), float(reach_px), float(step_px))
    x, y = _refine_tip(_f32(change), float(origin[0]), float(origin[1]), float(tip[0]),
                       float(tip[1]), float(level), offs, ts, float(step_px),
                       float(across_px))
    return np.array([x, y])


@njit(cache=True)
def _local_tip(img, u0, v0, fx, fy, level, radius_px):
    h, w = img.shape
    x0, x1 = max(u0 - radius_px, 0), min(u0 + radius_px + 1, w)
    y0, y1 = max(v0 - radius_px, 0), min(v0 + radius_px + 1, h)
    best = -1.0
    bu = bv = -1
    for v in range(y0, y1):
        for u in range(x0, x1):
            if img[v, u] > level:
                d = (u - fx) ** 2 + (v - fy) ** 2
                if d > best:
                    best, bu, bv = d, u, v
    return bu, bv


def local_tip(change: np.ndarray, near_img: np.ndarray, from_img: np.ndarray, level: float,
              *, radius_px: int = 6) -> np.ndarray | None:
    """:func:`pwb.pointing.side_view.local_tip`, compiled (same parameters and result)."""
    img = _f32(change)
    fx, fy = float(from_img[0]), float(from_img[1])
    bu, bv = _local_tip(img, int(round(near_img[0])), int(round(near_img[1])), fx, fy,
                        float(level), int(radius_px))
    if bu < 0:
        return None
    return refine_tip(img, from_img, np.array([bu, bv], np.float64), level)


@njit(cache=True)
def _on_line(img, line, i, lo, hu, hv, r0, r1, c0, c1):
    """Bilinear sample ``i`` of (N, 2) ``line``; -1 outside ``[lo, hu] x [lo, hv]``; 0
    where its cell lies wholly outside rows ``[r0, r1)`` and columns ``[c0, c1)``, beyond
    which ``img`` is 0 (a bilinear sample of 0 pixels; not computed)."""
    u, v = line[i, 0], line[i, 1]
    if u >= lo and u <= hu and v >= lo and v <= hv:
        # the cell's pixels are floor(float32(u)) and the next: float32 moves u by far
        # less than 0.01 px here
        if u + 1.01 < c0 or u - 0.01 >= c1 or v + 1.01 < r0 or v - 0.01 >= r1:
            return 0.0
        return _bl(img, u, v)
    return -1.0


@njit(cache=True)
def _last_exit(img, line, level):
    h, w = img.shape
    return _last_exit_in(img, line, level, 0, h, 0, w)


@njit(cache=True)
def _last_exit_in(img, line, level, r0, r1, c0, c1):
    """The profile's last sample above ``level`` and the one after it, sampled from the
    line's end back to it only (the samples before it do not change the result);
    ``img`` is 0 outside rows ``[r0, r1)`` and columns ``[c0, c1)`` (:func:`_on_line`)."""
    h, w = img.shape
    n = len(line)
    i = -1
    a = b = 0.0
    for j in range(n - 1, -1, -1):
        p = _on_line(img, line, j, 0.0, w - 1.0, h - 1.0, r0, r1, c0, c1)
        if p > level:
            i, a = j, p
            break
        b = p  # the sample after the next one looked at
    if i < 0 or i == n - 1:
        return -1.0
    return i + (a - level) / max(a - b, 1e-9)


def last_exit(change: np.ndarray, line_img: np.ndarray, level: float) -> float | None:
    """:func:`pwb.pointing.side_view.last_exit`, compiled (same parameters and result)."""
    idx = _last_exit(_f32(change), np.ascontiguousarray(line_img, np.float64), float(level))
    return None if idx < 0 else float(idx)


@njit(cache=True)
def _first_crossing(img, line, level, margin_px):
    h, w = img.shape
    return _first_crossing_in(img, line, level, margin_px, 0, h, 0, w)


@njit(cache=True)
def _first_crossing_in(img, line, level, margin_px, r0, r1, c0, c1):
    """The middle of the profile's first run above ``level``, sampled from the line's start
    to the sample after that run only (the later ones do not change the result); ``img``
    is 0 outside rows ``[r0, r1)`` and columns ``[c0, c1)`` (:func:`_on_line`)."""
    h, w = img.shape
    lo_b, hu, hv = margin_px, w - 1 - margin_px, h - 1 - margin_px
    n = len(line)
    i0 = -1
    before = first = 0.0
    for j in range(n):
        p = _on_line(img, line, j, lo_b, hu, hv, r0, r1, c0, c1)
        if p > level:
            i0, first = j, p
            break
        before = p
    if i0 < 0:
        return -1.0
    i1 = n - 1
    last, after = first, 0.0
    for j in range(i0 + 1, n):
        p = _on_line(img, line, j, lo_b, hu, hv, r0, r1, c0, c1)
        if not p > level:
            i1, after = j - 1, p
            break
        last = p
    if i0 == 0 or i1 == n - 1 or before < 0 or after < 0:
        return -1.0
    lo = i0 - 1 + (level - before) / max(first - before, 1e-9)
    hi = i1 + (last - level) / max(last - after, 1e-9)
    return 0.5 * (lo + hi)


def first_crossing(change: np.ndarray, line_img: np.ndarray, level: float,
                   *, margin_px: float = 1.0) -> float | None:
    """:func:`pwb.pointing.side_view.first_crossing`, compiled (same parameters and
    result)."""
    idx = _first_crossing(_f32(change), np.ascontiguousarray(line_img, np.float64), float(level),
                          float(margin_px))
    return None if idx < 0 else float(idx)


@njit(cache=True)
def _knot_interp(uvk, J, Wa, Wb):
    n, m = len(J), uvk.shape[1]
    out = np.empty((n, m))
    for i in range(n):
        j = J[i]
        for c in range(m):
            out[i, c] = Wa[i] * uvk[j, c] + Wb[i] * uvk[j + 1, c]
    return out


def knot_interp(W: np.ndarray, uvk: np.ndarray) -> np.ndarray:
    """``W @ uvk`` for a (N, K) linear-interpolation matrix ``W`` (at most two
    neighbouring nonzeros a row, as :func:`pwb.pointing.triangulation._line_tables` makes
    it) and (K, M) knot values: the two terms of each row, compiled."""
    entry = _SPARSE.get(id(W))
    if entry is None or entry[0] is not W:
        K = W.shape[1]
        J = np.minimum(np.argmax(W > 0, axis=1), K - 2)
        rows = np.arange(len(W))
        Wa, Wb = W[rows, J].copy(), W[rows, J + 1].copy()
        if not np.array_equal(np.count_nonzero(W, axis=1),
                              np.count_nonzero(np.stack([Wa, Wb], 1), axis=1)):
            raise ValueError("knot_interp needs at most two neighbouring weights a row")
        entry = _SPARSE[id(W)] = (W, J, Wa, Wb)
        if len(_SPARSE) > 8:
            _SPARSE.pop(next(iter(_SPARSE)))
    return _knot_interp(np.ascontiguousarray(uvk, np.float64), entry[1], entry[2], entry[3])


_SPARSE: dict = {}


@njit(cache=True)
def contour_scan(pts, axis):
    """One traced contour's figures for :func:`pwb.pointing.border.analyze_border`.

    Parameters
    ----------
    pts : (N, 2) int32
        The contour's points ``(u, v)``.
    axis : int
        The coordinate that is 0 on the border (1: the top row, 0: the left column).

    Returns
    -------
    area, on_border, lo, hi : float, int, int, int
        ``cv2.contourArea`` of the contour (the same sum: exact for pixel coordinates);
        how many points lie on the border, and their extent along it.
    """
    n = len(pts)
    a = 0.0
    px, py = float(pts[n - 1, 0]), float(pts[n - 1, 1])
    cnt = 0
    lo, hi = 0, 0
    for i in range(n):
        x, y = float(pts[i, 0]), float(pts[i, 1])
        a += px * y - py * x
        px, py = x, y
        if pts[i, axis] == 0:
            c = pts[i, 1 - axis]
            if cnt == 0 or c < lo:
                lo = c
            if cnt == 0 or c > hi:
                hi = c
            cnt += 1
    return abs(a * 0.5), cnt, lo, hi


@njit(cache=True)
def farthest(pts, ox, oy):
    """Index of the first of (N, 2) ``pts`` farthest from ``(ox, oy)``."""
    best, k = -1.0, 0
    for i in range(len(pts)):
        du, dv = pts[i, 0] - ox, pts[i, 1] - oy
        d = du * du + dv * dv
        if d > best:
            best, k = d, i
    return k


@njit(cache=True)
def _mask_box64(words):
    """:func:`mask_box` of a mask seen as (H, W / 8) little-endian uint64 words (pixel
    ``8 q + b`` of a row is byte ``b`` of its word ``q``)."""
    h, nw = words.shape
    x0, x1, y0, y1 = nw * 8, -1, h, -1
    byte = np.uint64(255)
    for y in range(h):
        r = words[y]
        acc = np.uint64(0)
        for q in range(nw):
            acc |= r[q]
        if acc == 0:
            continue
        if y0 > y:
            y0 = y
        y1 = y
        for q in range(nw):
            v = r[q]
            if v:
                b = 0
                while (v >> np.uint64(8 * b)) & byte == 0:
                    b += 1
                x0 = min(x0, 8 * q + b)
                break
        for q in range(nw - 1, -1, -1):
            v = r[q]
            if v:
                b = 7
                while (v >> np.uint64(8 * b)) & byte == 0:
                    b -= 1
                x1 = max(x1, 8 * q + b)
                break
    if x1 < 0:
        return 0, 0, 0, 0
    return x0, y0, x1 - x0 + 1, y1 - y0 + 1


_LITTLE = sys.byteorder == "little"


def mask_box(mask: np.ndarray) -> tuple[int, int, int, int]:
    """``cv2.boundingRect(mask)`` of a (H, W) uint8 mask: ``(x, y, w, h)`` of its nonzero
    pixels (all 0 when there are none), eight pixels at a time where the rows allow it
    (C-contiguous, ``W`` a multiple of 8, a little-endian machine), else OpenCV's."""
    if (_LITTLE and mask.dtype == np.uint8 and mask.ndim == 2 and mask.shape[1] % 8 == 0
            and mask.flags.c_contiguous):
        return _mask_box64(mask.view(np.uint64))
    import cv2

    return cv2.boundingRect(mask)
