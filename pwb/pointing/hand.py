"""A wide hand's 3D tip: on the light's ray through its shadow's tip; a fist's joint.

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
of the side camera and above the glass; the plane's cut otherwise. That point
(:func:`light_ray_point`) also places the probes that tell a fist from a flat hand
(:func:`pwb.pointing.one_arm.fist_front`).

A fist's pointing tip lies below the knuckles the views meet on (:func:`fist_ray`): the
side view's lower front corner, at the depth of the light's ray through the front's centre
moved down by the fist's height, the last stretch of it turned by the fist's roll
(:mod:`pwb.pointing.fist`); where the corner's cut by the shadow plane is refused, that
moved line's point nearest the corner's ray. The middle finger, whose joint that is, lies
beside the fist's middle toward the thumb (``fist_middle_offset_m``; the hand's side is the
user setting ``right_handed``: a fist shows its thumb in neither view). Where the upper
front corner (the knuckles' top) is found too, the joint below it on the light's line is a
second estimate, and the tip is the two's mean (``fist_top_weight``): a curled thumb or a
rolled finger below the joint pulls the lower corner down and back, nothing lies above
the knuckles.
"""

from __future__ import annotations

import math

import numpy as np

from pwb.config import POINTING, Pointing
from pwb.pointing.fist import hand_frame
from pwb.pointing.observations import ShadowArm, SideArm, evolve
from pwb.pointing.projection import camera_center, camera_rays
from pwb.pointing.ray import PointingRay, desk_cursor
from pwb.pointing.triangulation import tip_on_light_ray
from pwb.pointing.upper_arm import shoulder_point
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
    return tip_moved(ray, light_ray_point(arm, side_arm, side_model, light_world,
                                          desk_z=desk_z, params=params), desk_z=desk_z)


def tip_moved(ray: PointingRay, p: np.ndarray | None, *, desk_z: float = 0.0,
              anchors: tuple[str, ...] = ("shadow_origin", "side_origin")) -> PointingRay:
    """:func:`light_ray_tip` with its point ``p`` already found
    (:func:`light_ray_point`; None: ``ray`` itself); only for rays whose ``arm_source``
    is one of ``anchors`` (a body model's shoulder was placed from the old tip: a
    centimetre or two moves it by less than the model's own error, so a flat hand's
    middle finger moves it too, :func:`pwb.pointing.one_arm.arm_ray`)."""
    if p is None or not ray.ok or ray.arm_source not in anchors:
        return ray
    v = p - ray.arm_world
    v /= np.linalg.norm(v)
    return evolve(ray, fingertip_world=p, direction_world=v,
                   cursor_desk=desk_cursor(p, v, desk_z), tip_mismatch_m=0.0)


def light_ray_point(arm: ShadowArm, side_arm: SideArm, side_model: CameraModel,
                    light_world: np.ndarray, *, desk_z: float = 0.0,
                    params: Pointing = POINTING) -> np.ndarray | None:
    """(3,) world point of the light's ray through the shadow's tip nearest the side ray
    through the side tip (:func:`light_ray_tip`'s tip), or None where they cross too
    flatly, pass farther apart than ``wide_tip_gap_m``, or it lies behind the side camera
    or below the glass."""
    c = camera_center(side_model)
    d = camera_rays(side_model, np.asarray(side_arm.tip_img, np.float64)[None])[0]
    p = tip_on_light_ray(np.asarray(light_world, np.float64),
                         np.asarray(arm.tip_desk, np.float64), c, d, params,
                         max_gap_m=params.wide_tip_gap_m)
    if p is None or float((p - c) @ d) <= 0 or p[2] < desk_z:
        return None
    return p


