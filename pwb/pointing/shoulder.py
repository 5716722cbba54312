"""A bent arm whose shadow is the forearm's alone: its shoulder from the side view.

Stage: pointing, 3D with look-ups in the side view's change image (issue 16, point 3).
Where the upper arm hangs steeply down with the elbow near the desk's front edge, its
shadow falls off the desk (or out of the light's view) and the shadow on the glass is the
forearm's: the "upper-arm point" that casts the shadow's origin lies on the forearm, and
the ray from it to the tip is the forearm line, 10-25 degrees off the pointing model's
shoulder-tip line (``docs/pointing.md``). Such an anchor is told by its distance to the
tip: no point of an upper arm bent by at most 90 degrees lies nearer the tip than the
elbow, ``forearm_hand_m``.

The side camera still sees the upper arm and the shoulder. :func:`side_shoulder`
measures, in the side view's change image:

- the forearm's straight stretch back from the crossing (:func:`limb_edges` away from the
  tip) and, where it ends, the silhouette's longest straight run turning off it: the
  upper arm's direction; the upper arm's own straight stretch along it ends where the
  trunk widens the outline: the shoulder's image;
- the elbow's image where the two stretches' midlines meet, and the elbow in 3D where its
  side ray passes the forearm's 3D line (the anchor on the forearm through the tip);
- where the forearm is seen end-on (it points at the side camera) the first stretch is
  already the upper arm's and the turn at its end the trunk's (told by no second stretch,
  or no trunk past it): the elbow is then where the forearm's 3D line meets the plane of
  the upper arm's image midline, where the tip does not lie on that midline's image.

The shoulder lies on its side ray ``upper_arm_m`` from the elbow: two points, one nearer
the side camera than the other (the upper arm turned toward it or away). The upper arm's
apparent width tells them apart: it is ``2 upper_arm_radius_m`` seen at the depth of its
middle, so the root whose predicted width is nearer the measured one is kept
(``arm_source == "side_shoulder"``). The elbow must lie ``forearm_hand_m`` from the tip
(within ``shoulder_elbow_tol_m``) and the model's arm bend by ``shoulder_min_bend`` at
least; see ``docs/pointing.md`` for what it was measured on. Where the anchor's line to the
tip misses the elbow of an end-on forearm (the anchor off the forearm's axis), the elbow
is placed on the light's plane of the forearm's shadow instead (:func:`end_on_elbow`), and
a root whose elbow would flex beyond ``elbow_max_flexion`` is not the arm's
(:func:`pick_root`). Where the side view's elbow is not the forearm's or gives no
shoulder, the elbow is the body model's on the line from the tip through the anchor,
``forearm_hand_m`` from the tip (``shoulder_line_elbow_m``; session 10).

The side view's shoulder image also corrects the body models' shoulders
(:mod:`pwb.pointing.seen_shoulder`).
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
from numba import njit

from pwb.config import POINTING, Pointing
from pwb.pointing.kernels import _f32, limb_edges
from pwb.pointing.projection import camera_center, camera_rays, project_points
from pwb.pointing.ray import PointingRay, desk_cursor
from pwb.pointing.side_view import local_direction
from pwb.types import CameraModel

__all__ = ["end_on_elbow", "flexion", "forearm_only", "pick_root", "run_length",
           "shoulder_image", "side_shoulder", "side_shoulder_ray", "turn_direction"]


def forearm_only(ray: PointingRay, params: Pointing = POINTING) -> bool:
    """Whether an ok ray's anchor lies on the forearm: nearer the tip than
    ``forearm_hand_m + shoulder_anchor_margin_m`` (a point of the upper arm is at least
    ``forearm_hand_m`` from it)."""
    if not ray.ok or ray.arm_world is None:
        return False
    # |tip - anchor| as floats (numpy's d @ d of three coordinates is their plain sum)
    (tx, ty, tz), (ax, ay, az) = ray.fingertip_world.tolist(), ray.arm_world.tolist()
    dx, dy, dz = tx - ax, ty - ay, tz - az
    return (math.sqrt(dx * dx + dy * dy + dz * dz)
            < params.forearm_hand_m + params.shoulder_anchor_margin_m)


def run_length(change: np.ndarray, start_img: np.ndarray, dir_img: np.ndarray, level: float,
               max_px: float) -> float:
    """How far (px, whole steps) from ``start_img`` along the unit ``dir_img`` the change
    image stays above ``level`` (nearest pixel), up to ``max_px`` (the compiled step
    :func:`_run`, which the turn search's twin calls too)."""
    return float(_run(change, float(start_img[0]), float(start_img[1]), float(dir_img[0]),
                      float(dir_img[1]), float(level), float(max_px)))


def turn_direction(change: np.ndarray, at_img: np.ndarray, back_img: np.ndarray,
                   level: float, *, min_turn: float, max_px: float,
                   step: float = math.radians(2.0), compiled: bool = True
                   ) -> np.ndarray | None:
    """(2,) unit direction of the longest straight run of the silhouette from ``at_img``
    that turns from ``back_img`` (unit; the direction it came along) by at least
    ``min_turn`` (rad) and at most 150 degrees (the first of equal runs, turning from -150
    degrees up); None where that run is not longer than the one straight on.
    ``compiled``: the numba twin (:func:`_turn`, the same result); else this reference,
    over :func:`run_length`."""
    b = math.atan2(float(back_img[1]), float(back_img[0]))
    k = int(round(math.radians(150.0) / step))
    if compiled:
        a = _turn(_f32(change), float(at_img[0]), float(at_img[1]), b, float(level),
                  float(min_turn), float(max_px), float(step), k)
        return None if math.isnan(a) else np.array([math.cos(b + a), math.sin(b + a)])
    best, best_len = None, -1.0
    for i in range(-k, k + 1):
        a = i * step
        if abs(a) < min_turn:
            continue
        d = np.array([math.cos(b + a), math.sin(b + a)])
        n = run_length(change, at_img, d, level, max_px)
        if n > best_len:
            best, best_len = d, n
    if best is None or best_len <= run_length(change, at_img, back_img, level, max_px):
        return None
    return best


@njit(cache=True)
def _run(change, x0, y0, dx, dy, level, max_px):
    h, w = change.shape
    t = 0.0
    while t < max_px:
        x, y = int(round(x0 + (t + 1.0) * dx)), int(round(y0 + (t + 1.0) * dy))
        if not (0 <= x < w and 0 <= y < h) or change[y, x] <= level:
            break
        t += 1.0
    return t


@njit(cache=True)
def _turn(change, x0, y0, b, level, min_turn, max_px, step, k):
    """:func:`turn_direction`'s search: the turn (rad) of the longest run, NaN for None."""
    best, best_len = math.nan, -1.0
    for i in range(-k, k + 1):
        a = i * step
        if abs(a) < min_turn:
            continue
        n = _run(change, x0, y0, math.cos(b + a), math.sin(b + a), level, max_px)
        if n > best_len:
            best, best_len = a, n
    if math.isnan(best) or best_len <= _run(change, x0, y0, math.cos(b), math.sin(b), level,
                                            max_px):
        return math.nan
    return best


def _midline(edges, width: bool = True) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """A stretch's midline: (mean point, unit direction, last midpoint, median width px;
    NaN where ``width`` is False: its median not taken where it is not used)."""
    left, right, d = edges
    mids = 0.5 * (left + right)
    w = float(np.median(np.sqrt(((left - right) ** 2).sum(axis=1)))) if width else math.nan
    return mids.mean(axis=0), np.asarray(d, np.float64), mids[-1], w


def _meet(p, u, q, v) -> np.ndarray | None:
    """Where the 2D lines ``p + s u`` and ``q + t v`` meet (None: nearly parallel)."""
    den = u[0] * v[1] - u[1] * v[0]
    if abs(den) < 1e-6:
        return None
    w = q - p
    s = (w[0] * v[1] - w[1] * v[0]) / den
    return p + s * u


def _nearest_on_ray(c, r, a, e) -> np.ndarray:
    """The point of the ray ``c + s r`` (r unit) nearest the line ``a + t e`` (e unit)."""
    w = c - a
    b = float(r @ e)
    den = 1.0 - b * b
    if den < 1e-9:
        return c + float((a - c) @ r) * r
    s = (b * float(e @ w) - float(r @ w)) / den
    return c + s * r


def shoulder_image(ray: PointingRay, side_arm, change: np.ndarray | None,
                   side_model: CameraModel, params: Pointing = POINTING,
                   change_box: tuple[slice, slice] | None = None) -> dict | None:
    """The elbow's and the shoulder's images in the side view (module header).

    ``change_box``: (rows, cols) outside which ``change`` is 0 (the side view's
    ``regions.change_box``), or None: the same result, sooner
    (:func:`pwb.pointing.kernels.limb_edges`' ``box``).

    Returns
    -------
    dict or None
        ``elbow_img``, ``shoulder_img`` (2,) px, ``width_px`` (the upper arm's median
        width); None where a stretch or a turn is not found or the midlines do not meet
        near the stretches' ends.
    """
    if change is None:
        return None
    level = params.side_level
    tip_img = np.asarray(side_arm.tip_img, np.float64)
    x = (np.asarray(side_arm.crossing_img, np.float64) if side_arm.crossing_img is not None
         else project_points(side_model, ray.arm_world[None])[0])
    d = x - tip_img
    n = math.hypot(float(d[0]), float(d[1]))
    if n < 1e-9:
        return None
    d /= n
    # the forearm's stretch, from along it back: the crossing may lie at the elbow
    # (along the silhouette's own axis there: the hand turns the line to the tip)
    fe = None
    for frac in params.shoulder_fore_start:
        start = x - frac * n * d
        local = local_direction(change, start, level, params.shoulder_local_px)
        for g in ((d,) if local is None else (local if local @ d > 0 else -local, d)):
            fe = limb_edges(change, start, g, level,
                            t_range=(0.0, frac * n + params.elbow_search_px),
                            half_width_px=20.0, box=change_box)
            if fe is not None:
                break
        if fe is not None:
            break
    if fe is None:
        return None
    fp, fd, f_end, _ = _midline(fe, width=False)
    if fd @ d < 0:
        fd = -fd
    u = turn_direction(change, f_end, fd, level, min_turn=params.elbow_min_bend,
                       max_px=params.shoulder_search_px)
    if u is None:
        return None
    ue = limb_edges(change, f_end + params.shoulder_skip_px * u, u, level,
                    t_range=(0.0, params.shoulder_search_px), half_width_px=25.0,
                    box=change_box)
    def end_on() -> dict | None:
        # a forearm seen end-on (pointing at the side camera): the stretch was the upper
        # arm's and the turn at its end the trunk's; the elbow is then placed in 3D
        # (side_shoulder: where the forearm's 3D line meets the upper arm's plane)
        s_img = _trunk_meet(change, fp, fd, f_end, u, level, params, change_box)
        return None if s_img is None else {"elbow_img": None, "shoulder_img": s_img,
                                           "width_px": _midline(fe)[3],
                                           "upper_img": (fp, fd)}

    if ue is None:
        return end_on()
    up, ud, s_end, width = _midline(ue)
    if ud @ u < 0:
        ud = -ud
    # the trunk: the run turning off the upper arm where its stretch ends; seen from the
    # side, the shoulder joint lies on the trunk's midline, where the upper arm's meets it
    t = turn_direction(change, s_end, ud, level, min_turn=params.elbow_min_bend,
                       max_px=params.shoulder_search_px)
    s_img = None if t is None else _trunk_meet(change, up, ud, s_end, t, level, params,
                                               change_box)
    if s_img is None:  # no trunk past the second stretch: it was the trunk itself
        return end_on()
    e_img = _meet(fp, fd, up, ud)
    if e_img is None or float(np.linalg.norm(e_img - f_end)) > params.shoulder_skip_px * 3:
        return None
    return {"elbow_img": e_img, "shoulder_img": s_img, "width_px": width,
            "upper_img": (up, ud)}


def _trunk_meet(change, up, ud, s_end, t, level, params, box=None) -> np.ndarray | None:
    """Where the upper arm's midline (``up + s ud``) meets the trunk's, whose stretch
    starts past ``s_end`` along ``t``; None where it is not found or lies far from
    ``s_end``. ``box``: ``change``'s ``change_box`` (or None), as
    :func:`pwb.pointing.kernels.limb_edges` takes it."""
    for straight in params.shoulder_trunk_straight_px:  # its lower outline shaded
        te = limb_edges(change, s_end + params.shoulder_trunk_skip_px * t, t, level,
                        t_range=(0.0, params.shoulder_search_px), half_width_px=40.0,
                        straight_px=straight, box=box)
        if te is not None:
            break
    else:
        return None
    tp, td, _, _ = _midline(te, width=False)
    s_img = _meet(up, ud, tp, td)
    if s_img is None or float(np.linalg.norm(s_img - s_end)) > params.shoulder_search_px / 4:
        return None
    return s_img


def side_shoulder(ray: PointingRay, side_arm, change: np.ndarray | None,
                  side_model: CameraModel, params: Pointing = POINTING,
                  light_world: np.ndarray | None = None,
                  change_box: tuple[slice, slice] | None = None) -> dict | None:
    """The shoulder of a forearm-only arm (module header), with what it was made from.

    Returns
    -------
    dict or None
        :func:`shoulder_image`'s and ``shoulder``, ``elbow`` (3,) world m, ``roots`` (the
        two shoulders on the side ray), ``widths_px`` (the upper arm's predicted width per
        root), ``elbow_on_line`` (the elbow the body model's on the line from the tip
        through the anchor, not the side view's); None where :func:`shoulder_image` finds
        none, or neither elbow gives a shoulder: the side view's where it is
        ``forearm_hand_m`` from the tip (within ``shoulder_elbow_tol_m``), else (or where
        it gives none) the line's where the anchor lies within ``forearm_hand_m +
        shoulder_line_elbow_m`` of the tip; a shoulder where the side ray meets the sphere
        around the elbow, the width is an upper arm's and :func:`pick_root` keeps a root.
    """
    found = shoulder_image(ray, side_arm, change, side_model, params, change_box)
    if found is None:
        return None
    s_img, width = found["shoulder_img"], found["width_px"]
    c = camera_center(side_model)
    a, tip = ray.arm_world, ray.fingertip_world
    fl = tip - a
    fl = fl / math.sqrt(float(fl @ fl))
    r_s = camera_rays(side_model, s_img[None])[0]
    elbow = _seen_elbow(found, c, a, tip, fl, side_model, params, light_world)
    if elbow is _STRAIGHT:
        return None  # the tip on the upper arm's image line: a straight arm
    elbows = []
    if elbow is not None and abs(float(np.linalg.norm(tip - elbow)) - params.forearm_hand_m
                                 ) <= params.shoulder_elbow_tol_m:
        elbows.append((elbow, False))
    if params.shoulder_line_elbow_m > 0.0 and float((tip - a) @ fl) <= (
            params.forearm_hand_m + params.shoulder_line_elbow_m):
        # (session 10) where the side view's elbow is not the forearm's, or no shoulder
        # fits it: the body model's, on the line from the tip through the anchor (on the
        # forearm, or on the upper arm near the elbow), forearm_hand_m from the tip
        elbows.append((tip - params.forearm_hand_m * fl, True))
    for elbow, on_line in elbows:
        got = _sphere_shoulder(elbow, c, r_s, width, tip, side_model, params)
        if got is not None:
            k, roots, widths = got
            return {**found, "shoulder": roots[k], "elbow": elbow, "widths_px": widths,
                    "roots": roots, "elbow_on_line": on_line}
    return None


def _sphere_shoulder(elbow: np.ndarray, c: np.ndarray, r_s: np.ndarray, width: float,
                     tip: np.ndarray, side_model: CameraModel, params: Pointing
                     ) -> tuple[int, list, list] | None:
    """The shoulder on the side ray ``c + s r_s`` ``upper_arm_m`` from ``elbow``
    (:func:`side_shoulder`): (the root kept, both roots (3,) world m, their predicted
    upper-arm widths px), or None where the ray misses the sphere, the measured ``width``
    (px) is no upper arm's at either root, or :func:`pick_root` keeps neither."""
    w = elbow - c
    b = float(r_s @ w)
    disc = b * b - float(w @ w) + params.upper_arm_m ** 2
    if disc < 0:
        return None
    roots = [c + (b + sg * math.sqrt(disc)) * r_s for sg in (-1.0, 1.0)]
    widths = []
    for s in roots:
        m = 0.5 * (s + elbow)
        along = s - elbow
        side = np.cross(m - c, along)
        side *= params.upper_arm_radius_m / max(float(np.linalg.norm(side)), 1e-12)
        p, q = project_points(side_model, np.stack([m - side, m + side]))
        widths.append(float(np.linalg.norm(p - q)))
    if not (1.0 - params.shoulder_width_tol) * min(widths) <= width <= (
            1.0 + params.shoulder_width_tol) * max(widths):
        return None  # not an upper arm's width: the stretch was another part's
    k = pick_root(roots, widths, width, elbow, tip, params)
    return None if k is None else (k, roots, widths)


def _seen_elbow(found: dict, c: np.ndarray, a: np.ndarray, tip: np.ndarray, fl: np.ndarray,
                side_model: CameraModel, params: Pointing, light_world: np.ndarray | None
                ) -> np.ndarray | None:
    """(3,) the elbow from :func:`shoulder_image`'s images (:func:`side_shoulder`): the
    point of the elbow image's side ray nearest the forearm's 3D line (``a + t fl``,
    through the tip ``tip``); for an end-on forearm that line cut by the plane of the upper
    arm's image midline (or :func:`end_on_elbow`). None where the cut is parallel;
    :data:`_STRAIGHT` where the tip lies on the upper arm's image line (a straight arm)."""
    e_img = found["elbow_img"]
    if e_img is not None:
        r_e = camera_rays(side_model, np.asarray(e_img, np.float64)[None])[0]
        return _nearest_on_ray(c, r_e, a, fl)
    # the forearm's 3D line cut by the plane of the upper arm's image midline
    up, ud = found["upper_img"]
    r_a, r_b = camera_rays(side_model, np.stack([up, up + 20.0 * ud]))
    nrm = np.cross(r_a, r_b)
    den = float(nrm @ fl)
    if abs(den) < 1e-6 * float(np.linalg.norm(nrm)):
        return None
    elbow = a + (float(nrm @ (c - a)) / den) * fl
    if light_world is not None and abs(float(np.linalg.norm(tip - elbow))
                                       - params.forearm_hand_m) > params.shoulder_elbow_tol_m:
        # the line from the anchor is not the forearm's (the anchor lies off its
        # axis): the elbow on the light's plane of the forearm's shadow instead
        found_e = end_on_elbow(tip, a, light_world, c, nrm, params)
        if found_e is not None:
            elbow = found_e
    e_im, t_im = project_points(side_model, np.stack([elbow, tip]))
    v = t_im - e_im
    if abs(float(v @ ud)) > math.cos(params.elbow_min_bend) * math.hypot(*v):
        return _STRAIGHT
    return elbow


#: :func:`_seen_elbow`'s answer where the tip lies on the upper arm's image line.
_STRAIGHT = np.full(3, np.nan)


def pick_root(roots, widths_px, width_px: float, elbow_world: np.ndarray,
              tip_world: np.ndarray, params: Pointing = POINTING) -> int | None:
    """Which of the two shoulders on the side ray (``roots``, (3,) world m each) is the
    arm's: not one whose elbow flexes beyond ``elbow_max_flexion`` (its upper arm turned
    back along the forearm: no pointing arm's); of two that fit, the one whose predicted
    upper-arm width (``widths_px``) is nearer the measured ``width_px``. None where
    neither fits."""
    fits = [flexion(np.asarray(s), elbow_world, tip_world) <= params.elbow_max_flexion
            for s in roots]
    if not any(fits):
        return None
    if not all(fits):
        return fits.index(True)
    return int(abs(widths_px[1] - width_px) < abs(widths_px[0] - width_px))


def flexion(shoulder, elbow, tip) -> float:
    """The elbow's flexion (rad): the angle between the upper arm and the forearm."""
    up, fore = elbow - shoulder, tip - elbow
    c = float(up @ fore) / max(float(np.linalg.norm(up) * np.linalg.norm(fore)), 1e-12)
    return math.acos(min(1.0, max(-1.0, c)))


def end_on_elbow(tip_world: np.ndarray, anchor_world: np.ndarray, light_world: np.ndarray,
                 center_world: np.ndarray, normal: np.ndarray, params: Pointing = POINTING
                 ) -> np.ndarray | None:
    """(3,) elbow of a forearm seen end-on (pointing at the side camera), or None.

    The forearm lies in the light's plane through its shadow (the plane of the light, the
    anchor ``anchor_world`` and the tip ``tip_world``, both on that plane) and in the plane
    of the side camera's upper-arm midline (through ``center_world``, ``normal``: the
    elbow's image lies on that midline); the elbow is where their line meets the sphere of
    ``forearm_hand_m`` around the tip, the point farther from the side camera (the forearm
    points at it). None where the planes are parallel or the line misses the sphere."""
    L = np.asarray(light_world, np.float64)
    n_l = np.cross(np.asarray(anchor_world, np.float64) - L, np.asarray(tip_world) - L)
    n_p = np.asarray(normal, np.float64)
    nl, npn = float(np.linalg.norm(n_l)), float(np.linalg.norm(n_p))
    if nl < 1e-12 or npn < 1e-12:
        return None
    n_l, n_p = n_l / nl, n_p / npn
    d = np.cross(n_l, n_p)
    sin_a = float(np.linalg.norm(d))
    if sin_a < 1e-6:
        return None
    d /= sin_a
    c = np.asarray(center_world, np.float64)
    tip = np.asarray(tip_world, np.float64)
    p0 = np.linalg.solve(np.stack([n_l, n_p, d]), np.array([n_l @ L, n_p @ c, d @ tip]))
    w = p0 - tip  # p0 is the line's point nearest the tip (d . (p0 - tip) = 0)
    disc = params.forearm_hand_m ** 2 - float(w @ w)
    if disc < 0:
        return None
    roots = [p0 + sg * math.sqrt(disc) * d for sg in (-1.0, 1.0)]
    return max(roots, key=lambda e: float(np.linalg.norm(e - c)))


def side_shoulder_ray(ray: PointingRay, side_arm, change: np.ndarray | None,
                      side_model: CameraModel, *, desk_z: float = 0.0,
                      params: Pointing = POINTING,
                      light_world: np.ndarray | None = None,
                      change_box: tuple[slice, slice] | None = None,
                      on_forearm: bool = True) -> PointingRay | None:
    """An ok ray re-anchored on :func:`side_shoulder`'s shoulder where its anchor lies on
    the forearm (:func:`forearm_only`); None where it does not or no shoulder is found, or
    the model's arm bends by less than ``shoulder_min_bend``. ``change_box``: as
    :func:`shoulder_image` takes it. ``on_forearm`` False: not asked whether the anchor
    lies on the forearm (an arm the side view shows bent that no other model fits; its
    anchor on the upper arm, near the elbow: session 10)."""
    if on_forearm and not forearm_only(ray, params):
        return None
    found = side_shoulder(ray, side_arm, change, side_model, params, light_world, change_box)
    if found is None:
        return None
    shoulder, elbow, tip = found["shoulder"], found["elbow"], ray.fingertip_world
    up, fore = elbow - shoulder, tip - elbow
    cos_bend = float(up @ fore) / max(float(np.linalg.norm(up) * np.linalg.norm(fore)), 1e-12)
    if cos_bend > math.cos(params.shoulder_min_bend):
        return None
    v = tip - shoulder
    v = v / math.sqrt(float(v @ v))
    return replace(ray, arm_world=shoulder, direction_world=v,
                   cursor_desk=desk_cursor(tip, v, desk_z), arm_source="side_shoulder",
                   elbow_world=elbow)
