"""A wide hand's 3D tip on the light's ray through its shadow's tip.

Stage: pointing, 3D (issue 16, point 3). For a flat hand or a fist (``ShadowArm.wide_hand``)
the shadow's tip is the hand modelled (:func:`pwb.pointing.limb.far_end_hand`: the middle
finger's end, the front's centre), while the side view's tip is the silhouette's extreme
near the image of the light's ray through it, which may be another finger's end, up to half
the hand's width (4 cm) beside it. Cut by the shadow plane (the paper's triangulation), the
side ray carries that offset along the plane wherever it meets the plane obliquely (an arm
pointing toward or away from the side camera): centimetres along the arm. The light's ray
through the shadow's tip grazes the modelled point itself; the fingers of a flat hand (and
a fist's front) lie at one height across the hand, so the point of that ray nearest the side
ray is the modelled tip, at the side view's height, whatever finger the side view saw
(:func:`light_ray_tip`: :func:`pwb.pointing.triangulation.tip_on_light_ray`, the point the
triangulation takes for its own oblique cuts). Kept where the two rays cross at
``min_line_angle`` or more and pass within ``wide_tip_gap_m`` (half a hand's width), in front
of the side camera and above the glass; the plane's cut otherwise.
"""

from __future__ import annotations

import numpy as np

from pwb.config import POINTING, Pointing
from pwb.pointing.observations import ShadowArm, SideArm, evolve
from pwb.pointing.projection import camera_center, camera_rays
from pwb.pointing.ray import PointingRay, desk_cursor
from pwb.pointing.triangulation import tip_on_light_ray
from pwb.types import CameraModel


def light_ray_tip(ray: PointingRay, arm: ShadowArm, side_arm: SideArm,
                  side_model: CameraModel, light_world: np.ndarray, *, desk_z: float = 0.0,
                  params: Pointing = POINTING) -> PointingRay:
    """``ray`` with its tip moved to the point of the light's ray through the shadow's tip
    nearest the side ray through the side tip (module header), its direction and cursor
    from its anchor to that tip; ``ray`` itself where the rays cross too flatly or pass
    too far apart, or the anchor is a body model's (its shoulder was placed from the old
    tip)."""
    if not ray.ok or ray.arm_source not in ("shadow_origin", "side_origin"):
        return ray
    c = camera_center(side_model)
    d = camera_rays(side_model, np.asarray(side_arm.tip_img, np.float64)[None])[0]
    p = tip_on_light_ray(np.asarray(light_world, np.float64),
                         np.asarray(arm.tip_desk, np.float64), c, d, params,
                         max_gap_m=params.wide_tip_gap_m)
    if p is None or float((p - c) @ d) <= 0 or p[2] < desk_z:
        return ray
    v = p - ray.arm_world
    v /= np.linalg.norm(v)
    return evolve(ray, fingertip_world=p, direction_world=v,
                   cursor_desk=desk_cursor(p, v, desk_z), tip_mismatch_m=0.0)
