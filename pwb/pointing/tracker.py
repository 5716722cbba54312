"""The gesture loop: frames from both cameras in, filtered pointing rays out.

Stage: pointing, wiring. :class:`PointingTracker` takes frames in arrival order from the
under-desk camera (shadow frames under the gesture light) and the side camera, each with
its own timestamp (the cameras are not synchronised). Each shadow frame updates a
constant-velocity filter of every arm's shadow origin and fingertip on the desk; each side
frame predicts those to its own exposure time, triangulates them against its image
(:func:`pwb.pointing.triangulation.triangulate_arm`), filters the 3D fingertip and
upper-arm point and predicts them ahead by ``latency_s``. So one ray comes out per side
frame, describing the arm at the side frame's time plus the latency.

Several arms: the shadows of two arms separate easily, the side views often merge (the
paper's limitation). Each shadow arm is triangulated on its own (the light's rays find its
points in the side image); where the side image shows fewer separate arms than the shadow,
or one side region serves two shadows, every arm is reported ``ambiguous``.
"""

from __future__ import annotations

import math

import cv2
import numpy as np

from pwb.config import POINTING, Pointing
from pwb.pointing.arm_shadow import analyze_shadow, shadow_reference
from pwb.pointing.border import BorderAnalysis
from pwb.pointing.filters import ConstantVelocityKalman
from pwb.pointing.ray import PointingRay, desk_cursor
from pwb.pointing.side_view import analyze_side
from pwb.pointing.triangulation import triangulate_arm, unproject_desk
from pwb.types import CameraModel, Frame


def pair_rays(shadow: BorderAnalysis, side: BorderAnalysis, shadow_desk: list,
              side_model: CameraModel, light_world: np.ndarray, *, desk_z: float = 0.0,
              timestamp: float = 0.0, widths_m: list[float] | None = None,
              params: Pointing = POINTING, side_tips_refined: bool = True
              ) -> list[PointingRay]:
    """Rays of every arm from one shadow analysis and one side analysis.

    Parameters
    ----------
    shadow, side : BorderAnalysis
        From :func:`analyze_shadow` and :func:`analyze_side` (the side one keeps its
        change image).
    shadow_desk : list of ((3,), (3,))
        Each shadow arm's origin and fingertip on the glass (possibly filtered).
    widths_m : list of float, optional
        Each shadow arm's width across itself where it touches the border (m); wider than
        ``max_border_width_m`` is two arms side by side, merged into one region.
    side_tips_refined : bool
        False: ``side`` came from ``analyze_side(..., refine_tips=False)``; its fingertip is
        refined only where the triangulation uses it (see :func:`triangulate_arm`).

    Returns
    -------
    rays : list of PointingRay
        One per shadow arm, or one failed ray saying why there is none.
    """
    if shadow.merged:
        return [PointingRay.failed("ambiguous", timestamp)]
    if not shadow.arms:
        reason = "no_shadow_arm" if side.arms else shadow.reason or "no_arm"
        return [PointingRay.failed(reason, timestamp)]
    if not side.arms:
        return [PointingRay.failed("no_side_arm", timestamp)]
    rays = []
    if widths_m is not None and max(widths_m) > params.max_border_width_m:
        return [PointingRay.failed("ambiguous", timestamp) for _ in shadow.arms]
    for arm, (o_desk, f_desk) in zip(shadow.arms, shadow_desk, strict=True):
        if arm.length_px < params.min_length_px:
            rays.append(PointingRay.failed("too_short", timestamp))
            continue
        side_arm = side.arms[0]
        rays.append(triangulate_arm(o_desk, f_desk, side_arm.origin_img, side_arm.tip_img,
                                    side_model, light_world, side_change=side.change,
                                    desk_z=desk_z, timestamp=timestamp, params=params,
                                    refine_side_tip=not side_tips_refined))
    if len(rays) > 1 and not _separate(side, rays, side_model, params):
        return [PointingRay.failed("ambiguous", timestamp) for _ in rays]
    return rays


def _separate(side: BorderAnalysis, rays: list[PointingRay], side_model: CameraModel,
              params: Pointing) -> bool:
    """Every ok ray's points lie in one side region of their own (no region serves two)."""
    mask = (side.change > params.side_level).astype(np.uint8)
    k = 2 * params.side_bridge_px + 1
    mask = cv2.dilate(mask, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (k, k)))
    _, labels = cv2.connectedComponents(mask, connectivity=8)
    h, w = labels.shape
    used = set()
    for r in rays:
        if not r.ok:
            return False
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
        self.shadow: BorderAnalysis | None = None
        self.shadow_t = 0.0
        self._shadow_desk: list = []
        self._widths: list[float] = []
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
        # the side fingertip is refined only where the triangulation keeps it
        side = analyze_side(frame.image, self.side_background, params=self.params,
                            refine_tips=False)
        t = frame.timestamp
        if self.shadow is None:
            self.rays = [PointingRay.failed("no_data", t)]
            return self.rays
        desk = self._shadow_desk
        if self.filtered and self._shadow_filters:
            ppm = self.params.px_per_m
            desk = []
            for f, (o, tip) in zip(self._shadow_filters, self._shadow_desk, strict=True):
                z = f.predict(t) / ppm
                desk.append((np.array([z[0], z[1], o[2]]), np.array([z[2], z[3], tip[2]])))
        rays = pair_rays(self.shadow, side, desk, self.side_model, self.light_world,
                         desk_z=self.desk_z, timestamp=t, widths_m=self._widths,
                         params=self.params, side_tips_refined=False)
        self.rays = self._filter_rays(rays, t) if self.filtered else rays
        return self.rays

    def _update_shadow(self, frame: Frame) -> None:
        self.shadow = analyze_shadow(frame.image, self.inv_under, params=self.params)
        self.shadow_t = frame.timestamp
        arms = self.shadow.arms
        # origin, tip and the touching segment's two ends of every arm, in one call
        pts = (unproject_desk(self.under_model, np.vstack(
            [np.vstack([a.origin_img, a.tip_img, a.segment_img]) for a in arms]), self.desk_z)
            if arms else np.zeros((0, 3)))
        self._shadow_desk = [(pts[4 * i], pts[4 * i + 1]) for i in range(len(arms))]
        self._widths = []
        for i in range(len(arms)):
            (ox, oy, oz), (tx, ty, tz), (ax, ay, az), (bx, by, bz) = pts[4 * i:4 * i + 4].tolist()
            dx, dy, dz = tx - ox, ty - oy, tz - oz
            ex, ey, ez = bx - ax, by - ay, bz - az
            nd = max(math.sqrt(dx * dx + dy * dy + dz * dz), 1e-9)
            ne = math.sqrt(ex * ex + ey * ey + ez * ez)
            # the shadow's width across itself: the border cuts an oblique arm long
            c = (ex * dx + ey * dy + ez * dz) / (max(ne, 1e-9) * nd)
            self._widths.append(ne * math.sqrt(max(0.0, 1 - c * c)))
        if len(self._shadow_filters) != len(self._shadow_desk):
            self._shadow_filters = [self._kf(self.params.px_per_m) for _ in self._shadow_desk]
        ppm = self.params.px_per_m
        for f, (o, tip) in zip(self._shadow_filters, self._shadow_desk, strict=True):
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
