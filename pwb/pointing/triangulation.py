"""Two views to 3D: the shadow plane cut by the side camera's rays.

Stage: pointing, 3D; pure geometry over the views' observations
(:mod:`pwb.pointing.observations`): nothing here reads an image. The arm, the gesture
light and the arm's shadow lie in one plane: the plane through the light position ``L``
and the shadow's origin ``O`` and fingertip ``F`` on the glass, with normal
``n = (O - L) x (F - L) / |...|``. The side camera's rays through its two image points,
``c + s d`` (``c`` its centre, ``d`` unit), meet that plane at
``s = n . (L - c) / (n . d)``: a 3D point on the upper arm (from the side view's origin)
and the 3D fingertip. ``|n . d|`` is the sine of the angle between ray and plane; below
``min_ray_plane_angle`` a half-pixel error becomes centimetres, so the result is refused
as degenerate rather than returned wrong. A last check projects the 3D fingertip back
through the light onto the glass: it must land on the observed shadow fingertip.

Two refinements over the paper, both using the light's rays that made the shadow
(:func:`light_lines` images them in the side camera; :func:`pwb.pointing.side_view.observe_side`
looks along them):

- The paper's upper-arm point lies wherever the side camera's left border cuts the arm, so
  its direction runs from there, not from the shoulder: with a turned wrist the two differ
  by a degree or more. The upper-arm point used instead is the one that casts the shadow's
  origin: on the light's ray ``L + t (O - L)`` (inside the shadow plane), where that ray,
  projected into the side image, first crosses the arm (``SideArm.crossing_t``); at the
  desk's front edge it sits a few centimetres from the shoulder. Where the side view does
  not show it whole, the paper's point is used (``PointingRay.arm_source`` says which).
  The middle of one crossing is off the arm's axis by a centimetre (the light's ray cuts
  the silhouette obliquely), so the point is then moved along the light's ray onto the
  side camera's *axis plane*, the bisector of the planes tangent to the upper arm fitted
  to many edge points on both sides of it (``SideArm.axis_left_img``/``axis_right_img``,
  :func:`pwb.pointing.arm_axis.axis_plane`).
- The side view's fingertip is searched next to the image of the light's ray through the
  shadow's fingertip (``SideArm.tip_img``). Where the side ray cuts the shadow plane too
  obliquely (``parallel``) or its cut lands off the shadow's fingertip, the fingertip is
  instead the point of the light's ray through the shadow's tip nearest the side ray, when
  the two rays cross steeply and pass close (``min_line_angle``, ``max_tip_gap_m``).

And the pointing model's (``docs/pointing.md``): the ray runs from the shoulder to the
pointing tip. For a straight arm the upper-arm point lies on that line. For a bent arm the
upper arm's 3D axis is the intersection of the side camera's axis plane and the light's
(fitted to the edges of the shadow's straight stretch next to the border,
``ShadowArm.axis_left_desk``/``axis_right_desk``;
:func:`pwb.pointing.upper_arm.upper_arm_axis`); where it
turns from the line to the fingertip by more than ``axis_max_bend``, the body model puts
the elbow on that axis (through its point nearest the upper-arm point: that point's own
cut is off the axis by 0.5-0.7 cm) ``forearm_hand_m`` from the tip and the shoulder
``upper_arm_m`` behind it (:func:`pwb.pointing.upper_arm.shoulder_point`), and the ray
runs from there
(``arm_source = "shoulder_model"``).
"""

from __future__ import annotations

import math

import numpy as np

from pwb.config import POINTING, Pointing
from pwb.pointing.line_kernels import knot_interp
from pwb.pointing.observations import LightLines, SideArm
from pwb.pointing.projection import (
    _UNDISTORT_CRITERIA,
    camera_center,
    camera_rays,
    model_consts,
    project_points,
    unproject_desk,
)
from pwb.pointing.ray import PointingRay, desk_cursor
from pwb.pointing.tri_kernels import (
    CUT_BEHIND,
    CUT_OK,
    CUT_PARALLEL,
    CUT_REFERENCE,
    CUT_TOO_SHORT,
    _f64,
    _floats2,
    _floats3,
)
from pwb.pointing.tri_kernels import axis_point_of as _axis_point
from pwb.pointing.tri_kernels import cut as _cut
from pwb.pointing.upper_arm import _max_turn, shoulder_point, upper_arm_axis
from pwb.types import CameraModel

