"""Compiled twins of the two-user side view's mending: the consensus line, nearest points.

Stage: pointing, speed (issue 15); as :mod:`pwb.pointing.kernels` (checked by
``tests/pwb/pointing/test_point_overlap.py``). :func:`consensus_line` is
:func:`pwb.pointing.overlap.consensus_line_reference` (the readable definition: every pair
proposes a line, the most weight within the tolerance wins, refitted by weighted total
least squares) in one compiled loop over the pairs, without the (pairs, points) distance
table; :func:`median_nearest` is ``np.median`` of each point's distance to the nearest of
another set. The same pairs in the same order, the first best kept; the refit's direction
is the weighted covariance's principal axis in closed form (the reference's SVD: the same
line up to float noise and the direction's sign).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True)
def _consensus(pts, weights, tol, min_sep):
    """``(found, cx, cy, dx, dy)`` of :func:`consensus_line`."""
    m = pts.shape[0]
    total = 0.0
    for q in range(m):
        total += weights[q]
    best, bi, bnx, bny = -1.0, -1, 0.0, 0.0
    for i in range(m):
        for j in range(i + 1, m):
            ux, uy = pts[j, 0] - pts[i, 0], pts[j, 1] - pts[i, 1]
            ln = math.sqrt(ux * ux + uy * uy)
            if ln <= min_sep:
                continue
            nx, ny = -uy / ln, ux / ln
            off = pts[i, 0] * nx + pts[i, 1] * ny
            s = 0.0
            for q in range(m):
                if abs(pts[q, 0] * nx + pts[q, 1] * ny - off) <= tol:
                    s += weights[q]
            if s > best:
                best, bi, bnx, bny = s, i, nx, ny
    if bi < 0 or best < 0.25 * total:
        return False, 0.0, 0.0, 0.0, 0.0
    off = pts[bi, 0] * bnx + pts[bi, 1] * bny
    n_in, sw, sx, sy = 0, 0.0, 0.0, 0.0
    for q in range(m):
        if abs(pts[q, 0] * bnx + pts[q, 1] * bny - off) <= tol:
            n_in += 1
            sw += weights[q]
            sx += weights[q] * pts[q, 0]
            sy += weights[q] * pts[q, 1]
    if n_in < 4:
        return False, 0.0, 0.0, 0.0, 0.0
    cx, cy = sx / sw, sy / sw
    a = b = c = 0.0
    for q in range(m):
        if abs(pts[q, 0] * bnx + pts[q, 1] * bny - off) <= tol:
            ex, ey = pts[q, 0] - cx, pts[q, 1] - cy
            a += weights[q] * ex * ex
            b += weights[q] * ex * ey
            c += weights[q] * ey * ey
    # the principal axis of [[a, b], [b, c]]
    theta = 0.5 * math.atan2(2.0 * b, a - c)
    return True, cx, cy, math.cos(theta), math.sin(theta)


def consensus_line(pts: np.ndarray, weights: np.ndarray, tol: float, min_sep: float = 3.0
                   ) -> tuple[np.ndarray, np.ndarray] | None:
    """The image line most of the weighted (N, 2) points lie within ``tol`` (px) of.

    Returns
    -------
    (point, direction) : ((2,) float64, (2,) unit float64) or None
        None where no pair lies more than ``min_sep`` apart, or fewer than 4 points or a
        quarter of the weight agree.
    """
    found, cx, cy, dx, dy = _consensus(np.ascontiguousarray(pts, np.float64),
                                       np.ascontiguousarray(weights, np.float64),
                                       float(tol), float(min_sep))
    if not found:
        return None
    return np.array([cx, cy]), np.array([dx, dy])


@njit(cache=True)
def _median_nearest(a, b):
    d = np.empty(a.shape[0])
    for p in range(a.shape[0]):
        best = np.inf
        for q in range(b.shape[0]):
            ex, ey = a[p, 0] - b[q, 0], a[p, 1] - b[q, 1]
            e = ex * ex + ey * ey
            if e < best:
                best = e
        d[p] = math.sqrt(best)
    return np.median(d)


def median_nearest(a: np.ndarray, b: np.ndarray) -> float:
    """Median over the (N, 2) points ``a`` of the distance to the nearest of (M, 2) ``b``."""
    return float(_median_nearest(np.ascontiguousarray(a, np.float64),
                                 np.ascontiguousarray(b, np.float64)))
