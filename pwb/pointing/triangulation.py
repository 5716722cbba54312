"""Two views to 3D: the shadow plane cut by the side camera's rays.

Stage: pointing, 3D. The arm, the gesture light and the arm's shadow lie in one plane:
the plane through the light position ``L`` and the shadow's origin ``O`` and fingertip
``F`` on the glass, with normal ``n = (O - L) x (F - L) / |...|``. The side camera's rays
through its two image points, ``c + s d`` (``c`` its centre, ``d`` unit), meet that plane
at ``s = n . (L - c) / (n . d)``: a 3D point on the upper arm (from the side view's
origin) and the 3D fingertip. ``|n . d|`` is the sine of the angle between ray and plane;
below ``min_ray_plane_angle`` a half-pixel error becomes centimetres, so the result is
refused as degenerate rather than returned wrong. A last check projects the 3D fingertip
back through the light onto the glass: it must land on the observed shadow fingertip.

Two refinements over the paper, both using the light's rays that made the shadow:

- The paper's upper-arm point lies wherever the side camera's left border cuts the arm, so
  its direction runs from there, not from the shoulder: with a turned wrist the two differ
  by a degree or more. The upper-arm point used instead is the one that casts the shadow's
  origin: on the light's ray ``L + t (O - L)`` (inside the shadow plane), where that ray,
  projected into the side image, first crosses the arm
  (:func:`pwb.pointing.side_view.first_crossing`); at the desk's front edge it sits a few
  centimetres from the shoulder. Where the side view does not show it whole, the paper's
  point is used (``PointingRay.arm_source`` says which). The middle of one crossing is
  off the arm's axis by a centimetre (the light's ray cuts the silhouette obliquely), so
  the point is then moved along the light's ray onto the side camera's *axis plane*, the
  bisector of the planes tangent to the upper arm fitted to many edge points on both
  sides of it (:func:`axis_point`, :mod:`pwb.pointing.arm_axis`); not for a bent arm
  (the fitted upper arm turns away from the hand by more than ``axis_max_bend``), whose
  shoulder->fingertip line an axis point does not approach.
- The side view's fingertip is searched next to the image of the light's ray through the
  shadow's fingertip (:func:`side_tip_from_shadow`): farthest-from-origin alone picks the
  elbow or the body when they lie farther from the side origin than the hand.
"""

from __future__ import annotations

import math

import numpy as np

from pwb.config import POINTING, Pointing
from pwb.pointing.arm_axis import axis_plane, edge_points
from pwb.pointing.border import refine_tip
from pwb.pointing.ray import PointingRay, desk_cursor
from pwb.pointing.side_view import first_crossing, last_exit, local_tip
from pwb.types import CameraModel

_UNDISTORT_CRITERIA = (3, 20, 1e-12)  # cv2.TERM_CRITERIA_COUNT | EPS: as CameraModel.rays


def _model_consts(model: CameraModel) -> tuple:
    """Per-model constants for OpenCV (kept per model: its arrays are fixed for its life).

    ``(model, rvec, tvec, K, dist, has_dist, R_world_cam^T, center_world)``.
    """
    import cv2

    key = id(model)
    entry = _PROJ.get(key)
    if entry is None or entry[0] is not model:
        T = model.T_cam_world
        rvec, _ = cv2.Rodrigues(T[:3, :3])
        entry = _PROJ[key] = (model, rvec, T[:3, 3].copy(), np.asarray(model.K, np.float64),
                              np.asarray(model.dist, np.float64), bool(np.any(model.dist)),
                              np.ascontiguousarray(model.T_world_cam[:3, :3].T),
                              model.center_world)
        if len(_PROJ) > 8:
            _PROJ.pop(next(iter(_PROJ)))
    return entry


