"""The gesture loop: frames from both cameras in, filtered pointing rays out.

Stage: pointing, wiring. :class:`PointingTracker` takes frames in arrival order from the
under-desk camera (shadow frames under the gesture light) and the side camera, each with
its own timestamp (the cameras are not synchronised). Each shadow frame updates a
constant-velocity filter of every arm's shadow origin and fingertip on the desk; each side
frame predicts those to its own exposure time, triangulates them against its image,
filters the 3D fingertip and upper-arm point and predicts them ahead by ``latency_s``. So
one ray comes out per side frame, describing the arm at the side frame's time plus the
latency.

Several arms: the shadows of two arms separate easily, the side views often merge (the
paper's limitation). Each shadow arm is triangulated on its own (the light's rays find its
points in the side image); where the side image shows fewer separate arms than the shadow,
or one side region serves two shadows, every arm is reported ``ambiguous``.

One frame's way through (a one-way flow, each view analysed once):
shadow frame -> :func:`~pwb.pointing.shadow_view.observe_shadow` ->
:class:`~pwb.pointing.observations.ShadowObservation` (kept, its desk points filtered);
side frame -> :func:`shadow_lines` (the shadow arms' light rays in side pixels, geometry)
-> :func:`~pwb.pointing.side_view.observe_side` ->
:class:`~pwb.pointing.observations.SideObservation` -> :func:`pair_rays`
(:func:`~pwb.pointing.triangulation.triangulate` per arm, geometry only) -> filters.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from pwb.config import POINTING, Pointing
from pwb.pointing.filters import ConstantVelocityKalman
from pwb.pointing.observations import LightLines, ShadowObservation, SideObservation
from pwb.pointing.ray import PointingRay, desk_cursor
from pwb.pointing.shadow_view import observe_shadow, shadow_reference
from pwb.pointing.side_view import observe_side
from pwb.pointing.triangulation import light_lines, triangulate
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
    :func:`pwb.pointing.side_view.observe_side`."""
    return [light_lines(a.origin_desk, a.tip_desk, light_world, side_model, desk_z=desk_z,
                        params=params) if ok else None
            for a, ok in zip(shadow.arms, triangulable(shadow, params=params), strict=True)]


def pair_rays(shadow: ShadowObservation, side: SideObservation, side_model: CameraModel,
              light_world: np.ndarray, *, desk_z: float = 0.0, timestamp: float = 0.0,
              params: Pointing = POINTING) -> list[PointingRay]:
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
    rays = []
    for arm, side_arm in zip(shadow.arms, side.arms, strict=True):
        if arm.length_px < params.min_length_px:
            rays.append(PointingRay.failed("too_short", timestamp))
            continue
        if side_arm is None:
            raise ValueError("the side observation was not searched along this shadow arm's "
                             "light lines; pass shadow_lines(shadow, ...) to observe_side")
        rays.append(triangulate(arm.origin_desk, arm.tip_desk, side_arm, side_model,
                                light_world, desk_z=desk_z, timestamp=timestamp,
                                params=params))
    if len(rays) > 1 and not _separate(side, rays, side_model):
        return [PointingRay.failed("ambiguous", timestamp) for _ in rays]
    return rays


