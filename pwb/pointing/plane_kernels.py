"""Compiled twin of the axis-plane fit: tangent planes from edge rays, bisected.

Stage: pointing, speed (issue 15); as :mod:`pwb.pointing.kernels` (the same results to
float rounding, checked by ``tests/pwb/pointing/test_kernels.py``), for
:func:`axis_plane` of :func:`pwb.pointing.arm_axis.axis_plane` (its two robust
:func:`~pwb.pointing.arm_axis.plane_through` fits, closed-form 3x3 eigenvectors). Where
the closed form does not apply (a nearly repeated smallest eigenvalue) the reference
function answers.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from pwb.pointing.kernels import _median


@njit(cache=True)
def _smallest_eigenvector(a, b, c, d, e, f):
    """As :func:`pwb.pointing.arm_axis._smallest_eigenvector` of ``[[a, b, c], [b, d, e],
    [c, e, f]]``: ``(x, y, z, ok)``; not ok where it falls back to ``eigh``."""
    q = (a + d + f) / 3.0
    p1 = b * b + c * c + e * e
    p2 = (a - q) ** 2 + (d - q) ** 2 + (f - q) ** 2 + 2.0 * p1
    p = math.sqrt(p2 / 6.0)
    if p > 0.0:
        b00, b11, b22, b01, b02, b12 = (a - q) / p, (d - q) / p, (f - q) / p, b / p, c / p, e / p
        det = (b00 * (b11 * b22 - b12 * b12) - b01 * (b01 * b22 - b12 * b02)
               + b02 * (b01 * b12 - b11 * b02))
        phi = math.acos(min(max(0.5 * det, -1.0), 1.0)) / 3.0
        lam = q + 2.0 * p * math.cos(phi + 2.0 * math.pi / 3.0)
        # the largest cross product of two rows of M - lambda I (rows 0x1, 0x2, 1x2)
        a0, d0, f0 = a - lam, d - lam, f - lam
        bx, by, bz, bn, found = 0.0, 0.0, 0.0, 0.0, False
        for m in range(3):
            if m == 0:
                u0, u1, u2, v0, v1, v2 = a0, b, c, b, d0, e
            elif m == 1:
                u0, u1, u2, v0, v1, v2 = a0, b, c, c, e, f0
            else:
                u0, u1, u2, v0, v1, v2 = b, d0, e, c, e, f0
            x0 = u1 * v2 - u2 * v1
            x1 = u2 * v0 - u0 * v2
            x2 = u0 * v1 - u1 * v0
            nx = x0 * x0 + x1 * x1 + x2 * x2
            if nx > bn:
                bx, by, bz, bn, found = x0, x1, x2, nx, True
        if found and bn > 1e-20 * (p2 * p2 + 1e-300):
            s = 1.0 / math.sqrt(bn)
            return bx * s, by * s, bz * s, True
    return 0.0, 0.0, 0.0, False


@njit(cache=True)
def _moments(r, keep):
    a = b = c = d = e = f = 0.0
    for i in range(len(r)):
        if keep[i]:
            x, y, z = r[i, 0], r[i, 1], r[i, 2]
            a += x * x
            b += x * y
            c += x * z
            d += y * y
            e += y * z
            f += z * z
    return a, b, c, d, e, f


@njit(cache=True)
def _plane_through(dirs):
    """Robust :func:`~pwb.pointing.arm_axis.plane_through`: ``(x, y, z, ok)``."""
    n = len(dirs)
    r = np.empty((n, 3))
    for i in range(n):
        x, y, z = dirs[i, 0], dirs[i, 1], dirs[i, 2]
        s = math.sqrt(x * x + y * y + z * z)
        r[i, 0], r[i, 1], r[i, 2] = x / s, y / s, z / s
    keep = np.ones(n, np.bool_)
    a, b, c, d, e, f = _moments(r, keep)
    nx, ny, nz, ok = _smallest_eigenvector(a, b, c, d, e, f)
    if not ok:
        return 0.0, 0.0, 0.0, False
    res = np.empty(n)
    for i in range(n):
        res[i] = abs(r[i, 0] * nx + r[i, 1] * ny + r[i, 2] * nz)
    med = _median(res, n)  # as np.median
    cnt = 0
    for i in range(n):
        keep[i] = res[i] <= 3.0 * med + 1e-6
        if keep[i]:
            cnt += 1
    if 3 <= cnt < n:
        a, b, c, d, e, f = _moments(r, keep)
        nx, ny, nz, ok = _smallest_eigenvector(a, b, c, d, e, f)
    return nx, ny, nz, ok


@njit(cache=True)
def _axis_plane(left, right, ix, iy, iz):
    x1, y1, z1, ok1 = _plane_through(left)
    x2, y2, z2, ok2 = _plane_through(right)
    if not (ok1 and ok2):
        return 0.0, 0.0, 0.0, False
    if x1 * ix + y1 * iy + z1 * iz < 0:
        x1, y1, z1 = -x1, -y1, -z1
    if x2 * ix + y2 * iy + z2 * iz < 0:
        x2, y2, z2 = -x2, -y2, -z2
    x, y, z = x1 - x2, y1 - y2, z1 - z2
    s = max(math.sqrt(x * x + y * y + z * z), 1e-12)
    return x / s, y / s, z / s, True


def axis_plane(center: np.ndarray, dirs_left: np.ndarray, dirs_right: np.ndarray,
               dir_inside: np.ndarray) -> np.ndarray:
    """:func:`pwb.pointing.arm_axis.axis_plane`, compiled (same parameters and result)."""
    x, y, z, ok = _axis_plane(np.ascontiguousarray(dirs_left, np.float64),
                              np.ascontiguousarray(dirs_right, np.float64),
                              float(dir_inside[0]), float(dir_inside[1]), float(dir_inside[2]))
    if not ok:
        from pwb.pointing.arm_axis import axis_plane as reference

        return reference(center, dirs_left, dirs_right, dir_inside)
    return np.array([x, y, z])
