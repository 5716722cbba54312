"""The body model checked against the side view's arm.

Stage: pointing, 3D with one image look-up (issue 16). The side camera sees the whole arm,
the shoulder included (its left border lies behind it), so the body model's shoulder and
the middle of its upper arm (:func:`pwb.pointing.upper_arm.shoulder_point`,
``PointingRay.elbow_world``) must project onto the side view's arm: its change image above
``side_level`` (the elbow and the forearm are not checked: a model elbow a little off a
thin forearm's image is common on good rays). A model arm off it was built on an upper-arm axis
that was not the upper arm's (the shadow's straight stretch was the forearm's, the upper
arm's shadow falling off the desk; or the side camera's and the light's planes were nearly
parallel), and :func:`pwb.pointing.tracker.pair_rays` anchors that ray on the upper-arm
point instead.

Where no shoulder model was kept on an arm that the side view shows bent,
:func:`elbow_ray` places it from the elbow: the end of the upper arm's straight stretch in
the side view, on the side ray through it ``forearm_hand_m`` from the pointing tip (one of
the ray's two points on that sphere: the one whose forearm casts the arm's shadow), the
shoulder ``upper_arm_m`` behind it through the upper-arm point.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from pwb.config import POINTING, Pointing
from pwb.pointing.border import bilinear
from pwb.pointing.kernels import limb_edges
from pwb.pointing.projection import camera_center, camera_rays, project_points
from pwb.pointing.ray import PointingRay, desk_cursor
from pwb.pointing.triangulation import shadow_of
from pwb.types import CameraModel


def on_side_arm(change: np.ndarray | None, side_model: CameraModel, pts_world: np.ndarray,
                params: Pointing = POINTING) -> bool:
    """Whether all (N, 3) points project onto the side view's arm (``change`` above
    ``side_level``); True without a change image."""
    if change is None:
        return True
    uv = project_points(side_model, np.asarray(pts_world, np.float64).reshape(-1, 3))
    h, w = change.shape
    # (the few points as Python floats: the same comparisons as numpy's on the array)
    if not all(0 <= u <= w - 1 and 0 <= v <= h - 1 for u, v in uv.tolist()):
        return False
    level = params.side_level
    return all(x > level for x in bilinear(change, uv).tolist())


def on_shadow(change: np.ndarray | None, under_model: CameraModel, light_world: np.ndarray,
              pts_world: np.ndarray, *, desk_z: float = 0.0, params: Pointing = POINTING
              ) -> bool:
    """Whether the shadows of the (N, 3) points that fall inside the under camera's image
    lie on the arm's shadow (``change`` above ``1 - shadow_level``); points whose shadow
    leaves the image are not checked, and with none inside (or no change image) False."""
    if change is None:
        return False
    uv = project_points(under_model, shadow_of(np.asarray(pts_world, np.float64).reshape(-1, 3),
                                               light_world, desk_z))
    h, w = change.shape
    inside = (uv[:, 0] >= 1) & (uv[:, 0] <= w - 2) & (uv[:, 1] >= 1) & (uv[:, 1] <= h - 2)
    if not inside.any():
        return False
    return bool(np.all(bilinear(change, uv[inside]) > 1.0 - params.shadow_level))


def elbow_ray(ray: PointingRay, side_arm, side_change: np.ndarray | None,
              shadow_change: np.ndarray | None, side_model: CameraModel,
              under_model: CameraModel, light_world: np.ndarray, *, desk_z: float = 0.0,
              params: Pointing = POINTING) -> PointingRay | None:
    """A bent arm's ray from the body model's shoulder placed through its elbow.

    Parameters
    ----------
    ray : PointingRay
        An ok ray anchored on the upper-arm point (``arm_source`` ``"shadow_origin"``).
    side_arm : SideArm
        Its side view, with the upper arm's edges (``axis_dir_img``) at the crossing.
    side_change, shadow_change : (H, W) float32 or None
        The two views' change images.

    Returns
    -------
    PointingRay or None
        ``arm_source == "elbow_model"``, the shoulder as ``arm_world`` and the elbow as
        ``elbow_world``; None where the stretch's end is not found, or not exactly one of
        the two elbows on its side ray has a forearm that casts the shadow, a shoulder and
        upper arm on the side view's arm, the upper-arm point within the upper arm's
        length of it but at least ``elbow_min_baseline_m`` from it, and a bend of at least
        ``elbow_min_bend``.
    """
    if side_change is None or side_arm.axis_dir_img is None or side_arm.crossing_img is None:
        return None
    start = np.asarray(side_arm.crossing_img, np.float64)
    d = np.asarray(side_arm.axis_dir_img, np.float64)
    if d @ (np.asarray(side_arm.tip_img, np.float64) - start) < 0:
        d = -d
    edges = limb_edges(side_change, start, d, params.side_level,
                       t_range=(0.0, params.elbow_search_px), half_width_px=20.0)
    if edges is None:
        return None
    elbow_img = 0.5 * (edges[0][-1] + edges[1][-1])
    c = camera_center(side_model)
    r = camera_rays(side_model, elbow_img[None])[0]
    tip, arm = ray.fingertip_world, ray.arm_world
    w = tip - c
    b = float(r @ w)
    disc = b * b - float(w @ w) + params.forearm_hand_m ** 2
    if disc <= 0:
        return None
    found = []
    for s in (b - math.sqrt(disc), b + math.sqrt(disc)):
        elbow = c + s * r
        u = elbow - arm
        n = float(np.linalg.norm(u))
        if s <= 0 or not params.elbow_min_baseline_m <= n <= params.upper_arm_m + 0.05:
            continue
        shoulder = elbow - params.upper_arm_m * u / n
        f = tip - elbow
        if float(u @ f) > n * float(np.linalg.norm(f)) * math.cos(params.elbow_min_bend):
            continue  # (nearly) straight: the upper-arm point's line is the arm's
        fore = elbow + np.outer((0.25, 0.5, 0.75), tip - elbow)
        if (on_shadow(shadow_change, under_model, light_world, fore, desk_z=desk_z,
                      params=params)
                and on_side_arm(side_change, side_model,
                                np.stack([shoulder, 0.5 * (shoulder + elbow)]), params)):
            found.append((shoulder, elbow))
    if len(found) != 1:
        return None
    shoulder, elbow = found[0]
    v = tip - shoulder
    v /= np.linalg.norm(v)
    return replace(ray, arm_world=shoulder, direction_world=v,
                   cursor_desk=desk_cursor(tip, v, desk_z), arm_source="elbow_model",
                   elbow_world=elbow)
