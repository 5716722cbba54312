"""Compiled pieces of the triangulation: the upper-arm point on the side view's axis plane
and the light's plane through a shadow's straight stretch, one call each.

Stage: pointing, speed (issue 15). :func:`axis_point` is the body of
:func:`pwb.pointing.triangulation._axis_point` (the side camera's rays through the axis
edges, the crossing and the tip, :func:`pwb.pointing.camera_kernels.rays`; the axis plane,
:func:`pwb.pointing.plane_kernels._axis_plane`; its cut of the light's ray through the
shadow's origin) and :func:`light_axis_plane` the axis plane of
:func:`pwb.pointing.upper_arm.upper_arm_axis` (edges on the glass seen from the
light): the same operations in the same order as the numpy and Python-float code they
replace, so the same results bit for bit, without the dozen small arrays and calls a
frame's Python paid for them. :func:`axis_point_of` is the triangulation's call (its
numpy and Python-float twin, :func:`_axis_point_numpy`, answers for camera models the
compiled maths does not cover and where the compiled plane fit falls back to the
reference's). :func:`cut` is the first half of
:func:`pwb.pointing.triangulation.triangulate` in one call (the shadow plane, the
upper-arm point, the side rays' cuts and their checks), the compiled twin of
:func:`pwb.pointing.triangulation._cut_reference`.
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


#: :func:`cut` states: the plane through the light and the shadow is degenerate, the
#: side rays cut it too obliquely, the cut lies behind the camera or above the light,
#: the cut is made; or the reference must answer (the plane fit's fallback, the light
#: ray's tip where the cut is oblique).
CUT_TOO_SHORT, CUT_PARALLEL, CUT_BEHIND, CUT_OK, CUT_REFERENCE = 0, 1, 2, 3, 4


@njit(cache=True)
def cut(lx, ly, lz, ox, oy, oz, gx, gy, gz, crossing, t_c, edges, left, right, qx, qy,
        tx, ty, sx, sy, fx, fy, cx, cy, k, Rt, max_count, eps, c0, c1, c2, max_shift,
        min_angle, desk_z):
    """The first half of :func:`pwb.pointing.triangulation.triangulate` in one call: the
    shadow plane, the upper-arm point (on the axis plane where the side view's edges are
    given, :func:`axis_point`), the side rays' cuts of the plane and the checks on them;
    the same operations in the same order as
    :func:`pwb.pointing.triangulation._cut_reference`.

    Parameters
    ----------
    lx, ly, lz, ox, oy, oz, gx, gy, gz : float
        The light, the shadow's origin and its tip on the glass (world m).
    crossing : bool
        The side view found the crossing (its parameter ``t_c`` on the origin's light
        ray); ``edges``: with the axis edges ``left``, ``right`` (K, 2) float64 px and the
        crossing's pixel ``(qx, qy)`` (else ``left``, ``right`` are not read).
    tx, ty, sx, sy : float
        The side view's tip and origin (px).
    fx, fy, cx, cy, k, Rt, max_count, eps
        As :func:`pwb.pointing.camera_kernels.rays`; ``c*`` the side camera's centre (m).
    max_shift, min_angle, desk_z : float
        ``axis_max_shift_m``, ``min_ray_plane_angle`` (rad), the glass's height (m).

    Returns
    -------
    (state, angle, tip x, y, z, arm x, y, z, on_shadow, has_normal, nx, ny, nz,
     dx, dy, dz)
        ``state`` one of the ``CUT_*``; ``angle`` (rad, not CUT_TOO_SHORT) the smallest
        ray-plane angle; the tip's and the upper-arm point's cuts (CUT_OK); whether that
        point is the shadow origin's (else the side origin's); the side camera's axis
        plane's unit normal where fitted; the tip's unit side ray.
    """
    # the shadow plane (shadow_plane)
    ax_, ay_, az_ = ox - lx, oy - ly, oz - lz
    bx, by, bz = gx - lx, gy - ly, gz - lz
    nx, ny, nz = ay_ * bz - az_ * by, az_ * bx - ax_ * bz, ax_ * by - ay_ * bx
    norm = math.sqrt(nx * nx + ny * ny + nz * nz)
    z = 0.0
    if norm < 1e-9:
        return CUT_TOO_SHORT, z, z, z, z, z, z, z, False, False, z, z, z, z, z, z
    nx, ny, nz = nx / norm, ny / norm, nz / norm
    off = nx * lx + ny * ly + nz * lz
    # the upper-arm point casting the shadow's origin, on the axis plane where fitted
    on_shadow = has_n = has_tip_ray = False
    pax = pay = paz = snx = sny = snz = dx = dy = dz = 0.0
    if crossing:
        on_shadow = True
        pax, pay, paz = lx + t_c * (ox - lx), ly + t_c * (oy - ly), lz + t_c * (oz - lz)
        if edges:
            state, px, py, pz, snx, sny, snz, r = axis_point(
                left, right, qx, qy, tx, ty, fx, fy, cx, cy, k, Rt, max_count, eps, c0,
                c1, c2, lx, ly, lz, ox, oy, oz, pax, pay, paz, max_shift)
            if state == NO_PLANE:
                return CUT_REFERENCE, z, z, z, z, z, z, z, False, False, z, z, z, z, z, z
            has_n = has_tip_ray = True
            last = len(r) - 1
            dx, dy, dz = r[last, 0], r[last, 1], r[last, 2]
            if state == ON_AXIS:
                pax, pay, paz = px, py, pz
    # the side rays (the side origin's only where the shadow origin's point is missing)
    ex = ey = ez = 0.0
    if on_shadow:
        if not has_tip_ray:
            pts = np.empty((1, 2))
            pts[0, 0], pts[0, 1] = tx, ty
            r1 = _rays(pts, fx, fy, cx, cy, k, Rt, max_count, eps)
            dx, dy, dz = r1[0, 0], r1[0, 1], r1[0, 2]
    else:
        pts = np.empty((2, 2))
        pts[0, 0], pts[0, 1], pts[1, 0], pts[1, 1] = sx, sy, tx, ty
        r2 = _rays(pts, fx, fy, cx, cy, k, Rt, max_count, eps)
        ex, ey, ez = r2[0, 0], r2[0, 1], r2[0, 2]
        dx, dy, dz = r2[1, 0], r2[1, 1], r2[1, 2]
    num = off - (nx * c0 + ny * c1 + nz * c2)
    nd = nx * dx + ny * dy + nz * dz
    s_tip = num / nd if nd != 0.0 else math.inf
    tip_x, tip_y, tip_z = c0 + s_tip * dx, c1 + s_tip * dy, c2 + s_tip * dz
    sin_min = abs(nd)
    s_first = s_tip
    if not on_shadow:
        nd0 = nx * ex + ny * ey + nz * ez
        s_first = num / nd0 if nd0 != 0.0 else math.inf
        pax, pay, paz = c0 + s_first * ex, c1 + s_first * ey, c2 + s_first * ez
        sin0 = abs(nd0)
        sin_min = sin_min if sin_min < sin0 else sin0  # min(sin0, sin_tip)
    a = 0.0 if 0.0 > sin_min else sin_min  # max(sin_min, 0.0), then min(.., 1.0)
    a = 1.0 if 1.0 < a else a
    angle = math.asin(a)
    if angle < min_angle:
        st = CUT_REFERENCE if on_shadow else CUT_PARALLEL
        return st, angle, z, z, z, z, z, z, False, False, z, z, z, z, z, z
    if (s_first <= 0 or s_tip <= 0 or tip_z >= lz or paz >= lz
            or tip_z < desk_z - 0.01):
        return CUT_BEHIND, angle, z, z, z, z, z, z, False, False, z, z, z, z, z, z
    return (CUT_OK, angle, tip_x, tip_y, tip_z, pax, pay, paz, on_shadow, has_n, snx, sny,
            snz, dx, dy, dz)