def _separate(side: SideObservation, rays: list[PointingRay], side_model: CameraModel) -> bool:
    """Every ok ray's points lie in one side region of their own (no region serves two)."""
    if not all(r.ok for r in rays):
        return False
    labels = side.region_labels
    h, w = labels.shape
    used = set()
    for r in rays:
        uv = np.round(side_model.project(np.stack([r.arm_world, r.fingertip_world]))).astype(int)
        uv[:, 0] = np.clip(uv[:, 0], 0, w - 1)
        uv[:, 1] = np.clip(uv[:, 1], 0, h - 1)
        la, lt = labels[uv[0, 1], uv[0, 0]], labels[uv[1, 1], uv[1, 0]]
        if la == 0 or la != lt or la in used:
            return False
        used.add(la)
    return True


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
    """

    def __init__(self, under_model: CameraModel, side_model: CameraModel,
                 light_world: np.ndarray, under_background: np.ndarray,
                 side_background: np.ndarray, *, desk_z: float = 0.0, filtered: bool = True,
                 params: Pointing = POINTING):
        self.under_model, self.side_model = under_model, side_model
        self.light_world = np.asarray(light_world, np.float64)
        self.inv_under = shadow_reference(under_background, params=params)
        self.side_background = np.asarray(side_background, np.float32)
        self.desk_z, self.filtered, self.params = float(desk_z), bool(filtered), params
        self.shadow: ShadowObservation | None = None
        self.shadow_t = 0.0
        self._shadow_filters: list[ConstantVelocityKalman] = []
        self._ray_filters: list[ConstantVelocityKalman] = []
        self.rays: list[PointingRay] = []

    def _kf(self, scale: float) -> ConstantVelocityKalman:
        p = self.params
        return ConstantVelocityKalman(p.kf_accel_px / scale**2, p.kf_meas_px / scale,
                                      p.max_gap_s)

    def update(self, frame: Frame) -> list[PointingRay]:
        """Take one frame; returns the rays made by it (side frames) or ``[]``.

        Parameters
        ----------
        frame : Frame
            ``camera`` is ``"under"`` (a shadow frame under the gesture light) or
            ``"side"``.
        """
        if frame.camera == "under":
            self._update_shadow(frame)
            return []
        if frame.camera != "side":
            raise ValueError(f"frame from camera {frame.camera!r}; expected 'under' or 'side'")
        t = frame.timestamp
        shadow = self._shadow_at(t)
        lines = (shadow_lines(shadow, self.side_model, self.light_world, desk_z=self.desk_z,
                              params=self.params) if shadow is not None else ())
        side = observe_side(frame.image, self.side_background, self.side_model, lines,
                            timestamp=t, params=self.params)
        if shadow is None:
            self.rays = [PointingRay.failed("no_data", t)]
            return self.rays
        rays = pair_rays(shadow, side, self.side_model, self.light_world, desk_z=self.desk_z,
                         timestamp=t, params=self.params)
        self.rays = self._filter_rays(rays, t) if self.filtered else rays
        return self.rays

    def _shadow_at(self, t: float) -> ShadowObservation | None:
        """The newest shadow, its desk points predicted to ``t`` when filtering."""
        shadow = self.shadow
        if shadow is None or not (self.filtered and self._shadow_filters):
            return shadow
        ppm = self.params.px_per_m
        arms = []
        for f, a in zip(self._shadow_filters, shadow.arms, strict=True):
            z = f.predict(t) / ppm
            arms.append(replace(a, origin_desk=np.array([z[0], z[1], a.origin_desk[2]]),
                                tip_desk=np.array([z[2], z[3], a.tip_desk[2]])))
        return replace(shadow, arms=tuple(arms))

    def _update_shadow(self, frame: Frame) -> None:
        self.shadow = observe_shadow(frame.image, self.inv_under, self.under_model,
                                     desk_z=self.desk_z, timestamp=frame.timestamp,
                                     params=self.params)
        self.shadow_t = frame.timestamp
        arms = self.shadow.arms
        if len(self._shadow_filters) != len(arms):
            self._shadow_filters = [self._kf(self.params.px_per_m) for _ in arms]
        ppm = self.params.px_per_m
        for f, a in zip(self._shadow_filters, arms, strict=True):
            o, tip = a.origin_desk, a.tip_desk
            f.update(np.array([o[0], o[1], tip[0], tip[1]]) * ppm, frame.timestamp)

    def _filter_rays(self, rays: list[PointingRay], t: float) -> list[PointingRay]:
        if len(self._ray_filters) != len(rays):
            self._ray_filters = [self._kf(self.params.px_per_m) for _ in rays]
        out = []
        ppm, ahead = self.params.px_per_m, t + self.params.latency_s
        for f, r in zip(self._ray_filters, rays, strict=True):
            if not r.ok:
                f.reset()
                out.append(r)
                continue
            f.update(np.concatenate([r.arm_world, r.fingertip_world]) * ppm, t)
            z = f.predict(ahead) / ppm
            arm, tip = z[:3], z[3:]
            d = tip - arm
            d /= np.linalg.norm(d)
            out.append(PointingRay(True, "", ahead, tip, arm, d, desk_cursor(tip, d, self.desk_z),
                                   r.ray_plane_angle, r.tip_mismatch_m, r.arm_source))
        return out