def camera_rays(model: CameraModel, pts_img: np.ndarray) -> np.ndarray:
    """(N, 3) unit world rays through pixels; :meth:`CameraModel.rays` done by OpenCV.

    The same maths (iterative undistortion, then ``R @ (x, y, 1)``), ~20x faster for the
    few points a frame needs.
    """
    import cv2

    _, _, _, K, dist, has_dist, Rt, _ = _model_consts(model)
    pts = np.asarray(pts_img, np.float64).reshape(-1, 1, 2)
    if has_dist:
        xy = cv2.undistortPoints(pts, K, dist, None, None, None,
                                 _UNDISTORT_CRITERIA).reshape(-1, 2)
    else:
        xy = cv2.undistortPoints(pts, K, None).reshape(-1, 2)
    d = xy @ Rt[:2] + Rt[2]
    return d / np.sqrt(np.einsum("ij,ij->i", d, d))[:, None]


def project_points(model: CameraModel, pts_world: np.ndarray) -> np.ndarray:
    """(N, 2) pixels of world points; :meth:`CameraModel.project` done by OpenCV.

    The same maths (``cv2.projectPoints`` with the model's K and distortion), several
    times faster for the line samples a frame projects. The model's ``rvec, tvec`` are
    kept per model (its ``T_world_cam`` is fixed for the model's life).
    """
    import cv2

    _, rvec, tvec, K, dist = _model_consts(model)[:5]
    pts = np.asarray(pts_world, np.float64).reshape(-1, 1, 3)
    uv, _ = cv2.projectPoints(pts, rvec, tvec, K, dist)
    return uv.reshape(-1, 2)


_PROJ: dict = {}


def unproject_desk(model: CameraModel, pts_img: np.ndarray, desk_z: float = 0.0) -> np.ndarray:
    """(N, 3) pixels carried to the plane ``z = desk_z`` (as ``unproject_to_plane``)."""
    d = camera_rays(model, pts_img)
    c = _model_consts(model)[7]
    return c + d * ((desk_z - c[2]) / d[:, 2])[:, None]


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
    lx, ly, lz = (float(v) for v in light_world)
    ax, ay, az = (float(origin_desk[0]) - lx, float(origin_desk[1]) - ly,
                  float(origin_desk[2]) - lz)
    bx, by, bz = float(tip_desk[0]) - lx, float(tip_desk[1]) - ly, float(tip_desk[2]) - lz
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


def _light_lines_img(points_desk, light_world, side_model, desk_z, params):
    """Samples of the light's rays ``L + t (P - L)`` to desk points: (t (N,), [uv (N, 2)]).

    Only ``LINE_KNOTS`` points of each ray are projected (all rays in one call); the image
    line between them is interpolated (it is straight up to the lens distortion, far below
    a hundredth of a pixel over a knot interval).
    """
    L = np.asarray(light_world, np.float64)
    lz = float(L[2])
    t0 = max(0.0, (lz - desk_z - params.max_arm_height_m) / (lz - desk_z))
    t, tk, W = _line_tables(t0, params.line_samples)
    P = np.asarray(points_desk, np.float64).reshape(-1, 3)
    k = len(P)
    knots = L + tk[None, :, None] * (P - L)[:, None, :]  # (k, K, 3)
    uvk = project_points(side_model, knots.reshape(-1, 3)).reshape(k, LINE_KNOTS, 2)
    uv = W @ uvk.transpose(1, 0, 2).reshape(LINE_KNOTS, 2 * k)
    return t, [uv[:, 2 * i:2 * i + 2] for i in range(k)]


def _light_line_img(point_desk, light_world, side_model, desk_z, params):
    """Samples of the light's ray ``L + t (P - L)`` to a desk point: (t (N,), uv (N, 2))."""
    t, (uv,) = _light_lines_img(point_desk, light_world, side_model, desk_z, params)
    return t, uv


def _at(t: np.ndarray, idx: float) -> float:
    i = min(max(math.floor(idx), 0), len(t) - 2)
    return float(t[i] + (idx - i) * (t[i + 1] - t[i]))


