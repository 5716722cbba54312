"""Two users in one side view: an upper arm's outline that is the other arm's, mended.

Stage: pointing, 3D with look-ups in the shadow's change image (issue 16, point 4). The
side camera sees the two users' arms one behind the other: the farther arm's upper arm
is crossed, in the image, by the nearer one, and the side spotlight (beside the camera,
below it) casts the nearer arm's shadow onto the farther arm just above the nearer arm's
outline. Then one of the two outline edges that
:func:`pwb.pointing.side_view.look_along` finds next to the crossing is not that arm's:
its profiles run on into the other arm's silhouette (the run too wide) or stop at the
shadow's dark band (too narrow), and the crossing (the middle of the light line's first
run) and the axis plane (the bisector of the two edges' tangent planes) move by 2-8 cm
along the light's ray. On the development seeds' two-user frames the upper-arm point of
the arm farther from the side camera was 1.9 cm (median) from the upper arm's axis,
the nearer arm's 0.8 cm.

The shadow measures what the side view lost: each user's shadow is a region of its own,
and its upper arm's two edges on the glass (:func:`pwb.pointing.shadow_view.shadow_axis_edges`)
give the light's two tangent planes of the upper arm; the distance from the upper-arm
point to them is the arm's radius ``r``. The side camera's tangent planes lie
``asin(r / d)`` from its axis plane (``d`` the camera's distance from the axis), so the
image width the upper arm must have there is known. Where some profile's two side
edges are farther apart or closer together than that (by more than
``overlap_width_frac``), the upper arm's midline is refitted to the edge points that
agree on one (:func:`mend_edges`: a consensus line, the edge on the other arm's side
losing ties), the edges off it rebuilt from it, and the crossing moved to the light
line's cut with it. The rest of the triangulation is unchanged
(:func:`pwb.pointing.triangulation.triangulate`). On those seeds' two-user sets the
median direction error went 1.25-1.60 -> 0.68-0.81 degrees, the cursor's 3.7-6.2 ->
2.4-3.3 cm (``docs/pointing.md``, "Measured").
"""

from __future__ import annotations

import math

import numpy as np

from pwb.config import POINTING, Pointing
from pwb.pointing.arm_axis import plane_through
from pwb.pointing.observations import (
    LightLines,
    ShadowObservation,
    SideArm,
    SideObservation,
    evolve,
)
from pwb.pointing.overlap_kernels import consensus_line, median_nearest
from pwb.pointing.projection import camera_center, project_points
from pwb.pointing.shadow_view import shadow_axis_edges
from pwb.types import CameraModel


def arm_radius(light_world: np.ndarray, left_desk: np.ndarray, right_desk: np.ndarray,
               point_world: np.ndarray) -> float | None:
    """A limb's radius (m) at ``point_world`` from the edges of its shadow.

    Parameters
    ----------
    light_world : (3,) float
        The light that cast the shadow (world m).
    left_desk, right_desk : (K, 3) float
        The shadow's two edges on the glass (:func:`pwb.pointing.shadow_view.shadow_axis_edges`).
    point_world : (3,) float
        A point on the limb's axis (or near it, in the light's plane through the axis).

    Returns
    -------
    radius : float or None
        The mean distance of ``point_world`` from the light's two tangent planes (each
        through the light and one edge); None with fewer than 3 points an edge.
    """
    if len(left_desk) < 3 or len(right_desk) < 3:
        return None
    L = np.asarray(light_world, np.float64)
    p = np.asarray(point_world, np.float64) - L
    n1 = plane_through(L, np.asarray(left_desk, np.float64) - L)
    n2 = plane_through(L, np.asarray(right_desk, np.float64) - L)
    return 0.5 * (abs(float(n1 @ p)) + abs(float(n2 @ p)))


def image_half_width(side_model: CameraModel, point_world: np.ndarray, radius_m: float
                     ) -> float:
    """Half the image width (px) of a cylinder of ``radius_m`` whose axis passes through
    ``point_world``: ``d tan(asin(r / d))`` (``d`` the camera's distance), across the line
    of sight, in pixels at that point (mean of two directions across it)."""
    c = camera_center(side_model)
    p = np.asarray(point_world, np.float64)
    v = p - c
    d = float(np.linalg.norm(v))
    v = v / d
    e1 = np.cross(v, (0.0, 0.0, 1.0))
    e1 = e1 / max(float(np.linalg.norm(e1)), 1e-12)
    e2 = np.cross(v, e1)
    s = d * math.tan(math.asin(min(radius_m / d, 0.99)))
    uv = project_points(side_model, np.stack([p, p + s * e1, p + s * e2]))
    return 0.5 * (float(np.linalg.norm(uv[1] - uv[0])) + float(np.linalg.norm(uv[2] - uv[0])))


