"""Compiled camera maths for a handful of points: OpenCV's projection and iterative
undistortion, without the per-call overhead.

Stage: pointing, speed (issue 15). :func:`project` is ``cv2.projectPoints`` and
:func:`undistort` ``cv2.undistortPoints`` with :mod:`pwb.pointing.projection`'s
criteria (20 iterations, or a reprojection error below 1e-12 px), for the pinhole model
with five distortion coefficients ``(k1, k2, p1, p2, k3)`` and no skew; the same
formulas in the same order, so the same results to float rounding
(``tests/pwb/pointing/test_kernels.py`` checks them against OpenCV).
:func:`pwb.pointing.projection.model_consts` says when a model qualifies.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True)
def _distort(x, y, fx, fy, cx, cy, k1, k2, p1, p2, k3):
    """Pixel ``(u, v)`` of normalised image point ``(x, y)`` (OpenCV's k1 k2 p1 p2 k3 model)."""
    r2 = x * x + y * y
    r4 = r2 * r2
    r6 = r4 * r2
    a1 = 2 * x * y
    a2 = r2 + 2 * x * x
    a3 = r2 + 2 * y * y
    cdist = 1 + k1 * r2 + k2 * r4 + k3 * r6
    xd = x * cdist + p1 * a1 + p2 * a2
    yd = y * cdist + p1 * a3 + p2 * a1
    return xd * fx + cx, yd * fy + cy


@njit(cache=True)
def project(pts, R, t, fx, fy, cx, cy, k):
    """(N, 2) pixels of (N, 3) world points ``pts``; ``x_cam = R x + t``."""
    n = len(pts)
    out = np.empty((n, 2))
    k1, k2, p1, p2, k3 = k[0], k[1], k[2], k[3], k[4]
    for i in range(n):
        X, Y, Z = pts[i, 0], pts[i, 1], pts[i, 2]
        xc = R[0, 0] * X + R[0, 1] * Y + R[0, 2] * Z + t[0]
        yc = R[1, 0] * X + R[1, 1] * Y + R[1, 2] * Z + t[1]
        zc = R[2, 0] * X + R[2, 1] * Y + R[2, 2] * Z + t[2]
        iz = 1.0 / zc if zc != 0.0 else 1.0
        out[i, 0], out[i, 1] = _distort(xc * iz, yc * iz, fx, fy, cx, cy, k1, k2, p1, p2, k3)
    return out


@njit(cache=True)
def undistort(pts, fx, fy, cx, cy, k, max_count, eps):
    """(N, 2) normalised image coordinates of (N, 2) pixels (iterative undistortion)."""
    n = len(pts)
    out = np.empty((n, 2))
    k1, k2, p1, p2, k3 = k[0], k[1], k[2], k[3], k[4]
    ifx, ify = 1.0 / fx, 1.0 / fy
    for i in range(n):
        u, v = pts[i, 0], pts[i, 1]
        x0 = x = (u - cx) * ifx
        y0 = y = (v - cy) * ify
        error = math.inf
        for _ in range(max_count):
            if error < eps:
                break
            r2 = x * x + y * y
            icdist = 1.0 / (1 + ((k3 * r2 + k2) * r2 + k1) * r2)
            if icdist < 0:
                x, y = (u - cx) * ifx, (v - cy) * ify
                break
            dx = 2 * p1 * x * y + p2 * (r2 + 2 * x * x)
            dy = p1 * (r2 + 2 * y * y) + 2 * p2 * x * y
            x = (x0 - dx) * icdist
            y = (y0 - dy) * icdist
            xp, yp = _distort(x, y, fx, fy, cx, cy, k1, k2, p1, p2, k3)
            error = math.sqrt((xp - u) ** 2 + (yp - v) ** 2)
        out[i, 0], out[i, 1] = x, y
    return out


@njit(cache=True)
def rays(pts, fx, fy, cx, cy, k, Rt, max_count, eps):
    """(N, 3) unit world rays through (N, 2) pixels; ``Rt`` is ``R_world_cam^T``."""
    xy = undistort(pts, fx, fy, cx, cy, k, max_count, eps)
    n = len(pts)
    out = np.empty((n, 3))
    for i in range(n):
        x, y = xy[i, 0], xy[i, 1]
        d0 = x * Rt[0, 0] + y * Rt[1, 0] + Rt[2, 0]
        d1 = x * Rt[0, 1] + y * Rt[1, 1] + Rt[2, 1]
        d2 = x * Rt[0, 2] + y * Rt[1, 2] + Rt[2, 2]
        s = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
        out[i, 0], out[i, 1], out[i, 2] = d0 / s, d1 / s, d2 / s
    return out


@njit(cache=True)
def desk_points(pts, fx, fy, cx, cy, k, Rt, max_count, eps, c, desk_z):
    """(N, 3) the rays through (N, 2) pixels (:func:`rays`) from the centre ``c`` (3,)
    carried to the plane ``z = desk_z``: ``c + d (desk_z - c_z) / d_z``, the same
    operations as :func:`pwb.pointing.projection.unproject_desk`'s numpy."""
    d = rays(pts, fx, fy, cx, cy, k, Rt, max_count, eps)
    n = len(pts)
    out = np.empty((n, 3))
    for i in range(n):
        s = (desk_z - c[2]) / d[i, 2]
        for j in range(3):
            out[i, j] = c[j] + d[i, j] * s
    return out