def side_tip_from_shadow(tip_desk: np.ndarray, light_world: np.ndarray,
                         side_model: CameraModel, side_change: np.ndarray,
                         from_img: np.ndarray, *, desk_z: float = 0.0,
                         params: Pointing = POINTING) -> np.ndarray | None:
    """The side view's fingertip, found next to the light's ray through the shadow's tip.

    Farthest-from-origin alone fails in the side view when the body or the elbow lies
    farther from the origin than the hand; the light's ray through the shadow fingertip
    passes the real fingertip, so the tip is searched where that ray's image last leaves
    the arm (:func:`pwb.pointing.side_view.last_exit`), as the pixel there farthest from
    ``from_img`` (the upper-arm point's image).

    Returns
    -------
    tip_img : (2,) float64 or None
    """
    t, uv = _light_line_img(tip_desk, light_world, side_model, desk_z, params)
    return _tip_on_line(t, uv, side_change, from_img, params)


def _tip_on_line(t, uv, side_change, from_img, params):
    """:func:`side_tip_from_shadow` on the sampled line ``t, uv`` of the tip's light ray."""
    idx = last_exit(side_change, uv, params.side_level)
    if idx is None:
        return None
    i = min(max(math.floor(idx), 0), len(t) - 2)
    near = uv[i] + (idx - i) * (uv[i + 1] - uv[i])
    return local_tip(side_change, near, from_img, params.side_level,
                     radius_px=params.side_tip_radius_px)


def shadow_origin_point(origin_desk: np.ndarray, light_world: np.ndarray,
                        side_model: CameraModel, side_change: np.ndarray, *,
                        desk_z: float = 0.0, params: Pointing = POINTING) -> np.ndarray | None:
    """The 3D arm point whose shadow is the shadow's origin, located by the side view.

    Parameters
    ----------
    origin_desk : (3,) float
        Shadow origin on the glass.
    light_world : (3,) float
    side_model : CameraModel
    side_change : (H, W) float32
        The side change image (``BorderAnalysis.change`` of :func:`analyze_side`).

    Returns
    -------
    point_world : (3,) float64 or None
        On the segment from the light to the shadow origin; None when the side view does
        not show the crossing whole (cut by the image border, or missed).
    """
    L = np.asarray(light_world, np.float64)
    O = np.asarray(origin_desk, np.float64)
    t, uv = _light_line_img(O, L, side_model, desk_z, params)
    return _origin_on_line(t, uv, O, L, side_change, params)


def _origin_on_line(t, uv, O, L, side_change, params):
    """:func:`shadow_origin_point` on the sampled line ``t, uv`` of the origin's light ray."""
    idx = first_crossing(side_change, uv, params.side_level)
    if idx is None:
        return None
    return L + _at(t, idx) * (O - L)


def axis_point(arm_world: np.ndarray, origin_desk: np.ndarray, light_world: np.ndarray,
               side_model: CameraModel, side_change: np.ndarray, toward_img: np.ndarray, *,
               params: Pointing = POINTING) -> np.ndarray | None:
    """The upper-arm point on the arm's axis: the light's ray through the shadow's origin
    cut by the side camera's axis plane (:mod:`pwb.pointing.arm_axis`).

    Parameters
    ----------
    arm_world : (3,) float
        The first estimate (:func:`shadow_origin_point`): where the edges are sampled.
    toward_img : (2,) float
        A side-image point farther along the arm (the fingertip): the rough direction.

    Returns
    -------
    point_world : (3,) float64 or None
        None when the edges are not found or the result strays from ``arm_world`` by more
        than ``axis_max_shift_m`` (the edges belonged to something else).
    """
    p_img = project_points(side_model, arm_world)[0]
    return _axis_point(arm_world, p_img, origin_desk, light_world, side_model, side_change,
                       toward_img, params)[0]


