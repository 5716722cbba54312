"""Compiled pieces of the triangulation: the upper-arm point on the side view's axis plane
and the light's plane through a shadow's straight stretch, one call each.

Stage: pointing, speed (issue 15). :func:`axis_point` is the body of
:func:`pwb.pointing.triangulation._axis_point` (the side camera's rays through the axis
edges, the crossing and the tip, :func:`pwb.pointing.camera_kernels.rays`; the axis plane,
:func:`pwb.pointing.plane_kernels._axis_plane`; its cut of the light's ray through the
shadow's origin) and :func:`light_axis_plane` the axis plane of
:func:`pwb.pointing.triangulation.upper_arm_axis` (edges on the glass seen from the
light): the same operations in the same order as the numpy and Python-float code they
replace, so the same results bit for bit, without the dozen small arrays and calls a
frame's Python paid for them. :func:`axis_point_of` is the triangulation's call (its
numpy and Python-float twin, :func:`_axis_point_numpy`, answers for camera models the
compiled maths does not cover and where the compiled plane fit falls back to the
reference's).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from pwb.pointing.camera_kernels import rays as _rays
from pwb.pointing.plane_kernels import _axis_plane, axis_plane
from pwb.pointing.projection import _UNDISTORT_CRITERIA, camera_center, camera_rays, model_consts

#: ``axis_point`` states: the plane fit needs the reference (not ok), the plane is
#: parallel to the light's ray, the cut strays from the crossing, the cut is the point.
NO_PLANE, PARALLEL, STRAYS, ON_AXIS = 0, 1, 2, 3


@njit(cache=True)
def axis_point(left, right, qx, qy, tx, ty, fx, fy, cx, cy, k, Rt, max_count, eps,
               c0, c1, c2, lx, ly, lz, ox, oy, oz, ax, ay, az, max_shift):
    """The upper-arm point on the side camera's axis plane.

    Parameters
    ----------
    left, right : (K, 2) float64
        The side view's axis edges (pixels); ``(qx, qy)`` the crossing's pixel and
        ``(tx, ty)`` the tip's.
    fx, fy, cx, cy, k, Rt, max_count, eps
        As :func:`pwb.pointing.camera_kernels.rays`.
    c0, c1, c2 : float
        The side camera's centre (world m); ``l*`` the light, ``o*`` the shadow's origin,
        ``a*`` the crossing's point.
    max_shift : float
        ``axis_max_shift_m``.

    Returns
    -------
    (state, px, py, pz, nx, ny, nz, rays)
        ``state`` one of ``NO_PLANE, PARALLEL, STRAYS, ON_AXIS``; ``p`` the point (ON_AXIS),
        ``n`` the plane's unit normal (not NO_PLANE), ``rays`` (2K + 2, 3) the unit rays
        through the edges, the crossing and the tip (the tip's last).
    """
    n_k = len(left)
    pts = np.empty((2 * n_k + 2, 2))
    for i in range(n_k):
        pts[i, 0], pts[i, 1] = left[i, 0], left[i, 1]
        pts[n_k + i, 0], pts[n_k + i, 1] = right[i, 0], right[i, 1]
    pts[2 * n_k, 0], pts[2 * n_k, 1] = qx, qy
    pts[2 * n_k + 1, 0], pts[2 * n_k + 1, 1] = tx, ty
    r = _rays(pts, fx, fy, cx, cy, k, Rt, max_count, eps)
    m = 2 * n_k
    nx, ny, nz, ok = _axis_plane(r[:n_k], r[n_k:m], r[m, 0], r[m, 1], r[m, 2])
    if not ok:
        return NO_PLANE, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, r
    vx, vy, vz = ox - lx, oy - ly, oz - lz
    nv = nx * vx + ny * vy + nz * vz
    if abs(nv) < 1e-9:
        return PARALLEL, 0.0, 0.0, 0.0, nx, ny, nz, r
    s = (nx * (c0 - lx) + ny * (c1 - ly) + nz * (c2 - lz)) / nv
    px, py, pz = lx + s * vx, ly + s * vy, lz + s * vz
    ex, ey, ez = px - ax, py - ay, pz - az
    if math.sqrt(ex * ex + ey * ey + ez * ez) > max_shift:
        return STRAYS, 0.0, 0.0, 0.0, nx, ny, nz, r
    return ON_AXIS, px, py, pz, nx, ny, nz, r


@njit(cache=True)
def light_axis_plane(left, right, lx, ly, lz, ox, oy, oz):
    """:func:`pwb.pointing.plane_kernels._axis_plane` of the (K, 3) edge points ``left``,
    ``right`` on the glass seen from the light ``l`` (``left - L``, ``right - L``), inside
    toward the shadow's origin ``o``: ``(x, y, z, ok)``."""
    n_k = len(left)
    a = np.empty((n_k, 3))
    for i in range(n_k):
        a[i, 0], a[i, 1], a[i, 2] = left[i, 0] - lx, left[i, 1] - ly, left[i, 2] - lz
    n_r = len(right)
    b = np.empty((n_r, 3))
    for i in range(n_r):
        b[i, 0], b[i, 1], b[i, 2] = right[i, 0] - lx, right[i, 1] - ly, right[i, 2] - lz
    return _axis_plane(a, b, ox - lx, oy - ly, oz - lz)


def axis_point_of(arm_world, p_img, origin_desk, light_world, side_model, side, tip_img,
                params):
    """The upper-arm point on the arm's axis: the light's ray through the shadow's origin
    cut by the side camera's axis plane, fitted to the side view's edge points.

    ``arm_world`` is the crossing's point (``p_img`` its image). The fingertip's ray is
    computed in the same call as the edges': returns ``(point or None, tip ray (3,),
    normal)``; the point is None when the plane is parallel to the light's ray or the
    result strays from ``arm_world`` by more than ``axis_max_shift_m`` (the edges belonged
    to something else). One compiled call (:func:`pwb.pointing.tri_kernels.axis_point`)
    where the camera model qualifies (:func:`pwb.pointing.projection.model_consts`).
    """
    consts = model_consts(side_model)
    fast = consts[8]
    if fast is None:
        return _axis_point_numpy(arm_world, p_img, origin_desk, light_world, side_model,
                                 side, tip_img, params)
    c0, c1, c2 = consts[7].tolist()
    (qx, qy), (tx, ty) = _floats2(p_img), _floats2(tip_img)
    state, px, py, pz, nx, ny, nz, rays = axis_point(
        _f64(side.axis_left_img), _f64(side.axis_right_img), qx, qy, tx, ty, *fast[:5],
        consts[6], _UNDISTORT_CRITERIA[1], _UNDISTORT_CRITERIA[2], c0, c1, c2,
        *_floats3(light_world), *_floats3(origin_desk), *_floats3(arm_world),
        params.axis_max_shift_m)
    if state == NO_PLANE:
        return _axis_point_numpy(arm_world, p_img, origin_desk, light_world, side_model,
                                 side, tip_img, params)
    tip_ray = rays[len(rays) - 1]
    n = (nx, ny, nz)
    if state != ON_AXIS:
        return None, tip_ray, n
    return np.array([px, py, pz]), tip_ray, n


def _f64(a) -> np.ndarray:
    """``a`` as a C-contiguous float64 array (itself where it is one)."""
    if type(a) is np.ndarray and a.dtype == np.float64 and a.flags.c_contiguous:
        return a
    return np.ascontiguousarray(a, np.float64)


def _floats2(p) -> tuple[float, float]:
    """A (2,) point's coordinates as Python floats."""
    if type(p) is np.ndarray and p.dtype.kind == "f":
        return p.tolist()
    return float(p[0]), float(p[1])


def _axis_point_numpy(arm_world, p_img, origin_desk, light_world, side_model, side, tip_img,
                      params):
    """:func:`axis_point_of` in numpy and Python floats (any camera model; the reference fit
    where the compiled one does not apply)."""
    left, right = side.axis_left_img, side.axis_right_img
    c = camera_center(side_model)
    k = len(left)
    pts = np.empty((2 * k + 2, 2))
    pts[:k], pts[k:2 * k], pts[2 * k], pts[2 * k + 1] = left, right, p_img, tip_img
    rays = camera_rays(side_model, pts)
    tip_ray = rays[2 * k + 1]
    n = axis_plane(c, rays[:k], rays[k:2 * k], rays[2 * k])
    nx, ny, nz = n.tolist()
    lx, ly, lz = _floats3(light_world)
    ox, oy, oz = _floats3(origin_desk)
    vx, vy, vz = ox - lx, oy - ly, oz - lz
    nv = nx * vx + ny * vy + nz * vz
    if abs(nv) < 1e-9:
        return None, tip_ray, n
    c0, c1, c2 = c.tolist()
    s = (nx * (c0 - lx) + ny * (c1 - ly) + nz * (c2 - lz)) / nv
    px, py, pz = lx + s * vx, ly + s * vy, lz + s * vz
    ax, ay, az = _floats3(arm_world)
    if math.sqrt((px - ax) ** 2 + (py - ay) ** 2 + (pz - az) ** 2) > params.axis_max_shift_m:
        return None, tip_ray, n
    return np.array([px, py, pz]), tip_ray, n


def _floats3(p) -> tuple[float, float, float]:
    """A (3,) point's coordinates as Python floats (``float`` of each)."""
    if type(p) is np.ndarray and p.dtype.kind == "f":
        return p.tolist()  # the same floats, in one call
    return float(p[0]), float(p[1]), float(p[2])
