"""The body models' shoulders where the side view sees the shoulder.

Stage: pointing, 3D with look-ups in the side view's change image (issue 16, point 3;
``docs/pointing.md``, session 9). The side camera sees the shoulder: from the upper arm's
edges at the crossing, its straight stretch away from the tip, the turn into the trunk
and the trunk's midline meeting the upper arm's give the shoulder's image
(:func:`upper_arm_shoulder_image`, as :func:`pwb.pointing.shoulder.shoulder_image` finds
it past a forearm). The body models' shoulders (``"shoulder_model"``, ``"elbow_model"``)
come from the upper arm's axis measured at the crossing, a few degrees off carried 0.3 m
and more back: :func:`snapped_shoulder_ray` moves such a shoulder across the side
camera's line of sight onto the side ray through the shoulder's image, keeping its depth,
where the model's arm is bent (a straight arm's model is near its line already). Where
the side view shows a bend but no body model fits, :func:`side_line_shoulder_ray` anchors
the ray on that side ray where it passes the line from the tip through the upper-arm
point. Both run only on pointing hands the side view shows bent. A fist's shoulder
(:func:`pwb.pointing.hand.fist_ray`, straight or bent) is moved onto that image's side ray
where its tip's side ray grazes the shadow plane (:func:`grazing_shoulder_ray`).
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from pwb.config import POINTING, Pointing
from pwb.pointing.kernels import limb_edges
from pwb.pointing.projection import camera_center, camera_rays, project_points
from pwb.pointing.ray import PointingRay, desk_cursor
from pwb.pointing.shoulder import _nearest_on_ray, _trunk_meet, flexion, turn_direction
from pwb.types import CameraModel

__all__ = ["grazing_shoulder_ray", "side_line_shoulder_ray", "snapped_shoulder_ray",
           "upper_arm_shoulder_image"]


def upper_arm_shoulder_image(side_arm, change: np.ndarray | None,
                             params: Pointing = POINTING,
                             change_box: tuple[slice, slice] | None = None
                             ) -> np.ndarray | None:
    """(2,) px: the shoulder's image found from the side view's upper arm at the crossing.

    The upper arm's edges at the crossing (``axis_left_img``, ``axis_right_img``,
    ``axis_dir_img``) give its midline; its straight stretch away from the tip ends where
    the silhouette turns into the trunk (:func:`turn_direction`), whose midline meets the
    upper arm's at the shoulder (as in :func:`shoulder_image`). None where the crossing's
    edges are not measured or the turn or the trunk is not found. ``change_box``: (rows,
    cols) outside which ``change`` is 0 (the side view's ``regions.change_box``), or None:
    the same result, sooner (:func:`pwb.pointing.kernels.limb_edges`' ``box``)."""
    if (change is None or side_arm.crossing_img is None or side_arm.axis_dir_img is None
            or side_arm.axis_left_img is None or side_arm.axis_right_img is None):
        return None
    level = params.side_level
    x = np.asarray(side_arm.crossing_img, np.float64)
    ud = np.asarray(side_arm.axis_dir_img, np.float64)
    if ud @ (x - np.asarray(side_arm.tip_img, np.float64)) < 0:
        ud = -ud
    up = (0.5 * (np.asarray(side_arm.axis_left_img) + np.asarray(side_arm.axis_right_img))
          ).mean(axis=0)
    ue = limb_edges(change, x, ud, level, t_range=(0.0, params.shoulder_upper_px),
                    half_width_px=25.0, box=change_box)
    s_end = x if ue is None else 0.5 * (ue[0][-1] + ue[1][-1])  # its last midpoint
    t = turn_direction(change, s_end, ud, level, min_turn=params.elbow_min_bend,
                       max_px=params.shoulder_search_px)
    return None if t is None else _trunk_meet(change, up, ud, s_end, t, level, params,
                                              change_box)


def _seen_shoulder(ray: PointingRay, side_arm, change: np.ndarray | None,
                   side_model: CameraModel, params: Pointing,
                   change_box: tuple[slice, slice] | None
                   ) -> tuple[np.ndarray, float] | None:
    """The side view's shoulder image (:func:`upper_arm_shoulder_image`; (2,) px) and its
    distance (px) from the image of the ray's model shoulder (``ray.arm_world``); None
    where the image is not found."""
    s_img = upper_arm_shoulder_image(side_arm, change, params, change_box)
    if s_img is None:
        return None
    off = project_points(side_model, ray.arm_world[None])[0] - s_img
    return s_img, math.hypot(float(off[0]), float(off[1]))


def snapped_shoulder_ray(ray: PointingRay, side_arm, change: np.ndarray | None,
                         side_model: CameraModel, *, desk_z: float = 0.0,
                         params: Pointing = POINTING,
                         change_box: tuple[slice, slice] | None = None) -> PointingRay:
    """A body model's ray (``"shoulder_model"``, ``"elbow_model"``) whose shoulder is moved
    across the side camera's line of sight onto the side ray through the side view's
    shoulder image (:func:`upper_arm_shoulder_image`), at the model's depth (the point of
    that ray nearest the model's shoulder); ``ray`` itself where the model's arm bends by
    less than ``shoulder_min_bend`` (a straight arm whose side view looks bent: its
    shoulder model is near its line already), the image is not found, or it lies farther
    than ``shoulder_snap_px`` from the model shoulder's image (another part's outline).

    The side camera sees the shoulder, to a few px; the model places it from the upper
    arm's axis measured at the crossing, carried ``upper_arm_m`` and more back, whose
    error of a few degrees puts it 5-15 cm off (``docs/pointing.md``, session 9).
    ``change_box``: as :func:`upper_arm_shoulder_image` takes it."""
    if ray.elbow_world is None or flexion(ray.arm_world, ray.elbow_world,
                                           ray.fingertip_world) < params.shoulder_min_bend:
        return ray
    seen = _seen_shoulder(ray, side_arm, change, side_model, params, change_box)
    if seen is None or seen[1] > params.shoulder_snap_px:
        return ray
    s_img = seen[0]
    c = camera_center(side_model)
    r_s = camera_rays(side_model, s_img[None])[0]
    shoulder = c + float((ray.arm_world - c) @ r_s) * r_s
    tip = ray.fingertip_world
    v = tip - shoulder
    v = v / math.sqrt(float(v @ v))
    return replace(ray, arm_world=shoulder, direction_world=v,
                   cursor_desk=desk_cursor(tip, v, desk_z),
                   elbow_world=ray.elbow_world + (shoulder - ray.arm_world))


def side_line_shoulder_ray(ray: PointingRay, side_arm, change: np.ndarray | None,
                           side_model: CameraModel, *, desk_z: float = 0.0,
                           params: Pointing = POINTING,
                           change_box: tuple[slice, slice] | None = None
                           ) -> PointingRay | None:
    """An ok ray anchored on the upper-arm point re-anchored on the side view's shoulder:
    the point of the side ray through the shoulder's image
    (:func:`upper_arm_shoulder_image`) nearest the line from the tip through the anchor,
    carried on (``arm_source == "side_shoulder"``). For an arm the side view shows bent but
    no body model fits: the anchor lies on the upper arm, 5-25 cm from the shoulder, and
    the ray from it runs 5-15 degrees off (``docs/pointing.md``, session 9). None where the
    image is not found or that point lies more than ``upper_arm_m`` from the anchor.
    ``change_box``: as :func:`upper_arm_shoulder_image` takes it."""
    s_img = upper_arm_shoulder_image(side_arm, change, params, change_box)
    if s_img is None or side_model is None:
        return None
    c = camera_center(side_model)
    r_s = camera_rays(side_model, s_img[None])[0]
    a, tip = ray.arm_world, ray.fingertip_world
    u = a - tip
    u = u / math.sqrt(float(u @ u))
    shoulder = _nearest_on_ray(c, r_s, a, u)
    if float(np.linalg.norm(shoulder - a)) > params.upper_arm_m:
        return None
    v = tip - shoulder
    v = v / math.sqrt(float(v @ v))
    return replace(ray, arm_world=shoulder, direction_world=v,
                   cursor_desk=desk_cursor(tip, v, desk_z), arm_source="side_shoulder")


def grazing_shoulder_ray(ray: PointingRay, side_arm, change: np.ndarray | None,
                         side_model: CameraModel, *, desk_z: float = 0.0,
                         params: Pointing = POINTING,
                         change_box: tuple[slice, slice] | None = None) -> PointingRay:
    """A fist's ray (:func:`pwb.pointing.hand.fist_ray`) whose shoulder is moved onto the
    side ray through the side view's shoulder image (:func:`upper_arm_shoulder_image`),
    at the model's reach from the tip, where the triangulation grazed the shadow plane.

    The fist model's shoulder lies ``upper_arm_m + forearm_fist_m`` behind the knuckles'
    top on the line from the upper-arm point (or the body model's, ``elbow_world`` set),
    so it turns with that top, whose cut slides along its side ray where that ray meets
    the shadow plane at less than ``fist_grazing_angle`` (``ray.ray_plane_angle``): on the
    development fists 10-18 cm low, 6-16 degrees off. The side camera still sees the
    shoulder to a pixel or two there: the shoulder is the point of its side ray at the
    model shoulder's distance from the tip (of the two, the one nearer the model's; the
    elbow moved with it). ``ray`` itself where the angle is not that small, the image is
    not found, the model's shoulder images within ``fist_shoulder_min_px`` of it (the
    image's own scatter), or the side ray passes farther from the tip than that distance.

    Parameters
    ----------
    ray : PointingRay
        An ok fist ray (``arm_source == "shoulder_model"``).
    side_arm : SideArm
        Its side view, with the upper arm's edges at the crossing.
    change : (H, W) float32 or None
        The side view's change image; ``change_box`` as :func:`upper_arm_shoulder_image`.

    Returns
    -------
    PointingRay
        The moved ray (``arm_source`` unchanged), or ``ray``. The elbow moves with the
        shoulder (the upper arm's length kept; its distance to the knuckles,
        ``forearm_fist_m``, is not: nothing reads the elbow after this).
    """
    if not ray.ok or not ray.ray_plane_angle < params.fist_grazing_angle:
        return ray
    seen = _seen_shoulder(ray, side_arm, change, side_model, params, change_box)
    if seen is None or seen[1] < params.fist_shoulder_min_px:
        return ray
    s_img = seen[0]
    c = camera_center(side_model)
    r_s = camera_rays(side_model, s_img[None])[0]
    tip = ray.fingertip_world
    reach = float(np.linalg.norm(ray.arm_world - tip))
    # the side ray c + s r_s at ``reach`` from the tip: s^2 - 2 b s + |w|^2 - reach^2 = 0
    w = tip - c
    b = float(r_s @ w)
    disc = b * b - float(w @ w) + reach * reach
    if disc < 0.0:
        return ray
    cands = [c + s * r_s for s in (b - math.sqrt(disc), b + math.sqrt(disc)) if s > 0.0]
    if not cands:
        return ray
    shoulder = min(cands, key=lambda p: float(np.linalg.norm(p - ray.arm_world)))
    v = tip - shoulder
    v = v / math.sqrt(float(v @ v))
    elbow = (None if ray.elbow_world is None
             else ray.elbow_world + (shoulder - ray.arm_world))
    return replace(ray, arm_world=shoulder, direction_world=v,
                   cursor_desk=desk_cursor(tip, v, desk_z), elbow_world=elbow)