def _axis_point(arm_world, p_img, origin_desk, light_world, side_model, side_change,
                toward_img, params, extra_img=None):
    """:func:`axis_point` given ``p_img``, the image of ``arm_world``.

    Rays through ``extra_img`` ((M, 2), optional) are computed in the same call as the
    edges' when the axis plane is fitted: returns ``(point or None, rays (M, 3) or None)``.
    """
    tx, ty = float(toward_img[0]) - float(p_img[0]), float(toward_img[1]) - float(p_img[1])
    toward = np.array([tx, ty])
    edges = edge_points(side_change, p_img, toward, params.side_level,
                        t_range=params.side_axis_px,
                        half_width_px=params.side_axis_half_width_px)
    if edges is None:
        return None, None
    # a bent arm: the upper arm's axis misses the hand, and a point on it is no better
    d_fit = edges[2]
    cos_bend = (float(d_fit[0]) * tx + float(d_fit[1]) * ty) / max(math.hypot(tx, ty), 1e-9)
    if cos_bend < math.cos(params.axis_max_bend):
        return None, None
    c = _model_consts(side_model)[7]
    k = len(edges[0])
    parts = [edges[0], edges[1], p_img[None]]
    if extra_img is not None:
        parts.append(extra_img)
    rays = camera_rays(side_model, np.vstack(parts))
    extra = rays[2 * k + 1:] if extra_img is not None else None
    n = axis_plane(c, rays[:k], rays[k:2 * k], rays[2 * k])
    nx, ny, nz = float(n[0]), float(n[1]), float(n[2])
    lx, ly, lz = (float(x) for x in light_world)
    vx, vy, vz = (float(origin_desk[0]) - lx, float(origin_desk[1]) - ly,
                  float(origin_desk[2]) - lz)
    nv = nx * vx + ny * vy + nz * vz
    if abs(nv) < 1e-9:
        return None, extra
    s = (nx * (float(c[0]) - lx) + ny * (float(c[1]) - ly) + nz * (float(c[2]) - lz)) / nv
    px, py, pz = lx + s * vx, ly + s * vy, lz + s * vz
    if math.sqrt((px - float(arm_world[0])) ** 2 + (py - float(arm_world[1])) ** 2
                 + (pz - float(arm_world[2])) ** 2) > params.axis_max_shift_m:
        return None, extra
    return np.array([px, py, pz]), extra


