"""Several users: each arm's fingertip kept on its own hand by continuity in time.

Stage: pointing, side view and 3D (issue 16, point 4). With two users the side view is one
region (their bodies leave it through the same border), and the light's ray through one
arm's shadow fingertip, imaged in the side camera, may go on past that arm's fingertip and
cross the other user's hand or forearm before it reaches the glass. The side fingertip is
searched where that image line *last* leaves the arm (:func:`pwb.pointing.side_view.last_exit`),
right for one arm, but with two it can be the other user's hand. Geometry cannot tell: every
point of the light's ray casts the same shadow fingertip, and the side ray through any point
of the ray's image meets the ray, so a wrong exit triangulates to a point of the right light
ray (consistent with its shadow) at the wrong height.

And the other arm can: one hand of the side view is one user's. Where two arms' rays end
on the same side-view hand and only one of them has another exit on its light line, that
one takes it (:func:`other_hand`); where neither has, both tips may lie on one line of
sight, each right in its own shadow plane, and both are kept. Where one arm's side tip lies
on the other's arm short of that arm's tip (the line crossed the other user's finger or
forearm: :func:`on_arm_image`, the other ray's shoulder, elbow and tip imaged), it takes
the last exit of its line off that arm, again where there is one (:func:`other_hand`'s
``avoid``).

Time can too: a hand moves a few centimetres between frames (2 m/s at 30 fps is 7 cm), so where
an arm's new 3D fingertip lies farther than ``tip_jump_m`` from the one its id had in the
previous frame, every exit of the line (the end of each run of the arm along it) is tried
and the one whose 3D tip lies nearest the previous one is kept, when it is within
``tip_jump_m``; an id with no answer within ``max_gap_s`` (a sequence's first frame)
keeps the last exit whose ray holds, as the side view's own search would. And where no
exit holds (the tip hidden behind the other user's hand: :func:`held_ray`), an arm whose
side view showed its tip within ``max_gap_s`` keeps that answer's anchor and takes the
point of its shadow tip's light ray nearest its last tip: the shadow, measured, fixes
that ray; continuity only the depth along it. Used only when a frame has several arms; a
single arm is left as it is.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from pwb.config import POINTING, Pointing
from pwb.pointing.border import bilinear
from pwb.pointing.observations import LightLines, SideArm
from pwb.pointing.projection import camera_center, project_points
from pwb.pointing.side_view import local_tip
from pwb.types import CameraModel


def line_exits(change: np.ndarray, line_img: np.ndarray, level: float) -> list[float]:
    """Fractional sample indices where a sampled image line leaves the arm (every run's
    end, in order along the line; a run cut by the image border or the line's end gives
    none).

    Parameters
    ----------
    change : (H, W) float32
        The side change image.
    line_img : (N, 2) float
        Samples of the projected line, from the light to the glass.
    level : float
        Edge level of ``change``.
    """
    h, w = change.shape
    pts = np.asarray(line_img, np.float64)
    prof = bilinear(change, pts)
    u, v = pts[:, 0], pts[:, 1]
    prof[~((u >= 0) & (u <= w - 1) & (v >= 0) & (v <= h - 1))] = -1.0
    above = prof > level
    ends = np.flatnonzero(above[:-1] & ~above[1:])
    out = []
    for i in ends:
        a, b = prof[i], prof[i + 1]
        if b < 0:
            continue
        out.append(float(i + (a - level) / max(a - b, 1e-9)))
    return out


def tip_candidates(change: np.ndarray, lines: LightLines, side: SideArm,
                   params: Pointing = POINTING) -> list[SideArm]:
    """``side`` with its fingertip replaced by the one found at each exit of the light's
    ray through the shadow's fingertip (:func:`line_exits`, then
    :func:`pwb.pointing.side_view.local_tip`, as the side view does at the last exit)."""
    from_img = side.crossing_img if side.crossing_img is not None else side.origin_img
    out = []
    seen: list[np.ndarray] = []
    for idx in line_exits(change, lines.tip_img, params.side_level):
        i = min(max(math.floor(idx), 0), len(lines.t) - 2)
        near = lines.tip_img[i] + (idx - i) * (lines.tip_img[i + 1] - lines.tip_img[i])
        tip = local_tip(change, near, from_img, params.side_level,
                        radius_px=params.side_tip_radius_px)
        if tip is None or any(np.linalg.norm(tip - s) < 1.0 for s in seen):
            continue
        seen.append(tip)
        out.append(replace(side, tip_img=tip))
    return out


def nearest_to(rays: list, previous_tip: np.ndarray, max_jump_m: float) -> int | None:
    """Index of the ok ray of ``rays`` whose fingertip lies nearest ``previous_tip``, when
    within ``max_jump_m``; else None. An index, not the ray: rays hold arrays, so
    ``list.index`` (which compares with ``==``) cannot find one."""
    best, best_d = None, max_jump_m
    for k, r in enumerate(rays):
        if r.ok:
            d = float(np.linalg.norm(r.fingertip_world - previous_tip))
            if d <= best_d:
                best, best_d = k, d
    return best


def other_hand(side_arm: SideArm, side, lines: LightLines,
               params: Pointing = POINTING, avoid: np.ndarray | None = None
               ) -> SideArm | None:
    """``side_arm`` (in the :class:`~pwb.pointing.observations.SideObservation` ``side``)
    with its tip at the last exit of its light lines ``lines`` (its shadow arm's,
    :func:`pwb.pointing.tracker.shadow_lines`) that is not its present tip's hand (farther
    than ``side_tip_radius_px`` from it), or None where the line has no other exit.
    ``avoid``: (K, 2) side pixels of another arm's image (:func:`on_arm_image`); exits
    within ``side_tip_radius_px`` of it are not taken either."""
    others = [c for c in tip_candidates(side.regions.change, lines, side_arm, params)
              if np.linalg.norm(c.tip_img - side_arm.tip_img) > params.side_tip_radius_px
              and (avoid is None or polyline_distance(c.tip_img, avoid)
                   > params.side_tip_radius_px)]
    return others[-1] if others else None


def polyline_distance(p: np.ndarray, poly: np.ndarray) -> float:
    """Distance (px) of the point ``p`` (2,) from the polyline ``poly`` (K, 2)."""
    a, ab = poly[:-1], np.diff(poly, axis=0)
    t = np.clip(np.einsum("ij,ij->i", p - a, ab) / np.maximum(
        np.einsum("ij,ij->i", ab, ab), 1e-12), 0.0, 1.0)
    return float(np.min(np.linalg.norm(p - (a + t[:, None] * ab), axis=1)))


def on_arm_image(tip_img: np.ndarray, arm_img: np.ndarray, params: Pointing = POINTING
                 ) -> bool:
    """Whether a side tip lies on another arm's image short of that arm's tip: within
    ``side_tip_radius_px`` of its polyline ``arm_img`` ((K, 2) side pixels, shoulder
    (elbow) to tip) and farther than that from its tip (the tips coinciding is
    :func:`other_hand`'s first case)."""
    r = params.side_tip_radius_px
    return (polyline_distance(tip_img, arm_img) <= r
            and float(np.linalg.norm(tip_img - arm_img[-1])) > r)


def _arm_points(ray, n: int = 24) -> np.ndarray:
    """(K, 3) world points along a ray's arm: anchor, elbow where modelled, tip."""
    pts = [ray.arm_world] + ([ray.elbow_world] if ray.elbow_world is not None else [])
    pts.append(ray.fingertip_world)
    s = np.linspace(0.0, 1.0, n)[:, None]
    return np.vstack([a + s * (b - a) for a, b in zip(pts[:-1], pts[1:], strict=True)])


def behind_other_arm(ray, tip_img: np.ndarray, other, side_model: CameraModel,
                     params: Pointing = POINTING) -> bool:
    """Whether ``ray``'s side tip ``tip_img`` lies on ``other``'s arm in the side image
    short of its tip (:func:`on_arm_image`) and ``ray``'s 3D tip lies farther from the side
    camera than that arm there: the other arm hides it, so the exit found was the other
    arm's outline (``ray``, ``other``: ok :class:`~pwb.pointing.ray.PointingRay`)."""
    pts = _arm_points(other)
    img = project_points(side_model, pts)
    if not on_arm_image(tip_img, img, params):
        return False
    c = camera_center(side_model)
    near = pts[int(np.argmin(np.linalg.norm(img - tip_img, axis=1)))]
    return float(np.linalg.norm(ray.fingertip_world - c)) > float(np.linalg.norm(near - c))


def off_other_arm(rays: list, used: list, i: int, j: int, side, side_model: CameraModel,
                  params: Pointing, lines_of, ray_of, hold_of=None) -> None:
    """Where exactly one of arms ``i``, ``j`` (ok rays in ``rays``, made from the side arms
    ``used``) has its side tip on the other's arm short of that arm's tip
    (:func:`on_arm_image`: its light line crossed the other user's finger or forearm), it
    takes the last exit of its line off that arm (:func:`other_hand`), kept when its ray
    is ok; in place. Where its line has no such exit and its tip lies nearer the side
    camera than the other arm there (not :func:`behind_other_arm`: the nearer user's
    light line ran on past its own tip, hidden in the merged silhouette or missed by the
    line, onto the farther user's arm), it is held instead (``hold_of(k)``, arm ``k``'s
    :func:`held_ray`, when not None). ``lines_of(k)``: arm ``k``'s
    :class:`~pwb.pointing.observations.LightLines`; ``ray_of(k, side_arm)``: its ray from
    another side tip."""
    imgs = [project_points(side_model, _arm_points(rays[k])) for k in (i, j)]
    on = [on_arm_image(used[i].tip_img, imgs[1], params),
          on_arm_image(used[j].tip_img, imgs[0], params)]
    if on[0] == on[1]:
        return
    q = 0 if on[0] else 1
    k, o = (i, j)[q], (j, i)[q]
    alt = other_hand(used[k], side, lines_of(k), params, avoid=imgs[1 - q])
    if alt is not None:
        ray = ray_of(k, alt)
        if ray.ok:
            rays[k], used[k] = ray, alt
        return
    if hold_of is not None and not behind_other_arm(rays[k], used[k].tip_img, rays[o],
                                                    side_model, params):
        held = hold_of(k)
        if held is not None:
            rays[k] = held


def held_ray(arm, light_world: np.ndarray, last, last_tip: np.ndarray,
             params: Pointing = POINTING, *, timestamp: float = 0.0, desk_z: float = 0.0):
    """An arm's ray where the side view does not show its tip (hidden behind the other
    user's hand) but its shadow does: the tip is the point of the light's ray through its
    shadow tip nearest its last tip, kept where within ``tip_jump_m`` of it; the anchor
    is the last measured answer's (the body moves little in a few frames), for an
    upper-arm point moved onto the light's ray through the shadow's origin, which it
    casts. The shadow fixes the tip's light ray; continuity in time only its depth along
    it.

    Parameters
    ----------
    arm : ShadowArm
    light_world : (3,) float
    last : PointingRay
        The arm's (id's) last measured ok ray (not held), within ``max_gap_s``: holding
        stops that long after the side view last showed the tip.
    last_tip : (3,) float
        The arm's last 3D tip (measured or held).

    Returns
    -------
    PointingRay or None
        ``arm_source`` ``"continuity"``; None where the light's ray passes farther than
        ``tip_jump_m`` from the last tip, or below the glass there.
    """
    from pwb.pointing.observations import evolve
    from pwb.pointing.ray import desk_cursor

    L = np.asarray(light_world, np.float64)
    u = np.asarray(arm.tip_desk, np.float64) - L
    u /= np.linalg.norm(u)
    prev = np.asarray(last_tip, np.float64)
    tip = L + float((prev - L) @ u) * u
    if float(np.linalg.norm(tip - prev)) > params.tip_jump_m or tip[2] < desk_z:
        return None
    anchor = last.arm_world
    if last.arm_source == "shadow_origin":
        # the upper-arm point casts the shadow's origin: on its light ray now
        w = np.asarray(arm.origin_desk, np.float64) - L
        w /= np.linalg.norm(w)
        anchor = L + float((anchor - L) @ w) * w
    v = tip - anchor
    n = float(np.linalg.norm(v))
    if n < 1e-6:
        return None
    v /= n
    return evolve(last, timestamp=timestamp, fingertip_world=tip, arm_world=anchor,
                  direction_world=v, cursor_desk=desk_cursor(tip, v, desk_z),
                  arm_source="continuity", tip_mismatch_m=0.0)


def retry_refused(ray, arm, side_arm: SideArm, change: np.ndarray, lines: LightLines,
                  prev_tip: np.ndarray | None, prev_ray, ray_of, light_world: np.ndarray,
                  params: Pointing = POINTING, *, timestamp: float = 0.0,
                  desk_z: float = 0.0) -> tuple:
    """One of several arms refused on its first side tip (``ray`` not ok): its
    ``(ray, side_arm)`` from every exit of its light line (:func:`tip_candidates`,
    ``ray_of(side_arm)`` each): the one nearest its last tip ``prev_tip`` within
    ``tip_jump_m`` (:func:`nearest_to`), or with no last tip (none within ``max_gap_s``)
    the last exit whose ray holds, as the side view's own search takes the last; where
    none is, and the arm has a last measured answer ``prev_ray``, :func:`held_ray`; else
    ``ray`` as it was."""
    cands = tip_candidates(change, lines, side_arm, params)
    alt = [ray_of(c) for c in cands]
    if prev_tip is not None:
        best = nearest_to(alt, prev_tip, params.tip_jump_m)
    else:
        ok = [k for k, r in enumerate(alt) if r.ok]
        best = ok[-1] if ok else None
    if best is not None:
        return alt[best], cands[best]
    if prev_tip is not None and prev_ray is not None:
        held = held_ray(arm, light_world, prev_ray, prev_tip, params, timestamp=timestamp,
                        desk_z=desk_z)
        if held is not None:
            return held, side_arm
    return ray, side_arm
