"""The gesture loop: frames from both cameras in, filtered pointing rays out.

Stage: pointing, wiring. :class:`PointingTracker` takes frames in arrival order from the
under-desk camera (shadow frames under the gesture light) and the side camera, each with
its own timestamp (the cameras are not synchronised). Each shadow frame updates a
constant-velocity filter of every arm's shadow origin and fingertip on the desk; each side
frame predicts those to its own exposure time, triangulates them against its image,
filters the 3D fingertip and upper-arm point and predicts them ahead by ``latency_s``. So
one ray comes out per side frame, describing the arm at the side frame's time plus the
latency.

Several arms (several users): the shadows of two arms separate easily, the side views
often merge (the paper's limitation: the users' bodies leave the side image through the
same border). The shadow tells them apart: each shadow arm is triangulated on its own,
the light's rays through its own shadow origin and fingertip finding its points in the
side image, however the side regions connect; the 3D fingertip's shadow must land on its
own shadow's fingertip. Continuity keeps them apart in time: each shadow arm gets an id
(``PointingRay.arm_id``) that it keeps while its shadow moves on continuously (matched to
the previous frame's arms, :func:`match_arms`), and the filters are kept per id. Two arms
are ``ambiguous`` only when both were found on the same side-view arm (their fingertips
coincide there). The steps that compare several arms' rays (one side-view hand per arm, a
tip on the other user's arm, rays found apart) are :mod:`pwb.pointing.several`'s.

One frame's way through (a one-way flow, each view analysed once):
shadow frame -> :func:`~pwb.pointing.shadow_view.observe_shadow` ->
:class:`~pwb.pointing.observations.ShadowObservation` (kept, its desk points filtered);
side frame -> :func:`shadow_lines` (the shadow arms' light rays in side pixels, geometry)
-> :func:`~pwb.pointing.side_view.observe_side` (its two halves) ->
:class:`~pwb.pointing.observations.SideObservation` -> :func:`pair_rays`
(:func:`~pwb.pointing.triangulation.triangulate` per arm, geometry only; on demand the
shadow's upper-arm edges for a bent arm, the body model checked on the side view
(:func:`pwb.pointing.body.on_side_arm`), and for a wide hand the fist model,
:func:`fist_front` and :func:`~pwb.pointing.hand.fist_ray`) -> filters.
"""

from __future__ import annotations

import math
import time

import numpy as np

from pwb.config import POINTING, Pointing
from pwb.pointing.change_buffer import ChangeBuffer
from pwb.pointing.continuity import held_ray, retry_refused
from pwb.pointing.filters import ConstantVelocityKalman
from pwb.pointing.light_kernels import light_lines
from pwb.pointing.observations import (
    LightLines,
    ShadowObservation,
    SideObservation,
    evolve,
)
from pwb.pointing.one_arm import arm_ray
from pwb.pointing.overlap import mend_side
from pwb.pointing.ray import PointingRay, desk_cursor
from pwb.pointing.several import apart, lines_of, one_hand_each
from pwb.pointing.shadow_view import (
    analyze_shadow,
    shadow_on_desk,
    shadow_reference,
)
from pwb.pointing.side_view import analyze_side, side_along
from pwb.types import CameraModel, Frame


def triangulable(shadow: ShadowObservation, *, params: Pointing = POINTING) -> list[bool]:
    """Which shadow arms :func:`pair_rays` triangulates (the others fail on the shadow
    alone: merged regions, two arms side by side, too short)."""
    if shadow.merged or any(a.width_m > params.max_border_width_m for a in shadow.arms):
        return [False] * len(shadow.arms)
    return [a.length_px >= params.min_length_px for a in shadow.arms]


def shadow_lines(shadow: ShadowObservation, side_model: CameraModel, light_world: np.ndarray,
                 *, desk_z: float = 0.0, params: Pointing = POINTING
                 ) -> list[LightLines | None]:
    """The light lines of every shadow arm to triangulate (None for the others), for
    :func:`pwb.pointing.side_view.observe_side` and :func:`pair_rays` (compiled:
    :func:`pwb.pointing.light_kernels.light_lines`)."""
    return [light_lines(a.origin_desk, a.tip_desk, light_world, side_model, desk_z=desk_z,
                        params=params) if ok else None
            for a, ok in zip(shadow.arms, triangulable(shadow, params=params), strict=True)]


