"""The shadow view: the arms' shadows in the under-desk camera, on the desk.

Stage: pointing, 2D analysis of the shadow frame (one ceiling light on, the rig's
``ceiling.gesture_light``). Regions of change come from background subtraction and a
threshold: the frame divided by the empty-desk background under the same light is ~1 on
the lit desk and ~0 in a hard shadow, so ``change = 1 - frame / background`` and one
level (half the lit value, the true edge of a box-filtered hard shadow) serves the whole
desk despite the light's fall-off and the vignetting. The user stands at the desk's front
edge, which the view from below shows as the image's **top** row (see :mod:`pwb.types`);
:func:`pwb.pointing.border.analyze_border` finds the origin and the fingertip there, and
:func:`observe_shadow` carries them onto the glass with the under-desk camera model: the
frame's :class:`~pwb.pointing.observations.ShadowObservation`, the only thing later
stages read of it.
"""

from __future__ import annotations

import math

import cv2
import numpy as np

from pwb.config import POINTING, Pointing
from pwb.errors import FrameError
from pwb.pointing.border import ArmObservation, BorderAnalysis, analyze_border
from pwb.pointing.change_buffer import (
    ROI_MARGIN_PX,
    ChangeBuffer,
    cached_table,
    roi_of,
    zeros_outside,
)
from pwb.pointing.hand_kernels import far_end_fingers
from pwb.pointing.kernels import limb_edges, shadow_change_into
from pwb.pointing.observations import ShadowArm, ShadowObservation
from pwb.pointing.projection import unproject_desk
from pwb.pointing.region_kernels import shadow_regions
from pwb.types import CameraModel


def shadow_reference(background: np.ndarray, *, params: Pointing = POINTING) -> np.ndarray:
    """Precompute ``1 / background`` for :func:`analyze_shadow` (0 where unusable).

    Unusable pixels (darker than ``min_background``: off the lit desk) read as unchanged.

    Parameters
    ----------
    background : (H, W) float
        The empty desk under the gesture light (a frame, or a mean of several).

    Returns
    -------
    inv_background : (H, W) float32
    """
    bg = np.asarray(background, np.float32)
    if bg.ndim != 2:
        raise FrameError(f"background must be a (H, W) image, got shape {bg.shape}")
    inv = np.zeros_like(bg)
    ok = bg > params.min_background
    inv[ok] = 1.0 / bg[ok]
    return inv


def shadow_change(image: np.ndarray, inv_background: np.ndarray) -> np.ndarray:
    """(H, W) float32 ``1 - image / background`` (0 where the background is unusable).

    1 in full shadow, 0 on the lit desk; not clipped (noise may leave [0, 1] a little).
    """
    if image.shape != inv_background.shape:
        raise FrameError(f"shadow frame is {image.shape}, its background {inv_background.shape};"
                         " record the background at the camera's resolution")
    c = cv2.multiply(np.asarray(image, np.float32), inv_background)
    return cv2.subtract(_usable(inv_background), c)


def _usable(inv_background: np.ndarray) -> np.ndarray:
    """1 where the background is usable, else 0 (cached on the array)."""
    return cached_table(inv_background, "usable",
                        lambda: (inv_background > 0).astype(np.float32))


