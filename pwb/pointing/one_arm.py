"""One shadow arm and its side view to one ray: triangulation and the models.

Stage: pointing, 3D with look-ups in the views' change images (issue 16). The body of
:func:`pwb.pointing.tracker.pair_rays` for one arm, in the order the pointing model
(``docs/pointing.md``) asks:

- :func:`~pwb.pointing.triangulation.triangulate` of the shadow's origin and tip with the
  side view, with the body model's shoulder where the side view shows a bend, kept only
  where the model's arm lies on the side view's arm (:func:`pwb.pointing.body.on_side_arm`);
  where the side view shows a bend but no shoulder model is kept, the elbow model's
  (:func:`pwb.pointing.body.elbow_ray`: the shoulder through the side view's elbow);
  where the anchor lies on the forearm (the upper arm's shadow off the desk), before
  that, the shoulder measured in the side view
  (:func:`pwb.pointing.shoulder.side_shoulder_ray`; no elbow model on such an anchor);
  a body model's shoulder moved onto the side view's shoulder image, and where neither
  body model fits, the shoulder on that image's side ray
  (:mod:`pwb.pointing.seen_shoulder`), or, where that image is not found from the
  crossing, the forearm-side search's (``side_shoulder_ray(..., on_forearm=False)``);
  the tip of such an arm on its shadow tip's light ray where the plane's cut lands more
  than ``finger_light_tip_m`` off the shadow's tip;
- a wide hand (a flat hand or a fist): its tip on the light's ray through the shadow's tip
  (:func:`pwb.pointing.hand.light_ray_tip`; the shadow's tip is the middle fingertip,
  :func:`pwb.pointing.limb.far_end_tips`); where the shadow behind it is a wrist
  (:func:`fist_front`, probed behind that light-ray point) a fist: the ray redone from its
  front's centre and its pointing tip at the front's lower corner
  (:func:`~pwb.pointing.hand.fist_ray`, the joint swung by the fist's roll that its
  shadow's front shows, :func:`pwb.pointing.fist.fist_roll`; its shoulder on the side
  view's shoulder image where the top's side ray grazes the shadow plane,
  :func:`pwb.pointing.seen_shoulder.grazing_shoulder_ray`); where the centre's ray
  fails or is no fist from there (probed behind its tip, and again behind its light-ray
  point), the wide hand's answer.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from pwb.config import POINTING, Pointing
from pwb.pointing.body import elbow_ray, on_side_arm
from pwb.pointing.change_buffer import cached_table
from pwb.pointing.finger import finger_axis_tip
from pwb.pointing.fist import fist_roll
from pwb.pointing.hand import fist_ray, light_ray_point, tip_moved
from pwb.pointing.hand_kernels import fist_corner, hand_width
from pwb.pointing.observations import ShadowObservation, SideObservation, evolve
from pwb.pointing.projection import project_points
from pwb.pointing.ray import PointingRay
from pwb.pointing.seen_shoulder import (
    grazing_shoulder_ray,
    side_line_shoulder_ray,
    snapped_shoulder_ray,
)
from pwb.pointing.shadow_view import shadow_axis_edges
from pwb.pointing.shoulder import flexion, forearm_only, side_shoulder_ray
from pwb.pointing.side_view import image_bend
from pwb.pointing.triangulation import shadow_of, shadow_plane, triangulate
from pwb.types import CameraModel


def arm_ray(shadow: ShadowObservation, i: int, side_arm, side: SideObservation,
            side_model: CameraModel, light_world: np.ndarray, *, desk_z: float = 0.0,
            timestamp: float = 0.0, params: Pointing = POINTING,
            under_model: CameraModel | None = None) -> PointingRay:
    """The ray of shadow arm ``i`` seen as ``side_arm`` (a
    :class:`~pwb.pointing.observations.SideArm`) in the side view: the body of
    :func:`pwb.pointing.tracker.pair_rays` for one arm (triangulation, the body model
    checked on the side view, the hand model: a flat hand's tip on its shadow tip's light
    ray, :func:`pwb.pointing.hand.light_ray_tip`; a fist's front)."""
    arm = shadow.arms[i]
    if not arm.wide_hand:
        return _body_ray(shadow, i, arm, side_arm, side, side_model, light_world,
                         desk_z=desk_z, timestamp=timestamp, params=params,
                         under_model=under_model)
    # a wide hand: a fist (the shadow behind it is a wrist, fist_front), whose pointing
    # tip is its front's lower corner, from its front's centre (fist_ray); else a flat
    # hand, its middle fingertip (the shadow's tip) on that tip's light ray
    flat = _body_ray(shadow, i, arm, side_arm, side, side_model, light_world,
                     desk_z=desk_z, timestamp=timestamp, params=params, under_model=under_model)
    centre = (evolve(arm, tip_desk=arm.centre_desk) if arm.centre_desk is not None
              else arm)
    # the shadow's tip is the hand modelled where its far end was found (a flat hand's
    # middle fingertip); the front's centre or the extreme point otherwise
    modelled = arm.far_end
    if not flat.ok and centre is not arm:
        flat = _body_ray(shadow, i, centre, side_arm, side, side_model,
                                 light_world, desk_z=desk_z, timestamp=timestamp,
                                 params=params, under_model=under_model)
        arm, modelled = centre, False
    if not flat.ok:
        return flat
    # on the light's ray where the shadow's tip is the hand modelled (a far end found;
    # where it is the extreme point, a pointing finger's tip, the plane's cut stays)
    # (that point also places the fist's wrist probes: fist_front)
    probe = (light_ray_point(arm, side_arm, side_model, light_world, desk_z=desk_z,
                             params=params) if modelled else None)

    def not_fist() -> PointingRay:
        if not modelled:
            return flat
        # a flat hand whose thumb is seen: its tip on the light's ray through its middle
        # finger's end (pwb.pointing.flat_hand), at the side view's depth
        off = arm.middle_offset_desk
        tip = (light_ray_point(evolve(arm, tip_desk=arm.tip_desk + off), side_arm,
                               side_model, light_world, desk_z=desk_z, params=params)
               if off is not None else None)
        if tip is None:
            return tip_moved(flat, probe, desk_z=desk_z)
        return tip_moved(flat, tip, desk_z=desk_z, anchors=_MIDDLE_ANCHORS)

    if under_model is None or fist_front(flat, shadow, side, under_model, side_model,
                                         light_world, desk_z=desk_z, params=params,
                                         probe_tip=probe) is None:
        return not_fist()
    # a fist: the ray from its front's centre, as the fist model asks
    ray = flat if centre is arm else _body_ray(
        shadow, i, centre, side_arm, side, side_model, light_world, desk_z=desk_z,
        timestamp=timestamp, params=params, under_model=under_model)
    if not ray.ok:  # the front's centre's ray fails where the extreme point's did not
        return not_fist()
    front = fist_front(ray, shadow, side, under_model, side_model, light_world,
                       desk_z=desk_z, params=params)
    retried = False
    if front is None and centre is not arm:
        # probed behind the centre's ray's tip, the probes may have fallen on the hand
        # where that tip slid along the arm (the shadow plane's cut of an arm pointing
        # toward the side camera): probed again behind the centre's light-ray point
        # (light_ray_point), and then kept only where the fist model holds
        p2 = light_ray_point(centre, side_arm, side_model, light_world, desk_z=desk_z,
                             params=params)
        if p2 is not None:
            front = fist_front(ray, shadow, side, under_model, side_model, light_world,
                               desk_z=desk_z, params=params, probe_tip=p2)
            retried = True
    if front is None:  # not a fist seen from its front's centre (a pointing finger's
        return not_fist()  # extreme point ahead of the centre: the probes on its hand)
    # its roll about its axis from the slant of its shadow's front (pwb.pointing.fist)
    roll = fist_roll(shadow.change, under_model, ray.fingertip_world,
                     ray.elbow_world if ray.elbow_world is not None else ray.arm_world,
                     centre.tip_desk, light_world, desk_z=desk_z, params=params)
    fist = fist_ray(ray, front, side_model,
                    shadow_plane(light_world, centre.origin_desk, centre.tip_desk),
                    desk_z=desk_z, params=params, light_world=light_world,
                    centre_desk=centre.tip_desk, roll=roll)
    if fist is None:
        return not_fist() if retried else ray
    if len(shadow.arms) == 1 and not retried:
        # its shoulder where the top's side ray grazed the shadow plane: on the side view's
        # shoulder image, at the fist's reach from the tip (pwb.pointing.seen_shoulder; one
        # arm: two users' merged side views put that image on the other's outline; not a
        # hand told a fist by the retried probe alone, where pointing hands whose shadow
        # looks wide pass, whose reach is a pointing arm's, 8-10 cm longer)
        fist = grazing_shoulder_ray(fist, side_arm, side.regions.change, side_model,
                                    desk_z=desk_z, params=params,
                                    change_box=side.regions.change_box)
    return fist


#: Rays whose tip a flat hand's middle finger moves: a body model's shoulder too.
_MIDDLE_ANCHORS = ("shadow_origin", "side_origin", "shoulder_model", "elbow_model")


def _body_ray(shadow: ShadowObservation, i: int, arm, side_arm, side: SideObservation,
              side_model: CameraModel, light_world: np.ndarray, *, desk_z: float,
              timestamp: float, params: Pointing, under_model: CameraModel | None
              ) -> PointingRay:
    """:func:`~pwb.pointing.triangulation.triangulate` of ``arm`` (shadow arm ``i``, its
    tip possibly replaced) with the body model where the side view shows a bend, kept only
    where the model's arm lies on the side view's."""
    shadow_axis = None
    side_arm0 = side_arm
    # measured only where the side view shows a bend (a straight arm's wrist turns
    # its hand, not its upper arm: it stays below the threshold)
    if under_model is not None and image_bend(side_arm) > params.axis_max_bend:
        shadow_axis = shadow_axis_edges(shadow, i, under_model, desk_z=desk_z,
                                        params=params)
        if not arm.wide_hand and side.regions.change is not None:
            # the pointing tip is the end of the finger's axis, which a bent arm's finger
            # turns from the direction to the upper arm (finger_axis_tip)
            tip_img = finger_axis_tip(side.regions.change, side_arm.tip_img,
                                      side_arm.crossing_img if side_arm.crossing_img
                                      is not None else side_arm.origin_img, params)
            if tip_img is not None:
                side_arm = evolve(side_arm, tip_img=tip_img)
    # a wide hand's tip in the shadow (its far end modelled) and in the side view (its
    # extreme there) may be points of the hand up to half its width apart
    p_arm = _wide_params(params) if arm.wide_hand else params
    ray = triangulate(arm.origin_desk, arm.tip_desk, side_arm, side_model, light_world,
                      desk_z=desk_z, timestamp=timestamp, params=p_arm,
                      shadow_axis=shadow_axis)
    if not ray.ok and side_arm is not side_arm0:
        # refused with the finger's axis tip (a cut at the plane's conditioning limit):
        # the tip the side view found first
        side_arm = side_arm0
        ray = triangulate(arm.origin_desk, arm.tip_desk, side_arm, side_model, light_world,
                          desk_z=desk_z, timestamp=timestamp, params=p_arm,
                          shadow_axis=shadow_axis)
    light_tip = None
    if (ray.ok and shadow_axis is not None and not arm.wide_hand and len(shadow.arms) == 1
            and ray.tip_mismatch_m > params.finger_light_tip_m):
        # a single pointing hand the side view shows bent, whose plane's cut lands off the
        # shadow's tip: its tip on the shadow tip's light ray (finger_light_tip_m), kept
        # where a body model's arm is bent (a straight arm whose side view looks bent:
        # its shoulder model, placed from the old tip, was nearer its line; session 10)
        moved = triangulate(arm.origin_desk, arm.tip_desk, side_arm, side_model,
                            light_world, desk_z=desk_z, timestamp=timestamp, params=p_arm,
                            shadow_axis=shadow_axis, light_tip_m=params.finger_light_tip_m)
        if moved.ok and (moved.elbow_world is None or flexion(
                moved.arm_world, moved.elbow_world, moved.fingertip_world)
                >= params.shoulder_min_bend):
            ray, light_tip = moved, params.finger_light_tip_m
    if (ray.ok and ray.elbow_world is not None
            and not on_side_arm(side.regions.change, side_model, model_arm(ray), params)):
        # the body model's shoulder is off the side view's arm: the upper arm's axis
        # was not the upper arm's (its shadow off the desk, the two planes nearly
        # parallel): the upper-arm point anchors the ray instead
        ray = triangulate(arm.origin_desk, arm.tip_desk, side_arm, side_model,
                          light_world, desk_z=desk_z, timestamp=timestamp,
                          params=p_arm, light_tip_m=light_tip)
    # the side view's change is 0 outside this box (its profiles there are skipped)
    box = side.regions.change_box
    if (ray.ok and ray.arm_source == "shoulder_model" and not arm.wide_hand
            and len(shadow.arms) == 1):
        # the body model's shoulder across the side camera's line of sight: where the
        # side view shows it (pwb.pointing.seen_shoulder.snapped_shoulder_ray)
        return snapped_shoulder_ray(ray, side_arm, side.regions.change, side_model,
                                    desk_z=desk_z, params=params, change_box=box)
    on_forearm = forearm_only(ray, params)
    if (ray.ok and ray.arm_source == "shadow_origin" and not arm.wide_hand
            and len(shadow.arms) == 1 and on_forearm):
        # the anchor lies on the forearm (its shadow alone on the desk): the shoulder
        # from the side view's upper arm (pwb.pointing.shoulder)
        shoulder = side_shoulder_ray(ray, side_arm, side.regions.change, side_model,
                                     desk_z=desk_z, params=params, light_world=light_world,
                                     change_box=box)
        if shoulder is not None:
            return shoulder
    if (ray.ok and ray.arm_source == "shadow_origin" and shadow_axis is not None
            and not arm.wide_hand and len(shadow.arms) == 1 and not on_forearm):
        # (not where the anchor lies on the forearm: the elbow model's upper arm runs from
        # the upper-arm point to the elbow, and a forearm's point gives it the forearm's
        # direction; development seeds: 3.5 -> 15.5, 4.4 -> 22.8, 6.1 -> 16.5 degrees)
        # bent in the side view, but no shoulder model kept: the elbow model's (one user:
        # where the side view merges two, its straight stretch may run into the other's)
        elbow = elbow_ray(ray, side_arm, side.regions.change, shadow.change, side_model,
                          under_model, light_world, desk_z=desk_z, params=params)
        if elbow is not None:
            # its shoulder, too, where the side view shows it
            ray = snapped_shoulder_ray(elbow, side_arm, side.regions.change, side_model,
                                       desk_z=desk_z, params=params, change_box=box)
        else:
            # no body model fits: the shoulder on the side view's shoulder ray, where it
            # passes the line from the tip through the upper-arm point
            line = side_line_shoulder_ray(ray, side_arm, side.regions.change, side_model,
                                          desk_z=desk_z, params=params, change_box=box)
            if line is None and params.shoulder_line_elbow_m > 0.0:
                # nor that: the shoulder searched from the forearm's side, as for an anchor
                # on the forearm (pwb.pointing.shoulder; session 10)
                line = side_shoulder_ray(ray, side_arm, side.regions.change, side_model,
                                         desk_z=desk_z, params=params,
                                         light_world=light_world, change_box=box,
                                         on_forearm=False)
            if line is not None:
                ray = line
    return ray


def _wide_params(params: Pointing) -> Pointing:
    """``params`` with ``max_tip_mismatch_m = wide_tip_mismatch_m`` (a wide hand's), made
    once per ``params`` (``dataclasses.replace`` of the whole configuration costs more
    than the triangulation)."""
    return cached_table(params, "wide_params", lambda: replace(
        params, max_tip_mismatch_m=params.wide_tip_mismatch_m))


def model_arm(ray: PointingRay) -> np.ndarray:
    """(2, 3) points of a ray's body-model arm that the side view must show: the
    shoulder and the middle of the upper arm."""
    s, e = ray.arm_world, ray.elbow_world
    return np.stack([s, 0.5 * (s + e)])


def fist_front(ray: PointingRay, shadow: ShadowObservation, side: SideObservation,
               under_model: CameraModel, side_model: CameraModel, light_world: np.ndarray,
               *, desk_z: float = 0.0, params: Pointing = POINTING,
               probe_tip: np.ndarray | None = None) -> np.ndarray | None:
    """A wide hand's front corner in the side image when it is a fist, else None.

    The hand model (``docs/pointing.md``): the shadow is probed across itself where the
    points ``fist_probe_m`` behind the 3D tip (along the ray) cast it; narrower there than
    ``fist_max_width_m`` (at every probe) is a fist's wrist, where a flat hand's palm, or
    a pointing hand's knuckles, are wider. The fist's lower front corner is then searched
    in the side view next to its top front (:func:`pwb.pointing.limb.fist_corner`), and
    its upper front corner (the knuckles) beside it: (2, 2) ``[lower, upper]`` where both
    are found, the lower alone ((2,)) otherwise (:func:`pwb.pointing.hand.fist_ray`).
    Measured on demand, for wide hands only.

    ``probe_tip``: (3,) world point the probes are placed behind instead of ``ray``'s tip
    (:func:`pwb.pointing.hand.light_ray_point`: its depth holds where the shadow plane's
    cut slides along the arm, an arm pointing toward the side camera, whose probes then
    fell on the hand, 5-8 cm too far forward).
    """
    if shadow.change is None or side.regions.change is None:
        return None
    tip, d = ray.fingertip_world, ray.direction_world
    if probe_tip is not None:
        tip = probe_tip
    on_desk = shadow_of(tip - np.outer((0.0, *params.fist_probe_m), d), light_world, desk_z)
    pts = project_points(under_model, on_desk)
    dir_img = pts[0] - pts[-1]  # the arm's shadow in the image, from the probes to the tip
    px_per_m = _norm(dir_img) / max(_norm(on_desk[0] - on_desk[-1]), 1e-9)
    level = 1.0 - params.shadow_level
    width_px = max(hand_width(shadow.change, p, dir_img, level,
                              params.hand_half_width_m * px_per_m) for p in pts[1:])
    if width_px >= params.fist_max_width_m * px_per_m:
        return None  # a flat hand
    tip = ray.fingertip_world
    top, back, up = project_points(side_model, np.stack(
        [tip, tip - 0.05 * d, tip + np.array([0.0, 0.0, params.fist_search_m])]))
    side_px_per_m = _norm(up - top) / params.fist_search_m
    kw = dict(radius_px=params.fist_search_m * side_px_per_m,
              round_px=params.finger_radius_m * side_px_per_m)
    lower = fist_corner(side.regions.change, top, top - back, params.side_level, **kw)
    if lower is None:
        return None
    upper = fist_corner(side.regions.change, top, top - back, params.side_level, upper=True,
                        **kw)
    return lower if upper is None else np.stack([lower, upper])


def _norm(v: np.ndarray) -> float:
    """``float(np.linalg.norm(v))`` of a (2,) or (3,) float64 vector, as floats: the
    square root of its dot product, which for so few coordinates is their squares'
    plain sum in order (numpy's dot and this agree bit for bit)."""
    s = 0.0
    for x in v.tolist():
        s += x * x
    return math.sqrt(s)