def _others_points(side: SideObservation, i: int) -> np.ndarray | None:
    """(M, 2) image points of every other side arm: crossing, edges, tip."""
    pts = []
    for k, sa in enumerate(side.arms):
        if k == i or sa is None:
            continue
        pts.append(np.asarray(sa.tip_img, np.float64)[None])
        if sa.crossing_img is not None:
            pts.append(np.asarray(sa.crossing_img, np.float64)[None])
            if sa.axis_left_img is not None:
                pts += [sa.axis_left_img, sa.axis_right_img]
            # the stretch between crossing and tip (the arm's image, roughly)
            s = np.linspace(0.0, 1.0, 9)[:, None]
            pts.append(sa.crossing_img + s * (sa.tip_img - sa.crossing_img))
    return np.concatenate(pts) if pts else None


def _min_dist(a: np.ndarray, b: np.ndarray) -> float:
    """Median over ``a``'s points of the distance to the nearest of ``b`` (the reference
    of :func:`pwb.pointing.overlap_kernels.median_nearest`)."""
    d = np.sqrt(((a[:, None, :] - b[None, :, :]) ** 2).sum(-1)).min(1)
    return float(np.median(d))


def _line_cut(line_img: np.ndarray, p0: np.ndarray, d: np.ndarray) -> float | None:
    """Fractional sample index where the polyline ``line_img`` crosses the image line
    through ``p0`` along unit ``d`` (its first crossing), or None."""
    nrm = np.array([-d[1], d[0]])
    s = (line_img - p0) @ nrm
    sign = np.flatnonzero(np.diff(np.sign(s)) != 0)
    if len(sign) == 0:
        return None
    k = int(sign[0])
    a, b = s[k], s[k + 1]
    return k + float(a / (a - b)) if a != b else float(k)


def mend_side_arm(sa: SideArm, i: int, shadow: ShadowObservation, side: SideObservation,
                  lines: LightLines, side_model: CameraModel, under_model: CameraModel,
                  light_world: np.ndarray, *, desk_z: float = 0.0,
                  params: Pointing = POINTING) -> SideArm:
    """Shadow arm ``i``'s side view with an upper-arm edge that is another arm's replaced.

    Parameters
    ----------
    sa : SideArm
        Its side view (:func:`pwb.pointing.side_view.look_along`), with crossing and edges.
    i : int
        Its index in ``shadow.arms`` and ``side.arms``.
    shadow, side : ShadowObservation, SideObservation
        The frame's views (several arms).
    lines : LightLines
        Its light lines (the crossing's is re-cut).
    side_model, under_model : CameraModel
    light_world : (3,) float

    Returns
    -------
    SideArm
        ``sa`` itself where nothing is mended: no crossing or edges, no other arm, the
        shadow's edges not found, or the side edges as far apart as the radius says
        (within ``overlap_width_frac``). Else its edge nearer the other arms replaced by
        the farther one moved across by the expected width, the midline's direction that
        edge's, and the crossing where the light line cuts the new midline (kept as it was
        where the cut is not found).
    """
    if (sa is None or sa.crossing_t is None or sa.axis_left_img is None
            or len(sa.axis_left_img) < 3):
        return sa
    others = _others_points(side, i)
    if others is None:
        return sa
    left_d, right_d = shadow_axis_edges(shadow, i, under_model, desk_z=desk_z, params=params)
    if left_d is None:
        return sa
    p_world = lines.origin_point(sa.crossing_t)
    r = arm_radius(light_world, left_d, right_d, p_world)
    if r is None or not params.overlap_radius_m[0] <= r <= params.overlap_radius_m[1]:
        return sa
    return mend_edges(sa, others, image_half_width(side_model, p_world, r), lines,
                      side_model, params=params)