def match_arms(prev: list[np.ndarray], new: list[np.ndarray], gate: float
               ) -> list[int | None]:
    """Which previous arm each new arm continues (index into ``prev``, or None).

    Parameters
    ----------
    prev, new : list of (4,) float
        Each arm's shadow origin and fingertip on the glass, ``(ox, oy, tx, ty)`` (m):
        arrays or lists.
    gate : float
        Largest summed origin and fingertip distance (m) of a continuation.

    Returns
    -------
    match : list of (int or None)
        Per new arm. The assignment minimises the summed distance over all one-to-one
        pairings (a handful of arms: every pairing is tried).
    """
    if not prev or not new:
        return [None] * len(new)
    if len(prev) == 1 or len(new) == 1:
        # one pairing (the common case): the cheapest, the first in row order on a tie, as
        # the search over all pairings below finds it
        P = [p.tolist() if isinstance(p, np.ndarray) else p for p in prev]
        N = [n.tolist() if isinstance(n, np.ndarray) else n for n in new]
        best_c, best_r, best_q = math.inf, 0, 0
        for r, (nx, ny, nu, nv) in enumerate(N):
            for q, (px, py, pu, pv) in enumerate(P):
                c = min(math.sqrt((nx - px) ** 2 + (ny - py) ** 2)
                        + math.sqrt((nu - pu) ** 2 + (nv - pv) ** 2), 2 * gate)
                if c < best_c:
                    best_c, best_r, best_q = c, r, q
        out: list[int | None] = [None] * len(new)
        out[best_r] = best_q if best_c <= gate else None
        return out
    from itertools import permutations

    prev = [np.asarray(p, np.float64) for p in prev]
    new = [np.asarray(n, np.float64) for n in new]
    cost = np.array([[np.linalg.norm(n[:2] - p[:2]) + np.linalg.norm(n[2:] - p[2:])
                      for p in prev] for n in new])
    # a pairing beyond the gate costs as much as leaving both unpaired
    cost = np.minimum(cost, 2 * gate)
    k = min(len(prev), len(new))
    best, best_cost = [], np.inf
    for rows in permutations(range(len(new)), k):
        for cols in permutations(range(len(prev)), k):
            c = float(sum(cost[r, q] for r, q in zip(rows, cols, strict=True)))
            if c < best_cost:
                best, best_cost = list(zip(rows, cols, strict=True)), c
    out: list[int | None] = [None] * len(new)
    for r, q in best:
        if cost[r, q] <= gate:
            out[r] = q
    return out