__all__ = ["LINE_KNOTS", "camera_rays", "intersect_rays_plane", "light_lines",
           "project_points", "shadow_of", "shadow_plane", "triangulate", "triangulate_arm",
           "unproject_desk"]


def shadow_plane(light_world: np.ndarray, origin_desk: np.ndarray, tip_desk: np.ndarray
                 ) -> tuple[np.ndarray, float] | None:
    """The plane through the light and the shadow's origin and fingertip.

    Parameters
    ----------
    light_world, origin_desk, tip_desk : (3,) float
        World metres.

    Returns
    -------
    (normal, offset) : ((3,) float64, float) or None
        Unit normal ``n`` and ``n . x = offset`` for points ``x`` on the plane; None when
        the three points are (nearly) collinear.
    """
    lx, ly, lz = _floats3(light_world)
    ox, oy, oz = _floats3(origin_desk)
    tx, ty, tz = _floats3(tip_desk)
    ax, ay, az = ox - lx, oy - ly, oz - lz
    bx, by, bz = tx - lx, ty - ly, tz - lz
    nx, ny, nz = ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx
    norm = math.sqrt(nx * nx + ny * ny + nz * nz)
    if norm < 1e-9:
        return None
    nx, ny, nz = nx / norm, ny / norm, nz / norm
    return np.array([nx, ny, nz]), nx * lx + ny * ly + nz * lz