def analyze_shadow(image: np.ndarray, inv_background: np.ndarray, *,
                   params: Pointing = POINTING, buffer: ChangeBuffer | None = None,
                   compiled: bool = True) -> BorderAnalysis:
    """Arms in a shadow frame: regions of change touching the top row.

    The mask ``change > level`` is one comparison with a per-camera table
    (``image < (1 - level) * background``); the change image itself is computed only
    around the mask (:func:`roi_of`), 0 elsewhere.

    Parameters
    ----------
    image : (H, W) float32
        Shadow frame (0..1).
    inv_background : (H, W) float32
        From :func:`shadow_reference`.
    buffer : ChangeBuffer, optional
        Where the change image and the mask are built (overwritten by the next call with
        it); else new arrays.
    compiled : bool
        The mask's box, the mask and the change image by
        :mod:`pwb.pointing.region_kernels` (False: by OpenCV over the whole frame, the
        reference; the same arrays).

    Returns
    -------
    BorderAnalysis
        Origins and fingertips in under-camera pixels.
    """
    image = np.asarray(image, np.float32)
    if image.shape != inv_background.shape:
        raise FrameError(f"shadow frame is {image.shape}, its background "
                         f"{inv_background.shape}; record the background at the camera's "
                         "resolution")
    level = 1.0 - params.shadow_level

    def table():
        thr = np.full_like(inv_background, -1.0)
        ok = inv_background > 0
        thr[ok] = (1.0 - level) / inv_background[ok]
        return thr

    thr = cached_table(inv_background, ("thr", level), table)
    box = None  # the mask's bounding box, where known
    if compiled and image.flags.c_contiguous and inv_background.flags.c_contiguous:
        # the mask's box in one read of the frame, mask and change inside it only
        # (pwb.pointing.region_kernels; the same arrays as below)
        box, (rows, cols), change, mask = shadow_regions(image, inv_background, thr,
                                                         ROI_MARGIN_PX, buffer)
    else:
        mask = cv2.compare(image, thr, cv2.CMP_LT)
        rows, cols = roi_of(mask, ROI_MARGIN_PX)
        change = zeros_outside(image.shape, (rows, cols), buffer)
        if rows.stop > rows.start and cols.stop > cols.start:
            shadow_change_into(change, image, inv_background, (rows, cols))
    return analyze_border(change, mask, "top", level=level,
                          min_area_px=params.min_area_px, min_segment_px=params.min_segment_px,
                          roi=(rows, cols), mask_box=box, change_box=(rows, cols))