def pair_rays(shadow: ShadowObservation, side: SideObservation, side_model: CameraModel,
              light_world: np.ndarray, *, desk_z: float = 0.0, timestamp: float = 0.0,
              params: Pointing = POINTING, ids: list[int] | None = None,
              under_model: CameraModel | None = None,
              previous_tips: dict[int, np.ndarray] | None = None,
              lines: list[LightLines | None] | None = None,
              previous_rays: dict[int, PointingRay] | None = None) -> list[PointingRay]:
    """Rays of every arm from one shadow observation and one side observation.

    Parameters
    ----------
    shadow : ShadowObservation
        From :func:`pwb.pointing.shadow_view.observe_shadow` (its desk points possibly
        replaced by their filtered prediction).
    side : SideObservation
        From :func:`pwb.pointing.side_view.observe_side`, searched along
        :func:`shadow_lines` of the same ``shadow``.
    side_model : CameraModel
    light_world : (3,) float
    ids : list of int, optional
        Each shadow arm's id, stamped on its ray (``PointingRay.arm_id``).
    under_model : CameraModel, optional
        The under-desk camera: with it, an arm whose side view shows a bend gets the
        shadow's upper-arm edges (:func:`pwb.pointing.shadow_view.shadow_axis_edges`) and
        its ray runs from the body model's shoulder (see
        :func:`pwb.pointing.triangulation.triangulate`).
    previous_tips : dict of int to (3,) float, optional
        Each id's last 3D fingertip (within ``max_gap_s``): with several arms (and
        ``ids``), an arm refused on its first side tip is tried at every exit of its light
        line and the answer nearest that tip, within ``tip_jump_m``, kept; an id without
        one keeps the last exit whose ray holds (:mod:`pwb.pointing.continuity`).
    previous_rays : dict of int to PointingRay, optional
        Each id's last measured answer (not held; within ``max_gap_s``): an arm of
        several still refused keeps its anchor, its tip on its shadow tip's light ray
        nearest its last tip (:func:`pwb.pointing.continuity.held_ray`).
    lines : list of (LightLines or None), optional
        The :func:`shadow_lines` ``side`` was searched along, reused by those searches
        (else computed again where needed).

    Returns
    -------
    rays : list of PointingRay
        One per shadow arm, or one failed ray saying why there is none.
    """
    if shadow.merged:
        return [PointingRay.failed("ambiguous", timestamp)]
    if not shadow.arms:
        reason = "no_shadow_arm" if side.regions.arms else shadow.reason or "no_arm"
        return [PointingRay.failed(reason, timestamp)]
    if not side.regions.arms:
        return [PointingRay.failed("no_side_arm", timestamp)]
    if max(a.width_m for a in shadow.arms) > params.max_border_width_m:
        return [PointingRay.failed("ambiguous", timestamp) for _ in shadow.arms]
    if len(shadow.arms) > 1:
        # two users: an upper arm's side edge may be the other arm's (pwb.pointing.overlap)
        side = mend_side(shadow, side, [
            None if sa is None or a.length_px < params.min_length_px else
            lines_of(lines, k, a, light_world, side_model, desk_z, params)
            for k, (a, sa) in enumerate(zip(shadow.arms, side.arms, strict=True))],
            side_model, under_model, light_world, desk_z=desk_z, params=params)
    rays, used = [], []  # each ray and the side arm (its side tip) it was made from
    several = len(shadow.arms) > 1 and ids is not None
    previous_tips = previous_tips or {}
    for i, (arm, side_arm) in enumerate(zip(shadow.arms, side.arms, strict=True)):
        if arm.length_px < params.min_length_px:
            rays.append(PointingRay.failed("too_short", timestamp))
            used.append(side_arm)
            continue
        if side_arm is None:
            raise ValueError("the side observation was not searched along this shadow arm's "
                             "light lines; pass shadow_lines(shadow, ...) to observe_side")
        ray = arm_ray(shadow, i, side_arm, side, side_model, light_world, desk_z=desk_z,
                      timestamp=timestamp, params=params, under_model=under_model)
        if several and not ray.ok:
            # two users: the side tip found may be the other user's hand, or hidden
            # behind it (pwb.pointing.continuity.retry_refused)
            ray, side_arm = retry_refused(
                ray, arm, side_arm, side.regions.change,
                lines_of(lines, i, arm, light_world, side_model, desk_z, params),
                previous_tips.get(ids[i]), (previous_rays or {}).get(ids[i]),
                lambda c, k=i: arm_ray(shadow, k, c, side, side_model, light_world,
                                       desk_z=desk_z, timestamp=timestamp, params=params,
                                       under_model=under_model),
                light_world, params, timestamp=timestamp, desk_z=desk_z)
        rays.append(ray)
        used.append(side_arm)
    if len(rays) > 1:
        def hold(k: int) -> PointingRay | None:
            # arm k's tip held on its shadow tip's light ray (continuity.held_ray)
            tip = previous_tips.get(ids[k]) if several else None
            last = (previous_rays or {}).get(ids[k]) if several else None
            return None if tip is None or last is None else held_ray(
                shadow.arms[k], light_world, last, tip, params, timestamp=timestamp,
                desk_z=desk_z)
        rays = one_hand_each(rays, used, shadow, side, side_model, light_world, desk_z=desk_z,
                             timestamp=timestamp, params=params, under_model=under_model,
                             lines=lines, hold_of=hold)
        rays = apart(rays, params, timestamp)
    if ids is not None:
        rays = [evolve(r, arm_id=int(i)) for r, i in zip(rays, ids, strict=True)]
    return rays


