"""Containing simplification: each span's line moved out until it holds the border.

Stage: reconstruction, the last step of a shadow polygon (:mod:`pwb.reconstruction.simplify`
calls it in place of the area-keeping offset where ``Reconstruction.simplify_contain`` is
on). Douglas-Peucker keeps a subset of the border's samples and the refit
(:func:`pwb.reconstruction.simplify._fitted_rings`) runs each span's line through the
middle of its samples, so on every convex stretch the span's line cuts inside the border
(by up to a third of the sagitta, ~0.1 px at the 0.3 px tolerance), and the hull, the
intersection of the cones, loses the object's rim there: measured on the twin's organic
set (320x240, 64 samples a pixel, almost no noise) the 0.3 px simplification alone took
the hull's missed volume from ~0.3 % to ~0.6-0.7 %. The hull of the true shadows contains
the object; a polygon that contains the traced border keeps that (within the trace's own
error), and its cost goes to excess volume, which a visual hull has anyway.

Each span (the samples between two kept vertices) gets its line (the total-least-squares
line of its samples) moved out along its normal by the largest outward excursion over the
span of the parabola ``y = a + b x + c x^2`` fitted to its samples in the line's frame
(the border without its pixel noise: a convex arc bulges past the line by a third of its
sagitta, a concave one not at all), plus ``k_noise`` times that fit's own uncertainty (the
residual's RMS over the square root of the span's length in ``corr_m``, the noise's
correlation length along the border). The vertices are where consecutive moved lines
meet; a vertex that would move farther than ``max_move_m`` (nearly parallel lines, a sharp
tip) moves instead out along the mean of its two spans' normals by the larger of their
shifts.

Measured (issue 16; the twin's organic set, three poses each at 320x240 and 640x480, one
set of stored frames replayed, calibrated camera and lights, Metro means from 40,000
samples a direction against the floor's, missed volume by exact booleans; worst object
first, then the hand). Where the missed volume comes from, on the hand at 320x240: 0.71 %
at 64 samples a pixel (near noise-free), 0.29 % of it unsimplified (0.05 px tolerance), the
rest of the 1.54 % at the twin's 4 samples the border's noise (0.10 px after the ring
smoothing, 0.12 px before; stronger smoothing, 1.5-3 px, also with a larger
``ring_keep_radius_px``, only raised both figures: the hand 1.25-1.29 and 1.68-1.91 %).
Pipeline / floor is sensitive to a bias of the border outward (~0.045 on the hand per
0.01 px), not to its zero-mean noise (4 against 64 samples: 1.22 against 1.17).

At 320x240, (pipeline / floor, missed volume) of the worst object and of the hand:

- today (refit, area kept, 0.3 px): (1.22, 1.59 %); hand (1.22, 1.54 %)
- uniform margin (``containment_margin_px``) 0.03 / 0.06 / 0.1 px: hand (1.31, 1.06 %) /
  (1.43, 0.70 %) / (1.60, 0.38 %)
- tolerance 0.2 px, area kept: (1.21, 1.54 %); hand (1.21, 1.49 %)
- contained, 0.3 px: (1.38, 0.94 %); hand (1.38, 0.85 %); with ``k_noise`` 1: hand
  (1.45, 0.65 %)
- contained, 0.2 px (``contain_tol_px``): (1.30, 1.06 %); hand (1.30, 1.02 %)
- contained, 0.15 px: (1.28, 1.19 %); hand (1.28, 1.11 %); ``k_noise`` 1: (1.31, 1.01 %),
  hand (1.31, 0.95 %); ``k_noise`` 2: hand (1.36, 0.81 %)
- contained, 0.1 px: (1.25, 1.28 %); hand (1.25, 1.22 %); area kept at 0.1 px: hand
  (1.21, 1.45 %)

At 640x480 (worst): today 1.11, 0.47 %; contained at 0.3 / 0.2 / 0.15 / 0.1 px 1.21, 0.26 %
/ 1.17, 0.30 % / 1.15, 0.31 % / 1.12, 0.36 %; at 0.15 px with ``k_noise`` 1 1.17, 0.27 %.
The finer the tolerance, the further containment lies below the uniform margins' curve
(at 0.3 px on it; at 0.1 px 0.15-0.2 point of missed volume below it at the same ratio);
none of the settings meets issue 16's targets (missed 0.1 %, ratio 1.15 / 1.08) on
4-sample frames. The cone and pyramid (blurred trace: not contained) are unchanged. Also
tried, all on or above the margins' curve: the border's curvature flow undone (``p -
beta p_ss``, beta 0.1-0.2 px^2: it corrects the trace's pull of convex parts inward, -0.08
px at tips on 64-sample frames), the hand 1.17, 1.88 % (a -0.02 px margin: 1.17, 1.95 %),
outward only 1.23, 1.45 % (on the curve), with 1.5-2 px smoothing worse. Cost (thread CPU,
seven frames to a mesh, loaded machine, interleaved medians; today / contained at 0.3, 0.2,
0.1 px): the hand 23.0 / 21.5, 23.9, 30.5 ms; the figure 21.3 / 19.4, 21.9, 27.7; the
torus knot 48.5 / 45.2, 48.0, 62.9.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True)
def _span_line(p, lo, hi, n_tot, out_sign, k_noise, corr_m):
    """One span's moved line as seven floats: a point on it (x, y), its unit direction
    (ux, uy, along the ring), its outward normal (nx, ny) and the shift (m). ``p`` (N, 2)
    ring samples about a local origin, the span ``lo .. hi`` inclusive (indices modulo
    ``n_tot``); ``out_sign`` as :func:`contain_ring` takes it."""
    n = hi - lo + 1
    mx = 0.0
    my = 0.0
    for j in range(lo, hi + 1):
        q = p[j % n_tot]
        mx += q[0]
        my += q[1]
    mx /= n
    my /= n
    sxx = 0.0
    sxy = 0.0
    syy = 0.0
    for j in range(lo, hi + 1):
        q = p[j % n_tot]
        dx, dy = q[0] - mx, q[1] - my
        sxx += dx * dx
        sxy += dx * dy
        syy += dy * dy
    th = 0.5 * math.atan2(2.0 * sxy, sxx - syy)
    ux, uy = math.cos(th), math.sin(th)
    a0, a1 = p[lo % n_tot], p[hi % n_tot]
    if (a1[0] - a0[0]) * ux + (a1[1] - a0[1]) * uy < 0.0:  # along the ring's direction
        ux, uy = -ux, -uy
    nx, ny = out_sign * uy, -out_sign * ux  # outward normal
    shift = 0.0
    if n >= 5:
        # y = a + b x + c x^2 in the line's frame, least squares (normal equations)
        s0 = float(n)
        s1 = s2 = s3 = s4 = t0 = t1 = t2 = 0.0
        xmin, xmax = 1e300, -1e300
        for j in range(lo, hi + 1):
            q = p[j % n_tot]
            x = (q[0] - mx) * ux + (q[1] - my) * uy
            y = (q[0] - mx) * nx + (q[1] - my) * ny
            x2 = x * x
            s1 += x
            s2 += x2
            s3 += x2 * x
            s4 += x2 * x2
            t0 += y
            t1 += x * y
            t2 += x2 * y
            xmin = min(xmin, x)
            xmax = max(xmax, x)
        # solve [[s0 s1 s2] [s1 s2 s3] [s2 s3 s4]] [a b c] = [t0 t1 t2] (Cramer)
        det = (s0 * (s2 * s4 - s3 * s3) - s1 * (s1 * s4 - s3 * s2)
               + s2 * (s1 * s3 - s2 * s2))
        scale = max(xmax - xmin, 1e-300)
        if abs(det) > 1e-12 * (s0 * scale ** 6 + 1e-300):
            a = (t0 * (s2 * s4 - s3 * s3) - s1 * (t1 * s4 - s3 * t2)
                 + s2 * (t1 * s3 - s2 * t2)) / det
            b = (s0 * (t1 * s4 - t2 * s3) - t0 * (s1 * s4 - s3 * s2)
                 + s2 * (s1 * t2 - t1 * s2)) / det
            c = (s0 * (s2 * t2 - s3 * t1) - s1 * (s1 * t2 - t1 * s2)
                 + t0 * (s1 * s3 - s2 * s2)) / det
            top = max(a + b * xmin + c * xmin * xmin, a + b * xmax + c * xmax * xmax)
            if c < 0.0:
                xv = -b / (2.0 * c)
                if xmin < xv < xmax:
                    top = max(top, a + b * xv + c * xv * xv)
            shift = max(top, 0.0)
            if k_noise > 0.0:
                r2 = 0.0
                for j in range(lo, hi + 1):
                    q = p[j % n_tot]
                    x = (q[0] - mx) * ux + (q[1] - my) * uy
                    y = (q[0] - mx) * nx + (q[1] - my) * ny
                    e = y - (a + b * x + c * x * x)
                    r2 += e * e
                rms = math.sqrt(r2 / n)
                shift += k_noise * rms / math.sqrt(max(scale / corr_m, 1.0))
    return mx + shift * nx, my + shift * ny, ux, uy, nx, ny, shift


@njit(cache=True)
def contain_ring(ring, idx, out_sign, k_noise, corr_m, max_move_m, margin_m):
    """The containing polygon of one ring's simplification (see the module header).

    Parameters
    ----------
    ring : (N, 2) float64
        The border's samples (m), unclosed, about a local origin (small numbers).
    idx : (M >= 3,) int64
        Sorted indices of the kept vertices.
    out_sign : float
        +1 where the region lies left of the ring's direction (its outside to the right),
        -1 otherwise.
    k_noise, corr_m, max_move_m, margin_m : float
        See the module header; ``margin_m`` is added to every span's shift.

    Returns
    -------
    (M, 2) float64
    """
    n_tot = ring.shape[0]
    m = idx.shape[0]
    L = np.empty((m, 7))
    for k in range(m):
        lo = idx[k]
        hi = idx[k + 1] if k + 1 < m else idx[0] + n_tot
        px, py, ux, uy, nx, ny, s = _span_line(ring, lo, hi, n_tot, out_sign, k_noise, corr_m)
        L[k, 0] = px + margin_m * nx
        L[k, 1] = py + margin_m * ny
        L[k, 2] = ux
        L[k, 3] = uy
        L[k, 4] = nx
        L[k, 5] = ny
        L[k, 6] = s + margin_m
    out = np.empty((m, 2))
    for k in range(m):
        j = k - 1 if k > 0 else m - 1  # span j ends at vertex k, span k starts there
        v = ring[idx[k]]
        cross = L[j, 2] * L[k, 3] - L[j, 3] * L[k, 2]
        done = False
        if abs(cross) > 1e-9:
            wx, wy = L[k, 0] - L[j, 0], L[k, 1] - L[j, 1]
            t = (wx * L[k, 3] - wy * L[k, 2]) / cross
            qx, qy = L[j, 0] + t * L[j, 2], L[j, 1] + t * L[j, 3]
            if math.hypot(qx - v[0], qy - v[1]) <= max_move_m + max(L[j, 6], L[k, 6]):
                out[k, 0], out[k, 1] = qx, qy
                done = True
        if not done:
            bx, by = L[j, 4] + L[k, 4], L[j, 5] + L[k, 5]
            nb = math.hypot(bx, by)
            s = max(L[j, 6], L[k, 6])
            if nb > 1e-9:
                out[k, 0], out[k, 1] = v[0] + s * bx / nb, v[1] + s * by / nb
            else:
                out[k, 0], out[k, 1] = v[0], v[1]
    return out


def contained_rings(origs: list, idxs: list, outs: list, *, k_noise: float, corr_m: float,
                    max_move_m: float, margin_m: float = 0.0) -> list:
    """:func:`contain_ring` of every ring (each about its first sample, in float64).

    Parameters
    ----------
    origs : list of (N_r, 2) float
        Unclosed border samples (m).
    idxs : list of (M_r >= 3,) int
        Sorted indices of each ring's kept vertices.
    outs : list of float
        Each ring's ``out_sign``.

    Returns
    -------
    list of (M_r, 2) float64
    """
    res = []
    for o, idx, s in zip(origs, idxs, outs, strict=True):
        o = np.asarray(o, np.float64)
        c = o[0].copy()
        res.append(contain_ring(np.ascontiguousarray(o - c), np.asarray(idx, np.int64),
                                float(s), float(k_noise), float(corr_m), float(max_move_m),
                                float(margin_m)) + c)
    return res
