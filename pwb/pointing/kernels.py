"""Compiled twins of the per-frame profile searches: the same maths, without numpy's
per-call overhead on small arrays.

Long module: the profile searches and the sampling they share (the bilinear samples, a
row's run found from its middle, the rows known empty unsampled) stay together; the other
twin modules import these helpers from here.

Stage: pointing, speed (issue 15). A frame pair runs a dozen searches along and across
short image lines (a few hundred bilinear samples each); as numpy expressions each costs
tens of microseconds of call overhead, compiled (numba, ``cache=True``: compiled once per
machine, then loaded from ``__pycache__``) a few. Each kernel here is the twin of a
reference function elsewhere, which stays the readable definition and the one its tests
exercise; ``tests/pwb/pointing/test_kernels.py`` checks that both give the same results
on rendered frames (to float rounding):

- :func:`edge_points` of :func:`pwb.pointing.arm_axis.edge_points`;
- :func:`limb_edges` of :func:`pwb.pointing.limb.limb_edges`.

The hand model's searches (the far end, the width, a fist's corner) are in
:mod:`pwb.pointing.hand_kernels`, the light lines in :mod:`pwb.pointing.light_kernels`,
the views' thresholding (the mask's box, mask and change inside it, the border's runs) in
:mod:`pwb.pointing.region_kernels`, the side view's look along one arm's light lines in
:mod:`pwb.pointing.look_kernels`.

Samples are bilinear with replicated borders, as ``cv2.remap`` (which computes them
exactly in float32 for float maps): the coordinates are rounded to float32 as the
reference's maps are, and each value to float32 as its output is.
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np
from numba import njit


@njit(cache=True)
def _cell(x, y):
    """``(x0, y0, fx, fy)``: the pixel cell of ``(x, y)`` rounded to float32 (as
    ``cv2.remap``'s float32 maps are) and the fractions within it."""
    xf = np.float64(np.float32(x))
    yf = np.float64(np.float32(y))
    x0 = math.floor(xf)
    y0 = math.floor(yf)
    return x0, y0, xf - x0, yf - y0


@njit(cache=True)
def _bl(img, x, y):
    """Bilinear sample of float32 ``img`` at ``(x, y)``, replicated border (as
    ``cv2.remap(..., INTER_LINEAR, BORDER_REPLICATE)`` with float32 maps)."""
    h, w = img.shape
    x0, y0, fx, fy = _cell(x, y)
    xa = min(max(x0, 0), w - 1)
    xb = min(max(x0 + 1, 0), w - 1)
    ya = min(max(y0, 0), h - 1)
    yb = min(max(y0 + 1, 0), h - 1)
    v = ((1.0 - fy) * ((1.0 - fx) * img[ya, xa] + fx * img[ya, xb])
         + fy * ((1.0 - fx) * img[yb, xa] + fx * img[yb, xb]))
    return np.float64(np.float32(v))


@njit(cache=True)
def _bl0(img, x, y):
    """As :func:`_bl` with a constant 0 border (``BORDER_CONSTANT``)."""
    h, w = img.shape
    x0, y0, fx, fy = _cell(x, y)
    a = img[y0, x0] if 0 <= x0 < w and 0 <= y0 < h else 0.0
    b = img[y0, x0 + 1] if 0 <= x0 + 1 < w and 0 <= y0 < h else 0.0
    c = img[y0 + 1, x0] if 0 <= x0 < w and 0 <= y0 + 1 < h else 0.0
    e = img[y0 + 1, x0 + 1] if 0 <= x0 + 1 < w and 0 <= y0 + 1 < h else 0.0
    v = (1.0 - fy) * ((1.0 - fx) * a + fx * b) + fy * ((1.0 - fx) * c + fx * e)
    return np.float64(np.float32(v))


@njit(cache=True)
def _median(x, n):
    """``np.median(x[:n])`` (an insertion sort of a copy: a few dozen values, and
    ``np.median`` compiles slowly)."""
    s = x[:n].copy()
    for i in range(1, n):
        v = s[i]
        j = i - 1
        while j >= 0 and s[j] > v:
            s[j + 1] = s[j]
            j -= 1
        s[j + 1] = v
    return s[n // 2] if n % 2 else 0.5 * (s[n // 2 - 1] + s[n // 2])


@njit(cache=True)
def _line(mx, my, n):
    """Centroid and unit direction of the total-least-squares line through the first
    ``n`` points ``(mx, my)``."""
    cx = 0.0
    cy = 0.0
    for i in range(n):
        cx += mx[i]
        cy += my[i]
    cx /= n
    cy /= n
    sxx = syy = sxy = 0.0
    for i in range(n):
        qx, qy = mx[i] - cx, my[i] - cy
        sxx += qx * qx
        syy += qy * qy
        sxy += qx * qy
    th = 0.5 * math.atan2(2 * sxy, sxx - syy)
    return cx, cy, math.cos(th), math.sin(th)


@njit(cache=True, inline="always")
def _onto_line(mx, my, k, p0x, p0y, dx, dy):
    """The line fitted to the first ``k`` midpoints, turned along ``d``: ``(p0 moved onto
    it, its unit direction)``, the next pass's start and direction."""
    cx, cy, ux, uy = _line(mx, my, k)
    if ux * dx + uy * dy < 0:
        ux, uy = -ux, -uy
    proj = (p0x - cx) * ux + (p0y - cy) * uy
    return cx + proj * ux, cy + proj * uy, ux, uy


@njit(cache=True)
def _edge_points(img, p0x, p0y, dx, dy, ts, ss, level, iterations):
    h, w = img.shape
    nt, ns = len(ts), len(ss)
    mid = ns // 2
    el = np.empty((nt, 2))
    er = np.empty((nt, 2))
    k = 0
    for _ in range(iterations):
        px, py = -dy, dx
        k = 0
        for i in range(nt):
            bx, by = p0x + ts[i] * dx, p0y + ts[i] * dy
            xa, xb = bx + ss[0] * px, bx + ss[ns - 1] * px
            ya, yb = by + ss[0] * py, by + ss[ns - 1] * py
            if not (min(xa, xb) >= 0 and max(xa, xb) <= w - 1
                    and min(ya, yb) >= 0 and max(ya, yb) <= h - 1):
                continue
            pm = _bl(img, bx + ss[mid] * px, by + ss[mid] * py)
            if pm <= level:
                continue
            # first sample at or below level going out from the middle, each side
            jl = -1
            b = pm
            for j in range(mid - 1, -1, -1):
                a = _bl(img, bx + ss[j] * px, by + ss[j] * py)
                if a <= level:
                    jl = j
                    break
                b = a
            if jl < 0:
                continue
            sl = ss[jl] + 0.5 * (level - a) / max(b - a, 1e-9)
            jr = -1
            a2 = pm
            for j in range(mid + 1, ns):
                b2 = _bl(img, bx + ss[j] * px, by + ss[j] * py)
                if b2 <= level:
                    jr = j
                    break
                a2 = b2
            if jr < 0:
                continue
            sr = ss[jr - 1] + 0.5 * (a2 - level) / max(a2 - b2, 1e-9)
            el[k, 0], el[k, 1] = bx + sl * px, by + sl * py
            er[k, 0], er[k, 1] = bx + sr * px, by + sr * py
            k += 1
        if k < 4:
            return el[:0], er[:0], 0.0, 0.0, False
        mx = 0.5 * (el[:k, 0] + er[:k, 0])
        my = 0.5 * (el[:k, 1] + er[:k, 1])
        p0x, p0y, dx, dy = _onto_line(mx, my, k, p0x, p0y, dx, dy)
    return el[:k].copy(), er[:k].copy(), dx, dy, True


@lru_cache(maxsize=32)
def _arange(lo: float, hi: float, step: float, negate: bool = False) -> np.ndarray:
    """``np.arange(lo, hi + 1e-9, step)`` (negated), made once (read-only)."""
    a = np.arange(lo, hi + 1e-9, step)
    if negate:
        a = -a
    a.flags.writeable = False
    return a


def _f32(change: np.ndarray) -> np.ndarray:
    return change if change.dtype == np.float32 else change.astype(np.float32)


def edge_points(change: np.ndarray, start_img: np.ndarray, dir_img: np.ndarray, level: float,
                *, t_range: tuple[float, float], step_px: float = 1.5,
                half_width_px: float = 24.0, iterations: int = 2
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """:func:`pwb.pointing.arm_axis.edge_points`, compiled (same parameters and result)."""
    dx, dy = float(dir_img[0]), float(dir_img[1])
    n = math.sqrt(dx * dx + dy * dy)
    if n < 1e-9:
        return None
    ts = _arange(float(t_range[0]), float(t_range[1]), float(step_px))
    ss = _arange(-float(half_width_px), float(half_width_px), 0.5)
    el, er, ux, uy, ok = _edge_points(_f32(change), float(start_img[0]), float(start_img[1]),
                                      dx / n, dy / n, ts, ss, float(level), int(iterations))
    return (el, er, np.array([ux, uy])) if ok else None


@njit(cache=True, inline="always")
def _bl_in(img, x, y):
    """:func:`_bl` of a point whose cell (rounded to float32) lies inside the image: the
    same value, without the border's clamping."""
    xf = np.float64(np.float32(x))
    yf = np.float64(np.float32(y))
    x0 = math.floor(xf)
    y0 = math.floor(yf)
    fx, fy = xf - x0, yf - y0
    v = ((1.0 - fy) * ((1.0 - fx) * img[y0, x0] + fx * img[y0, x0 + 1])
         + fy * ((1.0 - fx) * img[y0 + 1, x0] + fx * img[y0 + 1, x0 + 1]))
    return np.float64(np.float32(v))


@njit(cache=True, inline="always")
def _cell_inside(x, y, w, h):
    """Whether ``(x, y)`` and its float32 rounding lie in ``[0, w - 1) x [0, h - 1)``
    (its bilinear cell inside the image)."""
    xf = np.float64(np.float32(x))
    yf = np.float64(np.float32(y))
    return (x >= 0 and xf >= 0 and xf < w - 1 and x <= w - 1
            and y >= 0 and yf >= 0 and yf < h - 1 and y <= h - 1)


@njit(cache=True, inline="always")
def _sample_row(img, bx, by, px, py, ss, level, prof, inside, above):
    """One profile across a limb: at ``b + ss[j] p`` the bilinear sample (``prof``),
    whether it lies in the image (``inside``) and is above ``level`` there (``above``).

    ``ss`` is increasing (as :func:`_arange` makes it). Where both ends' cells lie inside
    the image every sample's does (the points, and their float32 roundings, are monotone
    along the row): sampled without clamping (the same values)."""
    h, w = img.shape
    n = len(ss)
    if n > 0 and _cell_inside(bx + ss[0] * px, by + ss[0] * py, w, h) and _cell_inside(
            bx + ss[n - 1] * px, by + ss[n - 1] * py, w, h):
        for j in range(n):
            v = _bl_in(img, bx + ss[j] * px, by + ss[j] * py)
            inside[j] = True
            prof[j] = v
            above[j] = v > level
        return
    for j in range(len(ss)):
        x, y = bx + ss[j] * px, by + ss[j] * py
        inside[j] = x >= 0 and x <= w - 1 and y >= 0 and y <= h - 1
        prof[j] = _bl(img, x, y)
        above[j] = prof[j] > level and inside[j]


@njit(cache=True, inline="always")
def _run_around(mask, mid):
    """``(jc, jl, jr)``: ``jc`` the True sample nearest ``mid`` (first on a tie; -1 if
    none), ``jl`` / ``jr`` the False samples just before and after its run (-1 / n where
    the run reaches the row's end)."""
    ns = len(mask)
    jc = -1
    best = ns
    for j in range(ns):
        if mask[j] and abs(j - mid) < best:
            best, jc = abs(j - mid), j
    jl = -1
    jr = ns
    if jc < 0:
        return jc, jl, jr
    for j in range(jc - 1, -1, -1):
        if not mask[j]:
            jl = j
            break
    for j in range(jc + 1, ns):
        if not mask[j]:
            jr = j
            break
    return jc, jl, jr


@njit(cache=True, inline="always")
def _run_sampled(img, bx, by, px, py, ss, level, prof, inside, above):
    """:func:`_sample_row` then :func:`_run_around` of its ``above`` (middle
    ``len(ss) // 2``): the same ``(jc, jl, jr)`` and samples at ``jl, jl + 1, jr - 1, jr``
    in ``prof`` and ``inside``. Where both ends' cells lie inside the image (every
    sample's then does, :func:`_sample_row`) only the samples read are taken: outward from
    the middle to the nearest one above ``level``, then out to its run's ends (not to the
    right end where the run reaches the row's start: ``jr`` is then ``ns``, a row
    :func:`_limb_edges` drops either way); elsewhere the same, clamped
    (:func:`_run_sampled_edge`)."""
    h, w = img.shape
    ns = len(ss)
    if ns == 0:
        return -1, -1, ns
    if not (_cell_inside(bx + ss[0] * px, by + ss[0] * py, w, h)
            and _cell_inside(bx + ss[ns - 1] * px, by + ss[ns - 1] * py, w, h)):
        return _run_sampled_edge(img, bx, by, px, py, ss, level, prof, inside)
    mid = ns // 2
    jc = -1
    for d in range(mid + 1):  # mid - d and mid + d cover the row (ns - 1 <= 2 mid)
        j = mid - d
        v = _bl_in(img, bx + ss[j] * px, by + ss[j] * py)
        prof[j] = v
        if v > level:
            jc = j
            break
        j = mid + d
        if d > 0 and j < ns:
            v = _bl_in(img, bx + ss[j] * px, by + ss[j] * py)
            prof[j] = v
            if v > level:
                jc = j
                break
    jl = -1
    jr = ns
    if jc < 0:
        return jc, jl, jr
    for j in range(jc - 1, -1, -1):
        v = _bl_in(img, bx + ss[j] * px, by + ss[j] * py)
        prof[j] = v
        if not v > level:
            jl = j
            break
    if jl < 0:  # the run reaches the row's start: a row the caller drops (its right
        return jc, jl, jr  # end unread: a wide trunk's rows cost half)
    for j in range(jc + 1, ns):
        v = _bl_in(img, bx + ss[j] * px, by + ss[j] * py)
        prof[j] = v
        if not v > level:
            jr = j
            break
    if jl >= 0:
        inside[jl] = True
    if jr < ns:
        inside[jr] = True
    return jc, jl, jr


@njit(cache=True, inline="always")
def _sample_at(img, x, y, level):
    """One sample of :func:`_sample_row`'s second loop (a row reaching off the image):
    ``(above, inside, value)``, the value bilinear with the border replicated."""
    h, w = img.shape
    ins = x >= 0 and x <= w - 1 and y >= 0 and y <= h - 1
    v = _bl(img, x, y)
    return v > level and ins, ins, v


@njit(cache=True, inline="always")
def _run_sampled_edge(img, bx, by, px, py, ss, level, prof, inside):
    """:func:`_run_sampled` of a row whose end cells are not both inside the image: the
    samples :func:`_sample_row` takes there (clamped, ``inside`` per sample), only those
    read (as :func:`_run_sampled`'s: outward from the middle, then out to the run's
    ends); the same ``(jc, jl, jr)`` as :func:`_run_around` of the whole row's ``above``
    and the same ``prof`` and ``inside`` at ``jl, jl + 1, jr - 1, jr`` (``jr = ns``
    unread where ``jl`` is -1, a row :func:`_limb_edges` drops)."""
    ns = len(ss)
    mid = ns // 2
    jc = -1
    for d in range(mid + 1):  # mid - d and mid + d cover the row (ns - 1 <= 2 mid)
        j = mid - d
        ab, ins, v = _sample_at(img, bx + ss[j] * px, by + ss[j] * py, level)
        prof[j], inside[j] = v, ins
        if ab:
            jc = j
            break
        j = mid + d
        if d > 0 and j < ns:
            ab, ins, v = _sample_at(img, bx + ss[j] * px, by + ss[j] * py, level)
            prof[j], inside[j] = v, ins
            if ab:
                jc = j
                break
    jl = -1
    jr = ns
    if jc < 0:
        return jc, jl, jr
    for j in range(jc - 1, -1, -1):
        ab, ins, v = _sample_at(img, bx + ss[j] * px, by + ss[j] * py, level)
        prof[j], inside[j] = v, ins
        if not ab:
            jl = j
            break
    if jl < 0:
        return jc, jl, jr
    for j in range(jc + 1, ns):
        ab, ins, v = _sample_at(img, bx + ss[j] * px, by + ss[j] * py, level)
        prof[j], inside[j] = v, ins
        if not ab:
            jr = j
            break
    return jc, jl, jr


@njit(cache=True, inline="always")
def _row_off_box(img, bx, by, px, py, ss, r0, r1, c0, c1):
    """Whether the row ``b + ss[j] p`` is known to hold no run (``jc = -1``:
    :func:`_run_sampled`, :func:`_run_around`) unsampled: every sample lies off the image
    (none is ``inside``, :func:`_sample_row`), or every sample reads (bilinear, its cell's
    pixels clamped to the image as :func:`_bl` does) only pixels outside rows
    ``[r0, r1)`` x columns ``[c0, c1)``, a pixel to spare each side (the float32
    rounding): where the image is 0 outside that box, every sample is then 0. The samples
    run monotonically from the row's first to its last, so its ends bound them all."""
    h, w = img.shape
    ns = len(ss)
    ax, ay = bx + ss[0] * px, by + ss[0] * py
    ex, ey = bx + ss[ns - 1] * px, by + ss[ns - 1] * py
    if not (abs(ax) < 1e6 and abs(ay) < 1e6 and abs(ex) < 1e6 and abs(ey) < 1e6):
        return False  # (not finite, or far: sampled as before)
    if (max(ax, ex) < 0 or min(ax, ex) > w - 1 or max(ay, ey) < 0
            or min(ay, ey) > h - 1):
        return True  # every sample off the image (none inside: _sample_row's above False)
    # the pixel columns and rows the samples' cells read (the samples run monotonically
    # from a to e), clamped as the border replicates
    lo_x = min(max(math.floor(min(ax, ex)) - 1.0, 0.0), w - 1.0)
    hi_x = min(max(math.floor(max(ax, ex)) + 2.0, 0.0), w - 1.0)
    lo_y = min(max(math.floor(min(ay, ey)) - 1.0, 0.0), h - 1.0)
    hi_y = min(max(math.floor(max(ay, ey)) + 2.0, 0.0), h - 1.0)
    return hi_x < c0 or lo_x >= c1 or hi_y < r0 or lo_y >= r1


@njit(cache=True)
def _limb_edges(img, p0x, p0y, dx, dy, ts, ss, level, straight_px, min_profiles,
                iterations, r0, r1, c0, c1):
    nt, ns = len(ts), len(ss)
    el = np.empty((nt, 2))
    er = np.empty((nt, 2))
    prof = np.empty(ns)
    above = np.empty(ns, np.bool_)
    inside = np.empty(ns, np.bool_)
    k = 0
    for _ in range(iterations):
        px, py = -dy, dx
        k = 0
        for i in range(nt):
            bx, by = p0x + ts[i] * dx, p0y + ts[i] * dy
            if ns > 0 and level >= 0.0 and _row_off_box(img, bx, by, px, py, ss, r0, r1,
                                                        c0, c1):
                continue  # all 0 there: no run (a trunk's search past its outline)
            # the run holding the line, else the one nearest it (first on a tie), only
            # its samples taken (as _sample_row then _run_around)
            jc, jl, jr = _run_sampled(img, bx, by, px, py, ss, level, prof, inside, above)
            if jc < 0:
                continue
            if jl < 0 or jr >= ns or not (inside[jl] and inside[jr]):
                continue
            a, b = prof[jl], prof[jl + 1]
            sl = ss[jl] + 0.5 * (level - a) / max(b - a, 1e-9)
            a, b = prof[jr - 1], prof[jr]
            sr = ss[jr - 1] + 0.5 * (a - level) / max(a - b, 1e-9)
            el[k, 0], el[k, 1] = bx + sl * px, by + sl * py
            er[k, 0], er[k, 1] = bx + sr * px, by + sr * py
            k += 1
        if k < min_profiles:
            return el[:0], er[:0], 0.0, 0.0, False
        mx = 0.5 * (el[:k, 0] + er[:k, 0])
        my = 0.5 * (el[:k, 1] + er[:k, 1])
        # keep the straight stretch: cut at the first midpoint off the line of those before
        m = k
        for _ in range(2):
            cx, cy, ux, uy = _line(mx, my, max(min_profiles, m // 2))
            cut = k
            for j in range(k):
                if abs((mx[j] - cx) * uy - (my[j] - cy) * ux) > straight_px:
                    cut = j
                    break
            m = cut
            if m < min_profiles:
                return el[:0], er[:0], 0.0, 0.0, False
        k = m
        p0x, p0y, dx, dy = _onto_line(mx, my, k, p0x, p0y, dx, dy)
    return el[:k].copy(), er[:k].copy(), dx, dy, True


def limb_edges(change: np.ndarray, start_img: np.ndarray, dir_img: np.ndarray, level: float,
               *, t_range: tuple[float, float], step_px: float = 1.0,
               half_width_px: float = 20.0, straight_px: float = 1.0, min_profiles: int = 5,
               iterations: int = 2, box: tuple[slice, slice] | None = None
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """:func:`pwb.pointing.limb.limb_edges`, compiled (same parameters and result).

    ``box``: (rows, cols) slices outside which ``change`` is 0 (a view's ``change_box``,
    :class:`pwb.pointing.border.BorderAnalysis`), or None: the profiles that lie wholly
    outside it are known to find nothing and are not sampled (the same result, sooner: a
    trunk's search runs mostly past its outline)."""
    dx, dy = float(dir_img[0]), float(dir_img[1])
    n = math.hypot(dx, dy)
    if n < 1e-9:
        return None
    ts = _arange(float(t_range[0]), float(t_range[1]), float(step_px))
    ss = _arange(-float(half_width_px), float(half_width_px), 0.5)
    img = _f32(change)
    h, w = img.shape
    r0, r1, c0, c1 = 0, h, 0, w  # no box: no profile skipped (nothing lies outside)
    if box is not None:
        rows, cols = box
        r0, r1 = rows.start or 0, h if rows.stop is None else rows.stop
        c0, c1 = cols.start or 0, w if cols.stop is None else cols.stop
    el, er, ux, uy, ok = _limb_edges(img, float(start_img[0]), float(start_img[1]),
                                     dx / n, dy / n, ts, ss, float(level), float(straight_px),
                                     int(min_profiles), int(iterations), int(r0), int(r1),
                                     int(c0), int(c1))
    return (el, er, np.array([ux, uy])) if ok else None


@njit(cache=True)
def _side_change_into(out, image, background, r0, r1, c0, c1, scale):
    z, one = np.float32(0.0), np.float32(1.0)
    for y in range(r0, r1):
        for x in range(c0, c1):
            v = (image[y, x] - background[y, x]) * scale
            out[y, x] = min(max(v, z), one)


def side_change_into(out: np.ndarray, image: np.ndarray, background: np.ndarray,
                     box: tuple[slice, slice], full_level: float) -> None:
    """``out[box] = side_change(image[box], background[box])`` in place, float32 as
    OpenCV computes it (:func:`pwb.pointing.side_view.side_change`: subtract, scale by
    the float32 ``1 / full_level``, clip to [0, 1])."""
    rows, cols = box
    _side_change_into(out, image, background, rows.start, rows.stop, cols.start, cols.stop,
                      np.float32(1.0 / full_level))


@njit(cache=True)
def _shadow_change_into(out, image, inv, r0, r1, c0, c1):
    one, zero = np.float32(1.0), np.float32(0.0)
    for y in range(r0, r1):
        o, im, iv = out[y], image[y], inv[y]
        for x in range(c0, c1):
            o[x] = (one if iv[x] > zero else zero) - im[x] * iv[x]


def shadow_change_into(out: np.ndarray, image: np.ndarray, inv_background: np.ndarray,
                       box: tuple[slice, slice]) -> None:
    """``out[box] = usable[box] - image[box] * inv_background[box]`` in place (float32,
    as numpy computes it; :func:`pwb.pointing.shadow_view.analyze_shadow`), ``usable``
    (1 where ``inv_background > 0``, else 0: :func:`pwb.pointing.shadow_view._usable`)
    read off ``inv_background`` itself: one table fewer through the cache per frame."""
    rows, cols = box
    _shadow_change_into(out, image, inv_background, rows.start, rows.stop, cols.start,
                        cols.stop)