def fist_ray(ray: PointingRay, front_img: np.ndarray, side_model: CameraModel,
             plane: tuple[np.ndarray, float], *, desk_z: float = 0.0,
             params: Pointing = POINTING, light_world: np.ndarray | None = None,
             centre_desk: np.ndarray | None = None, roll: float = 0.0
             ) -> PointingRay | None:
    """A fist's ray: its pointing tip and the ray to it from the body model's shoulder.

    The views' common point of a fist is its top front (the knuckles: the light's ray
    through the shadow's tip grazes them), ``ray.fingertip_world`` as
    :func:`~pwb.pointing.triangulation.triangulate` found it; the pointing tip, the front
    of the curled middle finger's middle joint, lies ``fist_height_m`` below it on the
    fist's front face. Its side image is the face's lower corner (``front_img``,
    :func:`pwb.pointing.limb.fist_corner`), whose side ray gives the tip up to its depth.

    The depth is the hand model's: the light's ray through the shadow's front centre
    (``centre_desk``) grazes the fist's top centre; moved down by ``fist_height_m`` along
    the hand's up (the world's up made square to the hand's axis, the forearm's: from the
    elbow, or the shoulder of a straight arm, through the knuckles; a palm-down fist) it
    passes through the joint, and the tip is the point of the corner's side ray nearest
    that line. A fist rolled by ``roll`` about its axis (:func:`pwb.pointing.fist.fist_roll`,
    from its shadow's front) has its joint swung across the hand about its cross-section's
    centre, ``fist_roll_pivot_m`` above the joint: the drop is turned by the roll over that
    last stretch. The light's line holds the fist's middle; the middle finger lies
    ``fist_middle_offset_m`` from it toward the thumb (a right hand's, ``right_handed``:
    against the rolled hand's right), and the drop moves it there. The corner's ray is
    first cut by the shadow ``plane`` (``(normal, offset)`` of
    :func:`pwb.pointing.triangulation.shadow_plane`), which tells whether the corner is a
    fist's front at all (too oblique a cut: the side camera sees the face on;
    nearer or farther from the knuckles than a fist is tall: another edge); that cut is
    the tip where no light line is given, or the lines cross at less than
    ``min_line_angle`` or miss each other by more than ``wide_tip_gap_m``. Where the cut
    is refused as too oblique (an arm pointing toward the side camera, which sees the
    front face on), behind the camera or farther than a fist is tall, the light's line
    still holds the joint: the tip is that line's point nearest the corner's ray (the two
    cross nearly square there), kept when it lies within the fist's reach of the
    knuckles (``fist_min_shift_m`` to ``fist_max_shift_m``). The plane holds
    the fist's top centre but, unless the light lies straight behind the arm, not the
    point 6 cm below it: its cut was up to 3 cm off across the hand (``docs/pointing.md``).

    ``front_img`` (2, 2) holds the upper front corner too (``[lower, upper]``,
    :func:`pwb.pointing.one_arm.fist_front`): the light's line through the front centre
    grazes the knuckles' top, the top of that corner's rounding, so that line's point
    nearest the upper corner's side ray, moved down by the same drop and forward by the
    joint's front beyond the knuckles (``finger_radius_m + fist_knuckle_lean_m``), is a
    second joint; kept within ``fist_min_shift_m`` to ``fist_max_shift_m`` of the
    knuckles, the tip is ``fist_top_weight`` of the way from the first to it (the lower
    corner slides below the joint where a curled thumb or a rolled finger hangs there).

    The tip is off the upper arm's axis by those centimetres, so the ray's anchor is the
    shoulder itself: for a straight arm on the line from the upper-arm point through the
    knuckles, ``upper_arm_m + forearm_fist_m`` from the knuckles; for a bent arm
    (``ray.elbow_world`` set) the body model's, with the elbow ``forearm_fist_m`` from the
    knuckles.

    Parameters
    ----------
    front_img : (2,) or (2, 2) float
        The lower front corner (side image px), or ``[lower, upper]``.
    light_world, centre_desk : (3,) float or None
        The gesture light and the shadow's front centre (world m); None: the plane's cut.
    roll : float
        The fist's roll about its axis (rad, > 0: its up turned toward its right); 0: a
        palm-down fist.

    Returns
    -------
    PointingRay or None
        None when the corner's cut lies closer than ``fist_min_shift_m`` to the knuckles
        (a finger's end: not a fist), or the cut is refused (too oblique, behind the
        camera, farther than ``fist_max_shift_m``) and the light's line gives no joint
        either.
    """
    top = ray.fingertip_world
    corners = np.asarray(front_img, np.float64)
    knuckles_img = corners[1] if corners.ndim == 2 else None
    c = camera_center(side_model)
    d = camera_rays(side_model, (corners[0] if corners.ndim == 2 else corners)[None])[0]
    n, off = plane
    nd = float(n @ d)
    tip = None
    shift = 0.0
    if abs(nd) >= math.sin(params.min_ray_plane_angle):
        s = (off - float(n @ c)) / nd
        if s > 0:
            tip = c + s * d
            shift = float(np.linalg.norm(tip - top))
    if tip is not None and shift < params.fist_min_shift_m:
        return None  # the corner is no fist's lower front (a finger's end)
    if tip is not None and shift > params.fist_max_shift_m:
        tip = None  # another edge, or a cut that slid along the arm
    # the knuckles' top to the joint, shared by both of the light line's estimates
    drop = (_joint_drop(ray, top, roll, params)
            if light_world is not None and centre_desk is not None else None)
    on_line = _joint_on_light_line(c, d, light_world, centre_desk, drop, params)
    if tip is None:
        # the side camera sees the front face on (its ray nearly in the plane) or the cut
        # slid off: the joint is the moved light line's point nearest the corner's ray
        if on_line is None or float((on_line - c) @ d) <= 0 or not (
                params.fist_min_shift_m <= float(np.linalg.norm(on_line - top))
                <= params.fist_max_shift_m):
            return None
        tip = on_line
    elif on_line is not None:
        # the depth from the hand model, where the plane's cut carries the fist's height
        # across the hand wherever the plane is not vertical
        moved = c + max(float((on_line - c) @ d), 0.0) * d  # on the corner's ray
        if (params.fist_min_shift_m <= float(np.linalg.norm(moved - top))
                <= params.fist_max_shift_m):
            tip = moved
    if knuckles_img is not None:
        # the joint found a second way, from the upper corner (no thumb or rolled finger
        # lies above the knuckles): the two estimates err apart, each by about as much
        from_top = _joint_below_knuckles(c, knuckles_img, side_model, light_world,
                                         centre_desk, drop, params)
        if from_top is not None and (params.fist_min_shift_m
                                     <= float(np.linalg.norm(from_top - top))
                                     <= params.fist_max_shift_m):
            w = params.fist_top_weight
            tip = (1.0 - w) * tip + w * from_top
    shoulder, elbow = ray.arm_world, ray.elbow_world
    if elbow is not None:  # a bent arm: the model's shoulder, the elbow nearer the knuckles
        u = (elbow - shoulder) / np.linalg.norm(elbow - shoulder)
        moved = shoulder_point(shoulder, u, top, params=params, forearm_m=params.forearm_fist_m)
        if moved is not None:
            shoulder, elbow = moved, moved + params.upper_arm_m * u
    else:
        u = top - shoulder
        u /= max(np.linalg.norm(u), 1e-12)
        shoulder = top - (params.upper_arm_m + params.forearm_fist_m) * u
    direction = tip - shoulder
    direction /= np.linalg.norm(direction)
    return evolve(ray, fingertip_world=tip, arm_world=shoulder, direction_world=direction,
                   cursor_desk=desk_cursor(tip, direction, desk_z),
                   arm_source="shoulder_model", elbow_world=elbow)