def triangulate_arm(origin_desk: np.ndarray, tip_desk: np.ndarray, side_origin_img: np.ndarray,
                    side_tip_img: np.ndarray, side_model: CameraModel, light_world: np.ndarray,
                    *, side_change: np.ndarray | None = None, desk_z: float = 0.0,
                    timestamp: float = 0.0, params: Pointing = POINTING,
                    refine_side_tip: bool = False) -> PointingRay:
    """The 3D pointing ray of one arm from its shadow and its side view.

    Parameters
    ----------
    origin_desk, tip_desk : (3,) float
        Shadow origin and fingertip on the glass (world metres).
    side_origin_img, side_tip_img : (2,) float
        Origin (left border) and fingertip in side-camera pixels.
    side_model : CameraModel
        The calibrated side camera.
    light_world : (3,) float
        Position of the light that cast the shadow.
    side_change : (H, W) float32, optional
        The side change image; with it the upper-arm point is the one casting the
        shadow's origin (see the module header), else the paper's side-origin point.
    desk_z : float
        Height of the glass.
    timestamp : float
        Stamped on the result.
    refine_side_tip : bool
        ``side_tip_img`` is pixel-level (``analyze_side(..., refine_tips=False)``): it is
        refined to sub-pixel as :func:`pwb.pointing.side_view.analyze_side` does, and only
        when the search along the light's ray does not replace it. Needs ``side_change``.

    Returns
    -------
    PointingRay
        ``ok`` with the fingertip, upper-arm point, direction and cursor; or a reason:
        ``too_short`` (collinear plane), ``parallel``, ``behind``, ``inconsistent``.
    """
    plane = shadow_plane(light_world, origin_desk, tip_desk)
    if plane is None:
        return PointingRay.failed("too_short", timestamp)
    if refine_side_tip and side_change is None:
        raise ValueError("refine_side_tip needs side_change")
    n, off = plane
    L = np.asarray(light_world, np.float64)
    arm_po = None
    tip_img = np.asarray(side_tip_img, np.float64)
    tip_ray = None
    if side_change is not None:
        O = np.asarray(origin_desk, np.float64)
        # both light rays (to the shadow's origin and fingertip) projected in one call
        t, (uv_o, uv_t) = _light_lines_img(np.stack([O, np.asarray(tip_desk, np.float64)]),
                                           L, side_model, desk_z, params)
        arm_po = _origin_on_line(t, uv_o, O, L, side_change, params)
        from_img = (project_points(side_model, arm_po)[0] if arm_po is not None
                    else np.asarray(side_origin_img, np.float64))
        better = _tip_on_line(t, uv_t, side_change, from_img, params)
        if better is not None:
            tip_img = better
        elif refine_side_tip:
            tip_img = refine_tip(side_change, np.asarray(side_origin_img, np.float64), tip_img,
                                 params.side_level, reach_px=4.0 + params.side_bridge_px)
        if arm_po is not None:
            # from_img is arm_po's image: the axis search starts there; the fingertip's ray
            # comes with the edges' rays
            on_axis, extra = _axis_point(arm_po, from_img, O, L, side_model, side_change,
                                         tip_img, params, extra_img=tip_img[None])
            if extra is not None:
                tip_ray = extra[0]
            if on_axis is not None:
                arm_po = on_axis
    # the paper's upper-arm point (side origin's ray) only when the shadow-origin one is missing
    if arm_po is not None:
        if tip_ray is None:
            tip_ray = camera_rays(side_model, tip_img[None])[0]
        dirs = [tip_ray]
    else:
        dirs = list(camera_rays(side_model, np.stack([side_origin_img, tip_img])))
    cx, cy, cz = (float(x) for x in _model_consts(side_model)[7])
    nx, ny, nz = float(n[0]), float(n[1]), float(n[2])
    num = off - (nx * cx + ny * cy + nz * cz)
    hits = []  # (point, s, sin_angle) per ray
    for d in dirs:
        dx, dy, dz = float(d[0]), float(d[1]), float(d[2])
        nd = nx * dx + ny * dy + nz * dz
        sd = num / nd if nd != 0.0 else math.inf
        hits.append(((cx + sd * dx, cy + sd * dy, cz + sd * dz), sd, abs(nd)))
    angle = math.asin(min(max(min(h[2] for h in hits), 0.0), 1.0))
    if angle < params.min_ray_plane_angle:
        return PointingRay.failed("parallel", timestamp, ray_plane_angle=angle)
    tx, ty, tz = hits[-1][0]
    if arm_po is not None:
        ax, ay, az = float(arm_po[0]), float(arm_po[1]), float(arm_po[2])
        source = "shadow_origin"
    else:
        ax, ay, az = hits[0][0]
        source = "side_origin"
    lx, ly, lz = float(L[0]), float(L[1]), float(L[2])
    if any(h[1] <= 0 for h in hits) or tz >= lz or az >= lz or tz < desk_z - 0.01:
        return PointingRay.failed("behind", timestamp, ray_plane_angle=angle)
    # the 3D fingertip's shadow (from the light onto the glass) against the observed one
    k = (desk_z - lz) / (tz - lz)
    mismatch = math.hypot(lx + k * (tx - lx) - float(tip_desk[0]),
                          ly + k * (ty - ly) - float(tip_desk[1]))
    ex, ey, ez = tx - ax, ty - ay, tz - az
    length = math.sqrt(ex * ex + ey * ey + ez * ez)
    lo, hi = params.arm_length_m
    if mismatch > params.max_tip_mismatch_m or not lo <= length <= hi:
        return PointingRay.failed("inconsistent", timestamp, ray_plane_angle=angle,
                                  tip_mismatch_m=mismatch)
    tip = np.array([tx, ty, tz])
    arm = arm_po if arm_po is not None else np.array([ax, ay, az])
    direction = np.array([ex / length, ey / length, ez / length])
    return PointingRay(True, "", timestamp, tip, arm, direction,
                       desk_cursor(tip, direction, desk_z), angle, mismatch, source)