def intersect_rays_plane(center_world: np.ndarray, dirs_world: np.ndarray, normal: np.ndarray,
                         offset: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Rays ``c + s d`` against the plane ``n . x = offset``.

    Parameters
    ----------
    center_world : (3,) float
    dirs_world : (N, 3) float
        Unit directions.
    normal : (3,) float
        Unit plane normal.

    Returns
    -------
    pts_world : (N, 3) float64
        Intersections (inf where a ray is parallel).
    s : (N,) float64
        Ray parameters (metres along the unit rays; < 0 behind the centre).
    sin_angle : (N,) float64
        ``|n . d|``, the sine of the angle between each ray and the plane.
    """
    c = np.asarray(center_world, np.float64)
    d = np.asarray(dirs_world, np.float64).reshape(-1, 3)
    nd = d @ normal
    with np.errstate(divide="ignore", invalid="ignore"):
        s = (offset - normal @ c) / nd
    return c + s[:, None] * d, s, np.abs(nd)


def shadow_of(pts_world: np.ndarray, light_world: np.ndarray, desk_z: float = 0.0
              ) -> np.ndarray:
    """(N, 3) central projection of points from the light onto the glass ``z = desk_z``."""
    L = np.asarray(light_world, np.float64)
    p = np.asarray(pts_world, np.float64).reshape(-1, 3)
    s = (desk_z - L[2]) / (p[:, 2] - L[2])
    return L + s[:, None] * (p - L)


#: Points of a light's ray projected into the side image; the rest is interpolated.
LINE_KNOTS = 33


def _line_tables(t0: float, samples: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``t`` (samples,), the knots' ``tk`` (LINE_KNOTS,) and the (samples, LINE_KNOTS)
    linear-interpolation matrix from knots to samples (as ``np.interp``); made once."""
    key = (t0, samples)
    entry = _LINES.get(key)
    if entry is None:
        t = np.linspace(t0, 1.0, samples)
        tk = np.linspace(t0, 1.0, LINE_KNOTS)
        W = np.empty((samples, LINE_KNOTS))
        for j in range(LINE_KNOTS):
            e = np.zeros(LINE_KNOTS)
            e[j] = 1.0
            W[:, j] = np.interp(t, tk, e)
        for a in (t, tk, W):
            a.flags.writeable = False
        entry = _LINES[key] = (t, tk, W)
        if len(_LINES) > 8:
            _LINES.pop(next(iter(_LINES)))
    return entry


_LINES: dict = {}

def light_lines(origin_desk: np.ndarray, tip_desk: np.ndarray, light_world: np.ndarray,
                side_model: CameraModel, *, desk_z: float = 0.0,
                params: Pointing = POINTING) -> LightLines:
    """The light's rays ``L + t (P - L)`` to a shadow's origin and fingertip, in side pixels.

    Sampled from the highest point an arm can reach (``max_arm_height_m`` above the glass)
    down to the glass, ``line_samples`` samples. Only ``LINE_KNOTS`` points of each ray are
    projected (both rays in one call); the image line between them is interpolated (it is
    straight up to the lens distortion, far below a hundredth of a pixel over a knot
    interval).

    Parameters
    ----------
    origin_desk, tip_desk : (3,) float
        Shadow origin and fingertip on the glass (world metres).
    light_world : (3,) float
        The light that cast the shadow.
    side_model : CameraModel
        The calibrated side camera.

    Returns
    -------
    LightLines
    """
    L = np.asarray(light_world, np.float64)
    O = np.asarray(origin_desk, np.float64)
    F = np.asarray(tip_desk, np.float64)
    lz = float(L[2])
    t0 = max(0.0, (lz - desk_z - params.max_arm_height_m) / (lz - desk_z))
    t, tk, W = _line_tables(t0, params.line_samples)
    P = np.stack([O, F])
    knots = L + tk[None, :, None] * (P - L)[:, None, :]  # (2, K, 3)
    uvk = project_points(side_model, knots.reshape(-1, 3)).reshape(2, LINE_KNOTS, 2)
    uv = knot_interp(W, uvk.transpose(1, 0, 2).reshape(LINE_KNOTS, 4))  # W @ knots
    return LightLines(L, O, F, t, uv[:, 0:2], uv[:, 2:4])


def tip_on_light_ray(L, tip_desk, center, d, params: Pointing = POINTING, *,
                     max_gap_m: float | None = None) -> np.ndarray | None:
    """(3,) point of the light's ray ``L -> tip_desk`` nearest the side ray ``center + s d``
    (``d`` unit; world m), or None when they cross at less than ``min_line_angle`` or miss
    each other by more than ``max_gap_m`` (default ``params.max_tip_gap_m``). Its side ray
    parameter is ``(p - center) @ d`` (negative: behind the camera)."""
    (lx, ly, lz), (fx, fy, fz) = _floats3(L), _floats3(tip_desk)  # numpy's ops on floats
    (dx, dy, dz), (cx, cy, cz) = _floats3(d), _floats3(center)
    ux, uy, uz = fx - lx, fy - ly, fz - lz
    n = math.sqrt(ux * ux + uy * uy + uz * uz)  # np.linalg.norm's sum
    ux, uy, uz, wx, wy, wz = ux / n, uy / n, uz / n, lx - cx, ly - cy, lz - cz
    b = ux * dx + uy * dy + uz * dz
    den = 1.0 - b * b  # both unit: sin^2 of their angle
    if den < math.sin(params.min_line_angle) ** 2:
        return None
    dw, uw = dx * wx + dy * wy + dz * wz, ux * wx + uy * wy + uz * wz
    tu, sd = (b * dw - uw) / den, (dw - b * uw) / den
    px, py, pz = lx + tu * ux, ly + tu * uy, lz + tu * uz
    gx, gy, gz = px - (cx + sd * dx), py - (cy + sd * dy), pz - (cz + sd * dz)
    gap = params.max_tip_gap_m if max_gap_m is None else max_gap_m
    return None if math.sqrt(gx * gx + gy * gy + gz * gz) > gap else np.array([px, py, pz])


def triangulate_arm(origin_desk: np.ndarray, tip_desk: np.ndarray, side_origin_img: np.ndarray,
                    side_tip_img: np.ndarray, side_model: CameraModel, light_world: np.ndarray,
                    *, desk_z: float = 0.0, timestamp: float = 0.0,
                    params: Pointing = POINTING) -> PointingRay:
    """The paper's triangulation: the side origin's and fingertip's rays cut by the plane.

    :func:`triangulate` of a :class:`~pwb.pointing.observations.SideArm` that holds only
    the two side points (no crossing, no edges).

    Parameters
    ----------
    side_origin_img, side_tip_img : (2,) float
        Origin (left border) and fingertip in side-camera pixels.
    """
    side = SideArm(np.asarray(side_origin_img, np.float64), np.asarray(side_tip_img, np.float64))
    return triangulate(origin_desk, tip_desk, side, side_model, light_world, desk_z=desk_z,
                       timestamp=timestamp, params=params)


def triangulate(origin_desk: np.ndarray, tip_desk: np.ndarray, side: SideArm,
                side_model: CameraModel, light_world: np.ndarray, *, desk_z: float = 0.0,
                timestamp: float = 0.0, params: Pointing = POINTING,
                shadow_axis: tuple[np.ndarray | None, np.ndarray | None] | None = None,
                light_tip_m: float | None = None, compiled: bool = True) -> PointingRay:
    """The 3D pointing ray of one arm from its shadow and its side view.

    Parameters
    ----------
    origin_desk, tip_desk : (3,) float
        Shadow origin and fingertip on the glass (world metres): the points the side view
        was searched along (``LightLines.origin_desk``, ``tip_desk``).
    side : SideArm
        The side view of this arm (:func:`pwb.pointing.side_view.look_along`): with a
        crossing the upper-arm point is the one casting the shadow's origin (moved onto
        the axis plane where the edges are given), else the paper's side-origin point.
    side_model : CameraModel
        The calibrated side camera.
    light_world : (3,) float
        Position of the light that cast the shadow.
    desk_z : float
        Height of the glass.
    timestamp : float
        Stamped on the result.
    shadow_axis : ((K, 3), (K, 3)) float or None
        ``ShadowArm.axis_left_desk``, ``axis_right_desk``: with the side view's upper-arm
        edges they give the upper arm's 3D axis; where it turns from the line to the
        fingertip by more than ``axis_max_bend`` (a bent arm) the ray runs from the
        shoulder of the body model (:func:`~pwb.pointing.upper_arm.shoulder_point`,
        ``arm_source`` is
        ``"shoulder_model"``), as the pointing model asks (``docs/pointing.md``).
    light_tip_m : float or None
        Where the plane's cut puts the tip's shadow farther than this (m) from the
        shadow's tip, the tip is the point of the light's ray through the shadow's tip
        nearest the side ray, where they cross steeply and pass within ``max_tip_gap_m``
        (:func:`tip_on_light_ray`); None: ``max_tip_mismatch_m`` (only where the cut
        would be refused). A single pointing hand passes ``finger_light_tip_m``
        (:func:`pwb.pointing.one_arm.arm_ray`, session 10).
    compiled : bool
        The plane's cut in one compiled call (:func:`pwb.pointing.tri_kernels.cut`) where
        the side camera's model qualifies; False: step by step (:func:`_cut_reference`,
        the definition; the same results).

    Returns
    -------
    PointingRay
        ``ok`` with the fingertip, upper-arm point (or shoulder), direction and cursor; or
        a reason: ``too_short`` (collinear plane), ``parallel``, ``behind``,
        ``inconsistent``.
    """
    L = np.asarray(light_world, np.float64)
    cut = (_cut_compiled(origin_desk, tip_desk, side, side_model, L, desk_z, params)
           if compiled else None)
    if cut is None:
        cut = _cut_reference(origin_desk, tip_desk, side, side_model, L, desk_z, params)
    reason, angle, (tx, ty, tz), (ax, ay, az), source, side_normal, center, tip_dir = cut
    if reason == "too_short":
        return PointingRay.failed(reason, timestamp)
    if reason:
        return PointingRay.failed(reason, timestamp, ray_plane_angle=angle)
    cx, cy, cz = center
    lx, ly, lz = L.tolist()
    on_shadow = source == "shadow_origin"
    # the 3D fingertip's shadow (from the light onto the glass) against the observed one
    k = (desk_z - lz) / (tz - lz)
    mismatch = math.hypot(lx + k * (tx - lx) - float(tip_desk[0]),
                          ly + k * (ty - ly) - float(tip_desk[1]))
    if mismatch > (params.max_tip_mismatch_m if light_tip_m is None else light_tip_m
                   ) and on_shadow:
        # an oblique cut of the plane carried a side-tip error far along it: the light's
        # ray through the shadow's tip, where the side ray passes it, when it does
        tip_ll = tip_on_light_ray(L, np.asarray(tip_desk, np.float64), (cx, cy, cz),
                                   tip_dir, params)
        if tip_ll is not None:
            tx, ty, tz = (float(v) for v in tip_ll)
            mismatch = 0.0
    ex, ey, ez = tx - ax, ty - ay, tz - az
    length = math.sqrt(ex * ex + ey * ey + ez * ez)
    lo, hi = params.arm_length_m
    if mismatch > params.max_tip_mismatch_m or not lo <= length <= hi:
        return PointingRay.failed("inconsistent", timestamp, ray_plane_angle=angle,
                                  tip_mismatch_m=mismatch)
    tip = np.array([tx, ty, tz])
    arm = np.array([ax, ay, az])
    direction = np.array([ex / length, ey / length, ez / length])
    elbow = None
    if side_normal is not None and shadow_axis is not None and shadow_axis[0] is not None:
        # a bent arm: the model's line runs from the shoulder, not from this upper-arm point
        on_axis, up = upper_arm_axis(side_normal, (cx, cy, cz), L,
                                     shadow_axis[0], shadow_axis[1],
                                     np.asarray(origin_desk, np.float64), tip - arm, arm)
        if float(up @ direction) < math.cos(params.axis_max_bend):
            # through the axis' point nearest the upper-arm point (that one is 0.5-0.7 cm
            # off the axis, the shoulder a few cm from it; upper_arm_axis)
            shoulder = (shoulder_point(on_axis, up, tip, params=params)
                        if float(up @ direction) > math.cos(_max_turn(params)) else None)
            if shoulder is not None:
                arm, source = shoulder, "shoulder_model"
                elbow = shoulder + params.upper_arm_m * up
                direction = tip - arm
                direction /= math.sqrt(direction.dot(direction))
    return PointingRay(True, "", timestamp, tip, arm, direction,
                       desk_cursor(tip, direction, desk_z), angle, mismatch, source,
                       elbow_world=elbow)


#: A cut of the shadow plane by the side rays (:func:`_cut_reference`): ``(reason, angle,
#: tip, arm, source, side_normal, center, tip_dir)``, ``reason`` "" where it is made.
Cut = tuple


def _cut_reference(origin_desk, tip_desk, side: SideArm, side_model: CameraModel,
                   L: np.ndarray, desk_z: float, params: Pointing) -> Cut:
    """The first half of :func:`triangulate`, step by step: the shadow plane, the
    upper-arm point, the side rays' cuts of the plane and the checks on them.

    Returns
    -------
    (reason, angle, tip, arm, source, side_normal, center, tip_dir)
        ``reason``: "" (made), ``too_short``, ``parallel`` or ``behind``; ``angle`` (rad)
        the smallest ray-plane angle (0.0 for ``too_short``); ``tip``, ``arm`` (3,) float
        tuples: the fingertip's and the upper-arm point's cuts (world m; made only);
        ``source`` ``"shadow_origin"`` or ``"side_origin"``: whose the upper-arm point
        is; ``side_normal`` the side camera's axis plane's unit normal (3,) where fitted,
        else None; ``center`` the side camera's centre and ``tip_dir`` the tip's unit side
        ray, (3,) float tuples.
    """
    none3 = (0.0, 0.0, 0.0)
    plane = shadow_plane(L, origin_desk, tip_desk)
    if plane is None:
        return "too_short", 0.0, none3, none3, "", None, none3, none3
    n, off = plane
    arm_po = side_normal = None
    tip_img = np.asarray(side.tip_img, np.float64)
    tip_ray = None
    if side.crossing_t is not None:
        # L + t (O - L), coordinate by coordinate (numpy's operations, as floats)
        t_c = float(side.crossing_t)
        (lx, ly, lz), (ox, oy, oz) = L.tolist(), _floats3(origin_desk)
        arm_po = np.array([lx + t_c * (ox - lx), ly + t_c * (oy - ly), lz + t_c * (oz - lz)])
        if side.axis_left_img is not None:
            on_axis, tip_ray, side_normal = _axis_point(arm_po, side.crossing_img,
                                                        origin_desk, L, side_model, side,
                                                        tip_img, params)
            if on_axis is not None:
                arm_po = on_axis
    # the paper's upper-arm point (side origin's ray) only when the shadow-origin one is missing
    if arm_po is not None:
        if tip_ray is None:
            tip_ray = camera_rays(side_model, tip_img[None])[0]
        dirs = [tip_ray]
    else:
        dirs = list(camera_rays(side_model, np.stack([side.origin_img, tip_img])))
    cx, cy, cz = camera_center(side_model).tolist()
    nx, ny, nz = n.tolist()
    num = off - (nx * cx + ny * cy + nz * cz)
    hits = []  # (point, s, sin_angle) per ray
    for d in dirs:
        dx, dy, dz = d.tolist()
        nd = nx * dx + ny * dy + nz * dz
        sd = num / nd if nd != 0.0 else math.inf
        hits.append(((cx + sd * dx, cy + sd * dy, cz + sd * dz), sd, abs(nd)))
    sin_min = hits[0][2] if len(hits) == 1 else min(hits[0][2], hits[1][2])
    angle = math.asin(min(max(sin_min, 0.0), 1.0))
    tip_dir = tuple(_floats3(dirs[-1]))
    if angle < params.min_ray_plane_angle:
        tip_ll = (tip_on_light_ray(L, np.asarray(tip_desk, np.float64), (cx, cy, cz),
                                    dirs[-1], params) if arm_po is not None else None)
        if tip_ll is None:
            return "parallel", angle, none3, none3, "", None, none3, none3
        s_tip = float(np.dot(tip_ll - (cx, cy, cz), dirs[-1]))
        hits[-1] = (tuple(float(v) for v in tip_ll), s_tip, hits[-1][2])
    tx, ty, tz = hits[-1][0]
    if arm_po is not None:
        ax, ay, az = arm_po.tolist()
        source = "shadow_origin"
    else:
        ax, ay, az = hits[0][0]
        source = "side_origin"
    if (hits[0][1] <= 0 or hits[-1][1] <= 0 or tz >= L.item(2) or az >= L.item(2)
            or tz < desk_z - 0.01):
        return "behind", angle, none3, none3, "", None, none3, none3
    return "", angle, (tx, ty, tz), (ax, ay, az), source, side_normal, (cx, cy, cz), tip_dir


#: :func:`pwb.pointing.tri_kernels.cut`'s failed states, by reason.
_CUT_REASONS = {CUT_TOO_SHORT: "too_short", CUT_PARALLEL: "parallel", CUT_BEHIND: "behind"}


def _cut_compiled(origin_desk, tip_desk, side: SideArm, side_model: CameraModel,
                  L: np.ndarray, desk_z: float, params: Pointing) -> Cut | None:
    """:func:`_cut_reference` in one compiled call (:func:`pwb.pointing.tri_kernels.cut`);
    None where the reference must answer (a camera model the compiled maths does not
    cover, the reference plane fit, an oblique cut's light-ray tip)."""
    consts = model_consts(side_model)
    fast = consts[8]
    if fast is None:
        return None
    crossing = side.crossing_t is not None
    edges = crossing and side.axis_left_img is not None
    if edges:
        left, right = _f64(side.axis_left_img), _f64(side.axis_right_img)
        qx, qy = _floats2(side.crossing_img)
    else:
        left = right = _NO_EDGES
        qx = qy = 0.0
    (tx, ty), (sx, sy) = _floats2(side.tip_img), _floats2(side.origin_img)
    c0, c1, c2 = center = consts[7].tolist()
    out = _cut(*L.tolist(), *_floats3(origin_desk), *_floats3(tip_desk), crossing,
               float(side.crossing_t) if crossing else 0.0, edges, left, right, qx, qy,
               tx, ty, sx, sy, *fast[:5], consts[6], _UNDISTORT_CRITERIA[1],
               _UNDISTORT_CRITERIA[2], c0, c1, c2, params.axis_max_shift_m,
               params.min_ray_plane_angle, float(desk_z))
    state = out[0]
    if state == CUT_OK:
        return ("", out[1], out[2:5], out[5:8], "shadow_origin" if out[8] else "side_origin",
                out[10:13] if out[9] else None, tuple(center), out[13:16])
    if state == CUT_REFERENCE:
        return None
    none3 = (0.0, 0.0, 0.0)
    return _CUT_REASONS[state], out[1], none3, none3, "", None, none3, none3


#: No axis edges: a (0, 2) float64 array of the edges' numba type (writeable, as theirs:
#: one compiled signature; :func:`pwb.pointing.tri_kernels.cut` does not read it).
_NO_EDGES = np.zeros((0, 2))
