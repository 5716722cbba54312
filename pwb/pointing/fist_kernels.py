"""Compiled twin of a fist's shadow-front slant (:func:`pwb.pointing.fist.front_slope`).

Stage: pointing, speed (issue 15); as :mod:`pwb.pointing.hand_kernels` (the same bilinear
samples, the same results to float rounding, checked by
``tests/pwb/pointing/test_point_fist.py``). The reference builds (rows, samples) grids
with numpy and OpenCV (``cv2.remap``, ``cv2.morphologyEx``: 0.3-0.4 ms, most of it numpy's
per-call overhead); the twin walks the same samples one profile and one line at a time.
The sample grids (:func:`grids`) are shared by both.
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np
from numba import njit

from pwb.pointing.hand_kernels import _close_row, _last_exit
from pwb.pointing.kernels import _f32, _line, _median, _sample_row

#: Profiles across the fist, this far (m) behind its front's centre (its body, not the
#: forearm), half a pixel apart; samples along them out to this (m) either side; the
#: front's exits sought from this far behind the centre to this far ahead (m).
BACK_M = (0.02, 0.06)
HALF_WIDTH_M = 0.07
EXIT_M = (-0.03, 0.05)
#: The lines of the front's exits: these fractions of the fist's width across the
#: centreline (its middle 60 %: the corners' rounding left out).
FRONT_FRACS = np.linspace(-0.3, 0.3, 13)
FRONT_FRACS.flags.writeable = False
#: The profiles' runs are closed over gaps of up to this (px: noise, not fingers).
GAP_PX = 1.0


@lru_cache(maxsize=64)
def grids(m_per_px: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(ts, ss, ks)`` (px, read-only): the profiles' offsets behind the centre (negative),
    the samples across each profile, the samples along each line of exits."""
    ts = -np.arange(BACK_M[0] / m_per_px, BACK_M[1] / m_per_px, 0.5)
    ss = np.arange(-HALF_WIDTH_M / m_per_px, HALF_WIDTH_M / m_per_px + 1e-9, 0.5)
    ks = np.arange(EXIT_M[0] / m_per_px, EXIT_M[1] / m_per_px, 0.25)
    for a in (ts, ss, ks):
        a.flags.writeable = False
    return ts, ss, ks


@njit(cache=True)
def _front_slope(img, cx, cy, dx, dy, ts, ss, ks, fracs, level, r_close):
    """``(found, slope, dx, dy)`` of :func:`front_slope` (its loops, profile by profile)."""
    ns = len(ss)
    mid = ns // 2
    nt = len(ts)
    prof = np.empty(ns)
    inside = np.empty(ns, np.bool_)
    above = np.empty(ns, np.bool_)
    bridged = np.empty(ns, np.bool_)
    widths = np.empty(nt)
    mx = np.empty(nt)
    my = np.empty(nt)
    width = 0.0
    for _ in range(2):  # the centreline refitted to the profiles' midpoints, twice
        px, py = -dy, dx
        n = 0
        for i in range(nt):
            bx, by = cx + ts[i] * dx, cy + ts[i] * dy
            _sample_row(img, bx, by, px, py, ss, level, prof, inside, above)
            _close_row(above, r_close, bridged)
            if not bridged[mid]:
                continue
            jl = -1
            for j in range(mid - 1, -1, -1):
                if not bridged[j]:
                    jl = j
                    break
            jr = ns
            for j in range(mid + 1, ns):
                if not bridged[j]:
                    jr = j
                    break
            if jl < 0 or jr >= ns:
                continue
            lo, hi = ss[jl + 1], ss[jr - 1]
            widths[n] = hi - lo
            mx[n] = (cx + ts[i] * dx) + (0.5 * (lo + hi)) * px
            my[n] = (cy + ts[i] * dy) + (0.5 * (lo + hi)) * py
            n += 1
        if n < 3:
            return False, 0.0, dx, dy
        width = _median(widths, n)
        m0x, m0y, ux, uy = _line(mx, my, n)
        if ux * dx + uy * dy < 0:
            ux, uy = -ux, -uy
        dx, dy = ux, uy
        t = (cx - m0x) * ux + (cy - m0y) * uy
        cx, cy = m0x + t * ux, m0y + t * uy
    vals = np.empty(len(ks))
    xs = np.empty(len(fracs))
    ys = np.empty(len(fracs))
    m = 0
    for i in range(len(fracs)):
        off = fracs[i] * width
        k, ok = _last_exit(img, cx, cy, dx, dy, ks, off, -dy, dx, level, vals)
        if ok:
            xs[m] = off
            ys[m] = k
            m += 1
    if m < 5:
        return False, 0.0, dx, dy
    xm = 0.0
    ym = 0.0
    for i in range(m):
        xm += xs[i]
        ym += ys[i]
    xm /= m
    ym /= m
    sxy = 0.0
    sxx = 0.0
    for i in range(m):
        sxy += (xs[i] - xm) * (ys[i] - ym)
        sxx += (xs[i] - xm) * (xs[i] - xm)
    return True, 0.25 * sxy / max(sxx, 1e-12), dx, dy


def front_slope(change: np.ndarray, centre_img: np.ndarray, dir_img: np.ndarray,
                level: float, m_per_px: float) -> tuple[float, np.ndarray] | None:
    """:func:`pwb.pointing.fist.front_slope`, compiled (same parameters and result)."""
    dx, dy = float(dir_img[0]), float(dir_img[1])
    n = math.hypot(dx, dy)
    if n < 1e-9 or m_per_px <= 0:
        return None
    ts, ss, ks = grids(float(m_per_px))
    r_close = max(1, int(round(GAP_PX / 0.5)))
    found, slope, ux, uy = _front_slope(
        _f32(change), float(centre_img[0]), float(centre_img[1]), dx / n, dy / n, ts, ss, ks,
        FRONT_FRACS, float(level), r_close)
    if not found:
        return None
    return slope, np.array([ux, uy])