def _joint_on_light_line(c: np.ndarray, d: np.ndarray, light_world, centre_desk,
                         drop: tuple[np.ndarray, np.ndarray] | None, params: Pointing
                         ) -> np.ndarray | None:
    """The point of the light's line through the shadow's front centre, moved from the
    knuckles' top down to the joint by ``drop`` (:func:`_joint_drop`), nearest the
    corner's side ray ``c + s d``; None without a light line or a drop, or where the
    lines cross too flatly or miss each other by more than ``wide_tip_gap_m``."""
    if light_world is None or centre_desk is None or drop is None:
        return None
    L = np.asarray(light_world, np.float64)
    return tip_on_light_ray(L - drop[0], np.asarray(centre_desk, np.float64) - drop[0], c, d,
                            params, max_gap_m=params.wide_tip_gap_m)


def _joint_below_knuckles(c: np.ndarray, knuckles_img: np.ndarray, side_model: CameraModel,
                          light_world, centre_desk, drop: tuple[np.ndarray, np.ndarray] | None,
                          params: Pointing) -> np.ndarray | None:
    """The joint from the fist's upper front corner: the point of the light's line through
    the shadow's front centre (it grazes the knuckles' top) nearest that corner's side
    ray, moved down to the joint by ``drop`` (:func:`_joint_drop`) and forward by the
    joint's front beyond the knuckles' top (``finger_radius_m`` plus
    ``fist_knuckle_lean_m``); None without a light line or a drop, where the lines cross
    too flatly or miss each other, or the point lies behind the side camera."""
    if light_world is None or centre_desk is None or drop is None:
        return None
    d = camera_rays(side_model, np.asarray(knuckles_img, np.float64)[None])[0]
    p = tip_on_light_ray(np.asarray(light_world, np.float64),
                         np.asarray(centre_desk, np.float64), c, d, params,
                         max_gap_m=params.wide_tip_gap_m)
    if p is None or float((p - c) @ d) <= 0:
        return None
    return p - drop[0] + (params.finger_radius_m + params.fist_knuckle_lean_m) * drop[1]


def _joint_drop(ray: PointingRay, top: np.ndarray, roll: float, params: Pointing
                ) -> tuple[np.ndarray, np.ndarray] | None:
    """``(drop, axis)``: (3,) world vector from the knuckles' top to the joint (the fist's
    height down the hand's up, swung by its ``roll``, moved to the middle finger;
    :func:`fist_ray`) and the hand's (3,) unit axis; None where the axis is vertical."""
    base = ray.elbow_world if ray.elbow_world is not None else ray.arm_world
    frame = hand_frame(top, base)
    if frame is None:
        return None
    axis, up, right = frame
    # rolled by ``roll`` the joint swings about the cross-section's centre,
    # fist_roll_pivot_m above it (the top's grazing point stays over that centre)
    rolled = math.cos(roll) * up + math.sin(roll) * right
    drop = params.fist_height_m * up + params.fist_roll_pivot_m * (rolled - up)
    # the middle finger lies fist_middle_offset_m from the fist's middle toward the thumb
    # (a right hand's: on the left, against the rolled hand's right)
    side = params.fist_middle_offset_m if params.right_handed else -params.fist_middle_offset_m
    return drop + side * (math.cos(roll) * right - math.sin(roll) * up), axis