def mend_edges(sa: SideArm, others_img: np.ndarray, half_px: float, lines: LightLines,
               side_model: CameraModel, *, params: Pointing = POINTING) -> SideArm:
    """``sa`` with its upper-arm edges refitted where some are not that arm's outline.

    Each profile's edges should lie ``half_px`` either side of the upper arm's midline
    (a straight line in the image). Where every profile's width (across the midline) is
    ``2 half_px`` within ``overlap_width_frac``, ``sa`` is returned as it is. Otherwise
    the midline is the line that most candidates agree on (within ``overlap_fit_tol_px``,
    tried through every pair of candidates, then fitted to those that agree): the middles
    of the profiles whose width holds (weight 2: both edges vouch for them) and every
    edge point moved ``half_px`` inward (weight 1; 0.5 for the edge on the other arms'
    side, nearer, in the image, to ``others_img``: it is the one their outline or their
    spotlight shadow takes over, so it loses a tie). An edge point that lies its half
    width from that midline is kept; the others are replaced by the midline's point of
    their profile moved ``half_px`` outward. The crossing is moved to where the light line
    cuts the midline.

    Parameters
    ----------
    sa : SideArm
        With crossing and edges (``axis_left_img``, ``axis_right_img`` paired by profile).
    others_img : (M, 2) float
        Image points of the other arms (:func:`mend_side_arm`: their crossings, edges and
        tips).
    half_px : float
        Half the width the upper arm must have in the image there (:func:`image_half_width`).
    lines : LightLines
        Its light lines: the crossing is re-cut on ``origin_img``.
    side_model : CameraModel

    Returns
    -------
    SideArm
        ``sa`` itself also where fewer than a quarter of the candidates' weight agrees,
        or the light line does not cut the midline, or cuts it at less than
        ``overlap_min_cut`` (the light line runs along the arm: the cut is ill-posed).
    """
    el = np.asarray(sa.axis_left_img, np.float64)
    er = np.asarray(sa.axis_right_img, np.float64)
    h = float(half_px)
    d0 = np.asarray(sa.axis_dir_img, np.float64)
    n0 = np.array([-d0[1], d0[0]])
    if float(np.median((er - el) @ n0)) < 0:
        n0 = -n0  # from the left edge to the right one
    # across the midline (the profiles run across the direction to the fingertip, which
    # a bent arm's upper arm crosses obliquely)
    off = np.abs((er - el) @ n0 - 2.0 * h) > params.overlap_width_frac * 2.0 * h
    if not off.any():
        return sa
    mids = 0.5 * (el + er)
    left_near = median_nearest(el, others_img) < median_nearest(er, others_img)
    w_l, w_r = (0.5, 1.0) if left_near else (1.0, 0.5)
    cand = np.concatenate([mids[~off], el + h * n0, er - h * n0])
    wt = np.concatenate([np.full(int((~off).sum()), 2.0), np.full(len(el), w_l),
                         np.full(len(er), w_r)])
    line = consensus_line(cand, wt, params.overlap_fit_tol_px)
    if line is None:
        return sa
    c0, d = line
    if float(d @ d0) < 0:
        d = -d
    nrm = np.array([-d[1], d[0]])
    if float(nrm @ n0) < 0:
        nrm = -nrm
    foot = c0 + ((mids - c0) @ d)[:, None] * d  # each profile's point of the midline
    tol = params.overlap_fit_tol_px
    left = np.where((np.abs((el - foot) @ nrm + h) <= tol)[:, None], el, foot - h * nrm)
    right = np.where((np.abs((er - foot) @ nrm - h) <= tol)[:, None], er, foot + h * nrm)
    idx = _line_cut(lines.origin_img, c0, d)
    if idx is None:
        return sa
    k = min(int(idx), len(lines.t) - 2)
    g = lines.origin_img[k + 1] - lines.origin_img[k]
    if abs(float(g @ nrm)) < math.sin(params.overlap_min_cut) * float(np.linalg.norm(g)):
        return sa  # the light line runs along the arm: its cut with the midline is ill-posed
    t = float(np.interp(idx, np.arange(len(lines.t)), lines.t))
    crossing_img = project_points(side_model, lines.origin_point(t))[0]
    return evolve(sa, axis_left_img=left, axis_right_img=right, axis_dir_img=d,
                  crossing_t=t, crossing_img=crossing_img)


def consensus_line_reference(pts: np.ndarray, weights: np.ndarray, tol: float,
                             min_sep: float = 3.0
                             ) -> tuple[np.ndarray, np.ndarray] | None:
    """The image line most of the weighted (N, 2) points lie within ``tol`` of.

    Every pair of points more than ``min_sep`` apart proposes a line; the one with the
    most weight within ``tol`` wins (the first in pair order on a tie), and is refitted
    (weighted total least squares) to those points. Returns ``(point, unit direction)``,
    or None where fewer than 4 points or a quarter of the weight agree. The readable
    definition of :func:`pwb.pointing.overlap_kernels.consensus_line`, which
    :func:`mend_edges` calls."""
    m = len(pts)
    i, j = np.triu_indices(m, 1)
    dv = pts[j] - pts[i]
    ln = np.sqrt((dv * dv).sum(1))
    keep = ln > min_sep
    if not keep.any():
        return None
    i, dv, ln = i[keep], dv[keep], ln[keep]
    nn = np.stack([-dv[:, 1], dv[:, 0]], 1) / ln[:, None]
    # distance of every point from every proposed line: (pairs, m)
    dist = np.abs(pts @ nn.T - (pts[i] * nn).sum(1)).T
    score = (dist <= tol) @ weights
    b = int(np.argmax(score))
    inl = dist[b] <= tol
    if inl.sum() < 4 or score[b] < 0.25 * weights.sum():
        return None
    p, w = pts[inl], weights[inl]
    c0 = (p * w[:, None]).sum(0) / w.sum()
    d = np.linalg.svd((p - c0) * np.sqrt(w)[:, None])[2][0]
    return c0, d


def mend_side(shadow: ShadowObservation, side: SideObservation,
              lines: list[LightLines | None], side_model: CameraModel,
              under_model: CameraModel | None, light_world: np.ndarray, *,
              desk_z: float = 0.0, params: Pointing = POINTING) -> SideObservation:
    """``side`` with every arm's side view mended (:func:`mend_side_arm`) where several
    arms were searched for; ``side`` itself with one arm or without ``under_model``."""
    if under_model is None or sum(a is not None for a in side.arms) < 2:
        return side
    arms = tuple(sa if sa is None or lines[k] is None else
                 mend_side_arm(sa, k, shadow, side, lines[k], side_model, under_model,
                               light_world, desk_z=desk_z, params=params)
                 for k, sa in enumerate(side.arms))
    if all(a is b for a, b in zip(arms, side.arms, strict=True)):
        return side
    return evolve(side, arms=arms)