class PointingTracker:
    """Frames of both cameras in arrival order -> filtered pointing rays.

    Parameters
    ----------
    under_model, side_model : CameraModel
        Calibrated cameras (see :func:`pwb.calibration.side.load_pointing_models`).
    light_world : (3,) float
        Position of the gesture light.
    under_background, side_background : (H, W) float
        Each camera's view of the empty desk under the gesture lights.
    desk_z : float
    filtered : bool
        Kalman filtering and latency prediction on (off: each side frame is triangulated
        against the newest shadow as measured).
    params : Pointing
    profile : bool
        Record each stage's wall time per frame in :attr:`stage_s` (``{STAGES[i]: [s,
        ...]}``), for benchmarks.
    """

    #: The stages :attr:`stage_s` times, in their order through one frame pair.
    STAGES = ("shadow_regions", "shadow_desk", "shadow_filter", "shadow_predict",
              "light_lines", "side_regions", "side_along", "triangulation", "ray_filter")

    def __init__(self, under_model: CameraModel, side_model: CameraModel,
                 light_world: np.ndarray, under_background: np.ndarray,
                 side_background: np.ndarray, *, desk_z: float = 0.0, filtered: bool = True,
                 params: Pointing = POINTING, profile: bool = False):
        self.under_model, self.side_model = under_model, side_model
        self.light_world = np.asarray(light_world, np.float64)
        self.inv_under = shadow_reference(under_background, params=params)
        self.side_background = np.asarray(side_background, np.float32)
        self.desk_z, self.filtered, self.params = float(desk_z), bool(filtered), params
        self.shadow: ShadowObservation | None = None
        self.shadow_t = 0.0
        self._shadow_filters: dict[int, ConstantVelocityKalman] = {}
        self._ray_filters: dict[int, ConstantVelocityKalman] = {}
        #: the id of every arm of ``self.shadow``, in its order
        self.arm_ids: list[int] = []
        self._last_desk: dict[int, tuple[list, float]] = {}  # id: (desk points, seen)
        self._next_id = 1
        #: the newest shadow's arms' (ox, oy, tx, ty) desk points (m), :meth:`_assign_ids`
        self._new_desk: list[list[float]] = []
        self.rays: list[PointingRay] = []
        #: id: (3D fingertip, time) of each arm's last answer (before filtering)
        self._last_tips: dict[int, tuple[np.ndarray, float]] = {}
        self._last_rays: dict[int, tuple[PointingRay, float]] = {}
        self.stage_s: dict[str, list[float]] | None = (
            {k: [] for k in self.STAGES} if profile else None)
        self._lap_t = 0.0
        self._kf_args: dict[float, tuple[float, float, float]] = {}  # _kf's, per scale
        # the change images are used within one update and not kept: built in place
        self._under_change, self._side_change = ChangeBuffer(), ChangeBuffer()

    def _lap(self, stage: str | None) -> None:
        """With ``profile``: the time since the last lap is ``stage``'s (None: start)."""
        if self.stage_s is not None:
            now = time.perf_counter()
            if stage is not None:
                self.stage_s[stage].append(now - self._lap_t)
            self._lap_t = now

    def _kf(self, scale: float) -> ConstantVelocityKalman:
        args = self._kf_args.get(scale)
        if args is None:  # made once per scale (a new filter starts with most new arms)
            p = self.params
            args = self._kf_args[scale] = (p.kf_accel_px / scale**2, p.kf_meas_px / scale,
                                           p.max_gap_s)
        return ConstantVelocityKalman(*args)

    def update(self, frame: Frame) -> list[PointingRay]:
        """Take one frame; returns the rays made by it (side frames) or ``[]``.

        Parameters
        ----------
        frame : Frame
            ``camera`` is ``"under"`` (a shadow frame under the gesture light) or
            ``"side"``.
        """
        self._lap(None)
        if frame.camera == "under":
            self._update_shadow(frame)
            return []
        if frame.camera != "side":
            raise ValueError(f"frame from camera {frame.camera!r}; expected 'under' or 'side'")
        t, p = frame.timestamp, self.params
        shadow = self._shadow_at(t)
        self._lap("shadow_predict")
        lines = (shadow_lines(shadow, self.side_model, self.light_world, desk_z=self.desk_z,
                              params=p) if shadow is not None else ())
        self._lap("light_lines")
        # the side fingertip is refined only where the triangulation keeps it (side_along)
        regions = analyze_side(frame.image, self.side_background, params=p, refine_tips=False,
                               buffer=self._side_change)
        self._lap("side_regions")
        side = side_along(regions, self.side_model, lines, timestamp=t, params=p)
        self._lap("side_along")
        if shadow is None:
            self.rays = [PointingRay.failed("no_data", t)]
            return self.rays
        ids = self.arm_ids if len(self.arm_ids) == len(shadow.arms) else None
        # the answers within max_gap_s of t (the older ones dropped for good)
        gap = p.max_gap_s
        self._last_tips = {i: v for i, v in self._last_tips.items() if t - v[1] <= gap}
        self._last_rays = {i: v for i, v in self._last_rays.items() if t - v[1] <= gap}
        prev = {i: v[0] for i, v in self._last_tips.items()}
        prev_rays = {i: v[0] for i, v in self._last_rays.items()}
        rays = pair_rays(shadow, side, self.side_model, self.light_world, desk_z=self.desk_z,
                         timestamp=t, params=p, ids=ids, under_model=self.under_model,
                         previous_tips=prev, lines=lines, previous_rays=prev_rays)
        for r in rays:
            if r.ok:
                self._last_tips[r.arm_id] = (r.fingertip_world, t)
                if r.arm_source != "continuity":
                    self._last_rays[r.arm_id] = (r, t)
        self._lap("triangulation")
        self.rays = self._filter_rays(rays, t) if self.filtered else rays
        self._lap("ray_filter")
        return self.rays

    def _shadow_at(self, t: float) -> ShadowObservation | None:
        """The newest shadow, its desk points predicted to ``t`` when filtering."""
        shadow = self.shadow
        if shadow is None or not (self.filtered and self._shadow_filters):
            return shadow
        ppm = self.params.px_per_m
        arms = []
        for i, a in zip(self.arm_ids, shadow.arms, strict=True):
            ox, oy, tx, ty = self._shadow_filters[i].predict_list(t, ppm)
            arms.append(evolve(a, origin_desk=np.array([ox, oy, a.origin_desk.item(2)]),
                               tip_desk=np.array([tx, ty, a.tip_desk.item(2)])))
        return evolve(shadow, arms=tuple(arms))

    def _update_shadow(self, frame: Frame) -> None:
        analysis = analyze_shadow(frame.image, self.inv_under, params=self.params,
                                  buffer=self._under_change)
        self._lap("shadow_regions")
        self.shadow = shadow_on_desk(analysis, self.under_model, desk_z=self.desk_z,
                                     timestamp=frame.timestamp, params=self.params)
        self._lap("shadow_desk")
        self.shadow_t = frame.timestamp
        arms = self.shadow.arms
        self.arm_ids = self._assign_ids(arms, frame.timestamp)
        ppm = self.params.px_per_m
        for i, d in zip(self.arm_ids, self._new_desk, strict=True):
            # each desk coordinate times ppm: the same products as the (4,) array's
            self._shadow_filters[i].update_list([d[0] * ppm, d[1] * ppm, d[2] * ppm,
                                                 d[3] * ppm], frame.timestamp)
        self._lap("shadow_filter")

    def _assign_ids(self, arms, t: float) -> list[int]:
        """Ids of the new shadow's arms: a known arm's where one continues it
        (:func:`match_arms`, against the known arms' positions, predicted to ``t`` when
        filtering), a new one otherwise. An arm missing from a frame (its shadow merged
        with another's, or cut) keeps its id for ``max_gap_s``: continuity, not the order
        of the regions, tells the users apart; after that its filters are dropped."""
        ppm, gap = self.params.px_per_m, self.params.max_gap_s
        gate = self.params.track_gate_m
        # each arm's (ox, oy, tx, ty) as floats (match_arms takes lists; kept for the
        # filters' update, _update_shadow)
        new = self._new_desk = [a.origin_desk.tolist()[:2] + a.tip_desk.tolist()[:2]
                                for a in arms]
        known, prev = [], []
        filters = self._shadow_filters if self.filtered else {}
        if len(new) == 1:
            # one arm (the common case): match_arms' one-pairing search, each known arm's
            # predicted position costed as it is made (the same floats, in one pass)
            (nx, ny, nu, nv), cap = new[0], 2 * gate
            best_c, best_q = math.inf, 0
            sqrt = math.sqrt
            for i, (desk, seen) in self._last_desk.items():
                if t - seen <= gap:
                    f = filters.get(i)
                    q = None if f is None else f.predict_list(t, ppm)  # None: not ready
                    px, py, pu, pv = desk if q is None else q
                    c = (sqrt((nx - px) ** 2 + (ny - py) ** 2)
                         + sqrt((nu - pu) ** 2 + (nv - pv) ** 2))
                    if c > cap:  # min(c, cap)
                        c = cap
                    if c < best_c:
                        best_c, best_q = c, len(known)
                    known.append(i)
            match = [best_q if known and best_c <= gate else None]
        else:
            for i, (desk, seen) in self._last_desk.items():
                if t - seen <= gap:
                    known.append(i)
                    f = filters.get(i)
                    prev.append(desk if f is None or not f.ready else f.predict_list(t, ppm))
            match = match_arms(prev, new, gate)
        ids = []
        for m in match:
            if m is None:
                ids.append(self._next_id)
                self._next_id += 1
            else:
                ids.append(known[m])
        self._last_desk = {i: self._last_desk[i] for i in known}
        self._last_desk.update({i: (d, t) for i, d in zip(ids, new, strict=True)})
        for i in list(self._shadow_filters):
            if i not in self._last_desk:
                del self._shadow_filters[i]
                self._ray_filters.pop(i, None)
        for i in ids:
            if i not in self._shadow_filters:
                self._shadow_filters[i] = self._kf(ppm)
        return ids

    def _filter_rays(self, rays: list[PointingRay], t: float) -> list[PointingRay]:
        out = []
        ppm, ahead = self.params.px_per_m, t + self.params.latency_s
        for r in rays:
            f = self._ray_filters.get(r.arm_id)
            if f is None:
                f = self._ray_filters[r.arm_id] = self._kf(ppm)
            if not r.ok:
                f.reset()
                out.append(r)
                continue
            # the (6,) measurement times ppm, coordinate by coordinate (the same products)
            f.update_list([v * ppm for v in r.arm_world.tolist()
                           + r.fingertip_world.tolist()], t)
            ax, ay, az, tx, ty, tz = f.predict_list(ahead, ppm)
            # the unit direction tip - arm as floats (numpy's subtraction, its norm's dot
            # product as the plain sum of the products, the division)
            dx, dy, dz = tx - ax, ty - ay, tz - az
            # (floored: a filter predicting the arm point onto the tip must not raise)
            n = max(math.sqrt(dx * dx + dy * dy + dz * dz), 1e-12)
            tip, d = np.array([tx, ty, tz]), np.array([dx / n, dy / n, dz / n])
            out.append(PointingRay(True, "", ahead, tip, np.array([ax, ay, az]), d,
                                   desk_cursor(tip, d, self.desk_z), r.ray_plane_angle,
                                   r.tip_mismatch_m, r.arm_source, r.arm_id))
        return out