def shadow_points_desk(arm: ArmObservation, under_model: CameraModel,
                       desk_z: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Shadow origin and fingertip on the glass.

    Parameters
    ----------
    arm : ArmObservation
        From :func:`analyze_shadow` (under-camera pixels).
    under_model : CameraModel
        The under-desk camera (its calibration, or the backend's nominal model).
    desk_z : float
        Height of the glass (m).

    Returns
    -------
    origin_desk, tip_desk : (3,) float64
        World metres, on the plane ``z = desk_z``.
    """
    pts = unproject_desk(under_model, np.stack([arm.origin_img, arm.tip_img]), desk_z)
    return pts[0], pts[1]


def observe_shadow(image: np.ndarray, inv_background: np.ndarray, under_model: CameraModel,
                   *, desk_z: float = 0.0, timestamp: float = 0.0,
                   params: Pointing = POINTING) -> ShadowObservation:
    """One shadow frame analysed: its arms in pixels and on the glass.

    Parameters
    ----------
    image : (H, W) float32
        Shadow frame (0..1).
    inv_background : (H, W) float32
        From :func:`shadow_reference`.
    under_model : CameraModel
        The under-desk camera.
    desk_z : float
        Height of the glass (m).
    timestamp : float
        The frame's exposure time (s), stamped on the result.

    Returns
    -------
    ShadowObservation
    """
    return shadow_on_desk(analyze_shadow(image, inv_background, params=params), under_model,
                          desk_z=desk_z, timestamp=timestamp, params=params)


def shadow_on_desk(analysis: BorderAnalysis, under_model: CameraModel, *, desk_z: float = 0.0,
                   timestamp: float = 0.0, params: Pointing = POINTING) -> ShadowObservation:
    """The second half of :func:`observe_shadow`: an :func:`analyze_shadow` result carried
    onto the glass (origins, fingertips as the hand model finds them, widths at the
    border). The observation keeps the analysis' change image (``change``): valid until
    the next shadow frame is analysed into the same buffer."""
    regions = analysis.arms
    if len(regions) > 1 and any(r.length_px >= params.min_length_px for r in regions):
        # a region too short to triangulate beside one that is not is a fragment of an
        # arm's shadow that the border cuts off (a bent arm's upper arm leaving the image
        # and its forearm coming back), not another user's arm: dropped, so that the arm
        # is triangulated as one user's
        regions = tuple(r for r in regions if r.length_px >= params.min_length_px)
    # origin, tip and the touching segment's two ends of every arm, in one call
    # (and a pixel beside the tip: the scale there)
    img = []
    for a in regions:
        (tx, ty), (sa, sb) = a.tip_img.tolist(), a.segment_img.tolist()
        img += [a.origin_img.tolist(), [tx, ty], sa, sb, [tx + 1.0, ty]]
    pts = (unproject_desk(under_model, np.array(img, np.float64), desk_z) if regions
           else np.zeros((0, 3)))
    arms = []
    for i, region in enumerate(regions):
        (ox, oy, oz), (tx, ty, tz), (ax, ay, az), (bx, by, bz) = pts[5 * i:5 * i + 4].tolist()
        dx, dy, dz = tx - ox, ty - oy, tz - oz
        ex, ey, ez = bx - ax, by - ay, bz - az
        nd = max(math.sqrt(dx * dx + dy * dy + dz * dz), 1e-9)
        ne = math.sqrt(ex * ex + ey * ey + ez * ez)
        # the shadow's width across itself: the border cuts an oblique arm long
        c = (ex * dx + ey * dy + ez * dz) / (max(ne, 1e-9) * nd)
        tip_desk, centre_desk, middle_off = pts[5 * i + 1], None, None
        wide = far_end = False
        if analysis.change is not None:
            # the hand modelled: a flat hand's middle fingertip (and where its
            # centreline leaves the shadow: a fist's front centre)
            px, py, pz = pts[5 * i + 4].tolist()
            mpp = max(math.sqrt((px - tx) ** 2 + (py - ty) ** 2 + (pz - tz) ** 2),
                      1e-9)  # m per px
            b0, b1 = params.hand_centre_back_m
            t0, t1 = params.hand_thumb_back_m
            tip_px, centre, wide, middle_px = far_end_fingers(
                analysis.change, region.tip_img, region.tip_img - region.origin_img,
                1.0 - params.shadow_level, back_px=(b0 / mpp, b1 / mpp),
                half_width_px=params.hand_half_width_m / mpp,
                max_shift_px=params.hand_max_shift_m / mpp,
                min_width_px=params.hand_min_width_m / mpp,
                index_frac=params.hand_index_frac, thumb_back_px=(t0 / mpp, t1 / mpp))
            if tip_px is not None:
                pts_px = [tip_px, centre if centre is not None else region.tip_img]
                if middle_px is not None:
                    pts_px.append(middle_px)
                both = unproject_desk(under_model, np.stack(pts_px), desk_z)
                tip_desk, centre_desk = both[0], both[1]
                middle_off = both[2] - both[0] if middle_px is not None else None
                far_end = True
            elif wide:  # no far end found: a fist's tip is its extreme point, a corner
                # of its front; its front's centre where the centreline leaves it as far
                # forward (far_end_tips)
                centre_desk = (tip_desk if centre is None else
                               unproject_desk(under_model, centre[None], desk_z)[0])
        width = ne * math.sqrt(max(0.0, 1 - c * c))
        if width > params.max_border_width_m and analysis.change is not None:
            width = min(width, _stretch_width(analysis.change, region, pts[5 * i + 2],
                                              pts[5 * i + 3], under_model, desk_z, params))
        arms.append(ShadowArm(region, pts[5 * i], tip_desk, width, wide, centre_desk,
                              far_end, middle_off))
    return ShadowObservation(tuple(arms), analysis.merged, analysis.untouched, analysis.reason,
                             timestamp, analysis.change)


def _stretch_width(change: np.ndarray, region, seg_a: np.ndarray, seg_b: np.ndarray,
                   under_model: CameraModel, desk_z: float, params: Pointing) -> float:
    """The width (m) across a shadow's straight stretch next to the border of its
    touching segment ``seg_a``-``seg_b`` (desk points): a bent arm's forearm or upper arm
    crosses the border along its own direction, not along the line to the tip. Infinite
    where the stretch is not found (two arms side by side: no two edges within
    ``border_stretch_half_width_px`` of its middle).

    Where that stretch is not found or is still too wide (a bent arm entering with its
    elbow at the border: forearm and upper arm overlap there), the width of a one-limb
    stretch ``border_far_stretch_px`` farther in (:func:`_far_stretch_width`)."""
    edges = limb_edges(change, region.origin_img, region.tip_img - region.origin_img,
                       1.0 - params.shadow_level, t_range=params.shadow_axis_px, step_px=2.0,
                       half_width_px=params.border_stretch_half_width_px)
    width = math.inf
    if edges is not None:
        o = np.asarray(region.origin_img, np.float64)
        a, b = unproject_desk(under_model, np.stack([o, o + 10.0 * edges[2]]), desk_z)
        d, e = b - a, np.asarray(seg_b, np.float64) - np.asarray(seg_a, np.float64)
        nd, ne = math.sqrt(float(d @ d)), math.sqrt(float(e @ e))
        c = float(d @ e) / max(nd * ne, 1e-12)
        width = ne * math.sqrt(max(0.0, 1 - c * c))
    if width > params.max_border_width_m:
        width = min(width, _far_stretch_width(change, region, under_model, desk_z, params))
    return width


def _far_stretch_width(change: np.ndarray, region, under_model: CameraModel, desk_z: float,
                       params: Pointing) -> float:
    """The median width (m, on the glass) across the shadow's straight one-limb stretch
    ``border_far_stretch_px`` from the border along the line to its tip (its edge pairs,
    found within ``border_stretch_half_width_px`` of its middle).

    Infinite where none is found or it is not one limb (``border_far_*`` in
    :class:`pwb.config.Pointing`): wider than a forearm's shadow, its width changing
    along it (two converging arms' shadows merged into one run), or shadow beside it (the
    other arm of two side by side)."""
    level = 1.0 - params.shadow_level
    edges = limb_edges(change, region.origin_img, region.tip_img - region.origin_img,
                       level, t_range=params.border_far_stretch_px, step_px=2.0,
                       half_width_px=params.border_stretch_half_width_px)
    if edges is None:
        return math.inf
    left, right = edges[0], edges[1]
    k = len(left)
    across = right - left
    w_px = np.linalg.norm(across, axis=1)
    taper = np.polyfit(2.0 * np.arange(k), w_px, 1)[0] if k > 1 else 0.0
    if abs(taper) > params.border_far_max_taper:
        return math.inf
    # shadow beside the stretch, either side, on each profile
    unit = across / np.maximum(w_px, 1e-9)[:, None]
    g0, g1 = params.border_far_beside_px
    ss = np.arange(g0, g1 + 1e-9, 0.5)
    h, w = change.shape
    img = change if change.dtype == np.float32 else change.astype(np.float32)
    beside = np.zeros(k, bool)
    for start, sgn in ((left, -1.0), (right, 1.0)):
        X = start[:, 0, None] + sgn * ss[None] * unit[:, 0, None]
        Y = start[:, 1, None] + sgn * ss[None] * unit[:, 1, None]
        inside = (X >= 0) & (X <= w - 1) & (Y >= 0) & (Y <= h - 1)
        val = cv2.remap(img, X.astype(np.float32), Y.astype(np.float32), cv2.INTER_LINEAR,
                        borderMode=cv2.BORDER_CONSTANT, borderValue=0.0)
        beside |= ((val > level) & inside).any(axis=1)
    if beside.mean() > params.border_far_max_beside:
        return math.inf
    pts = unproject_desk(under_model, np.concatenate([left, right]), desk_z)
    width = float(np.median(np.linalg.norm(pts[:k] - pts[k:], axis=1)))
    return width if width <= params.border_far_max_width_m else math.inf


def shadow_axis_edges(shadow: ShadowObservation, index: int, under_model: CameraModel, *,
                      desk_z: float = 0.0, params: Pointing = POINTING
                      ) -> tuple[np.ndarray | None, np.ndarray | None]:
    """The edges of one shadow arm's straight stretch next to the border, on the glass.

    Measured on demand (only a bent arm needs them) in the shadow's change image
    (``ShadowObservation.change``) by :func:`pwb.pointing.limb.limb_edges`: with the light
    they give the plane holding that limb's axis (the upper arm's, or the forearm's where
    the upper arm's shadow falls off the desk).

    Returns
    -------
    (left_desk, right_desk) : ((K, 3), (K, 3)) float64, or (None, None)
        Paired by profile; None when the edges are not found or the change image is gone.
    """
    region = shadow.arms[index].region
    if shadow.change is None:
        return None, None
    edges = limb_edges(shadow.change, region.origin_img, region.tip_img - region.origin_img,
                       1.0 - params.shadow_level, t_range=params.shadow_axis_px, step_px=2.0,
                       half_width_px=params.shadow_axis_half_width_px, iterations=1)
    if edges is None:
        return None, None
    k = len(edges[0])
    e = unproject_desk(under_model, np.concatenate(edges[:2]), desk_z)
    return e[:k], e[k:]
