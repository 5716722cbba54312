"""The side view: the arm in the side camera, searched along the shadow's light rays.

Stage: pointing, 2D analysis of the side frame (the side spotlight and the gesture light
on). The spotlight lights the arm but never the desk, so the empty-desk background is
nearly black and the arm is the region brighter than it by
``side_level * side_full_level``. The side
camera has the desk's front edge, where the user stands, on its **left**: the arm (carried
by the body out of view) enters through the left column. The change image for sub-pixel
edges is the brightness above background over a typical silhouette-edge level
(``side_full_level``), clipped to 1.

:func:`observe_side` analyses one side frame once into a
:class:`~pwb.pointing.observations.SideObservation`. Besides the regions touching the left
border (:func:`analyze_side`) it looks, for each shadow arm, along the gesture light's rays
through the shadow's origin and fingertip, imaged by the side camera
(:class:`~pwb.pointing.observations.LightLines`, computed by the geometry):

- the ray to the shadow's origin meets the arm first (from the light) where the arm casts
  that point of its shadow; its image crosses the arm's silhouette there
  (:func:`first_crossing`): the *crossing*, a point a few centimetres from the shoulder;
- the ray to the shadow's fingertip grazes the real fingertip: the side fingertip is
  searched where its image last leaves the arm (:func:`last_exit`, :func:`local_tip`),
  since farthest-from-origin alone picks the elbow or the body when they lie farther from
  the side origin than the hand;
- the upper arm's two outline edges next to the crossing
  (:func:`pwb.pointing.arm_axis.edge_points`, else :func:`pwb.pointing.limb.limb_edges`
  where profiles leave the image or start on the outline), from which the geometry fits
  the side camera's axis plane (with the shadow's, the upper arm's 3D axis of a bent arm);
  where profiles across the direction to the fingertip find none (a bent arm's upper arm
  runs elsewhere), again along the silhouette's own axis there (:func:`local_direction`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import cv2
import numpy as np

from pwb.config import POINTING, Pointing
from pwb.errors import FrameError
from pwb.pointing.border import BorderAnalysis, analyze_border, bilinear, refine_tip
from pwb.pointing.change_buffer import (
    ROI_MARGIN_PX,
    ChangeBuffer,
    cached_table,
    roi_of,
    zeros_outside,
)
from pwb.pointing.kernels import _f32, edge_points, limb_edges, side_change_into
from pwb.pointing.line_kernels import first_crossing as _first_crossing
from pwb.pointing.line_kernels import last_exit as _last_exit
from pwb.pointing.line_kernels import local_tip as _local_tip
from pwb.pointing.line_kernels import refine_tip as _refine_tip
from pwb.pointing.look_kernels import EDGES, box_bounds, look_steps
from pwb.pointing.look_kernels import look as _look
from pwb.pointing.observations import LightLines, SideArm, SideObservation
from pwb.pointing.projection import model_consts, project_points
from pwb.pointing.region_kernels import side_regions
from pwb.types import CameraModel


def side_change(image: np.ndarray, background: np.ndarray, *,
                params: Pointing = POINTING) -> np.ndarray:
    """(H, W) float32 ``clip((image - background) / side_full_level, 0, 1)``.

    Clipped so that a bright arm's edge ramps from 0 to 1 like a hard edge and the
    sub-pixel crossings of ``side_level`` sit at the silhouette.
    """
    if image.shape != background.shape:
        raise FrameError(f"side frame is {image.shape}, its background {background.shape}; "
                         "record the background at the camera's resolution")
    c = cv2.subtract(np.asarray(image, np.float32), np.asarray(background, np.float32))
    c = cv2.multiply(c, 1.0 / params.side_full_level)
    return cv2.min(cv2.max(c, 0.0), 1.0)


def analyze_side(image: np.ndarray, background: np.ndarray, *,
                 params: Pointing = POINTING, refine_tips: bool = True,
                 buffer: ChangeBuffer | None = None, compiled: bool = True) -> BorderAnalysis:
    """Arms in a side frame: bright regions touching the left column.

    The mask is one comparison with ``background + side_level * side_full_level``; the
    change image is computed only around it (:func:`pwb.pointing.change_buffer.roi_of`), 0
    elsewhere.

    Parameters
    ----------
    image : (H, W) float32
        Side frame (0..1).
    background : (H, W) float32
        The side camera's view of the empty desk under the same lights.
    refine_tips : bool
        False: pixel-level fingertips, to be refined by the caller where needed (see
        :func:`pwb.pointing.border.analyze_border`).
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
        Origins and fingertips in side-camera pixels.
    """
    image = np.asarray(image, np.float32)
    background = np.asarray(background, np.float32)
    if image.shape != background.shape:
        raise FrameError(f"side frame is {image.shape}, its background {background.shape}; "
                         "record the background at the camera's resolution")
    # change > level  <=>  image > background + level * full_level: one comparison
    k = params.side_level * params.side_full_level
    thr = cached_table(background, ("side_thr", k), lambda: background + k)
    margin = ROI_MARGIN_PX + params.side_bridge_px
    box = None  # the mask's bounding box, where known
    if compiled and image.flags.c_contiguous and background.flags.c_contiguous:
        # the mask's box in one read of the frame, mask and change inside it only
        # (pwb.pointing.region_kernels; the same arrays as below)
        box, (rows, cols), change, mask = side_regions(image, background, thr, margin,
                                                       params.side_full_level, buffer)
    else:
        mask = cv2.compare(image, thr, cv2.CMP_GT)
        rows, cols = roi_of(mask, margin)
        change = zeros_outside(image.shape, (rows, cols), buffer)
        if rows.stop > rows.start and cols.stop > cols.start:
            side_change_into(change, image, background, (rows, cols), params.side_full_level)
    return analyze_border(change, mask, "left", level=params.side_level,
                          min_area_px=params.min_area_px, min_segment_px=params.min_segment_px,
                          bridge_px=params.side_bridge_px, join_segments=True,
                          roi=(rows, cols), refine_tips=refine_tips, mask_box=box,
                          change_box=(rows, cols))


def last_exit(change: np.ndarray, line_img: np.ndarray, level: float) -> float | None:
    """Fractional sample index where a sampled image line last leaves the arm.

    The light's ray through the shadow's fingertip grazes the real fingertip and goes on
    to the glass; projected into the side image, the last place it leaves the arm's
    silhouette is next to the fingertip.

    Parameters
    ----------
    change : (H, W) float32
    line_img : (N, 2) float
        Samples of the projected line, ordered from the light to the glass.
    level : float

    Returns
    -------
    index : float or None
    """
    h, w = change.shape
    pts = np.asarray(line_img, np.float64)
    prof = bilinear(change, pts)
    u, v = pts[:, 0], pts[:, 1]
    if not (u.min() >= 0 and u.max() <= w - 1 and v.min() >= 0 and v.max() <= h - 1):
        prof[~((u >= 0) & (u <= w - 1) & (v >= 0) & (v <= h - 1))] = -1.0
    above = np.flatnonzero(prof > level)
    if len(above) == 0 or above[-1] == len(prof) - 1:
        return None
    i = above[-1]
    a, b = prof[i], prof[i + 1]
    return float(i + (a - level) / max(a - b, 1e-9))


def local_tip(change: np.ndarray, near_img: np.ndarray, from_img: np.ndarray, level: float,
              *, radius_px: int = 6) -> np.ndarray | None:
    """The arm pixel near ``near_img`` farthest from ``from_img``, refined to sub-pixel.

    Returns
    -------
    tip_img : (2,) float64 or None
        None when no pixel above ``level`` lies within ``radius_px``.
    """
    h, w = change.shape
    u0, v0 = int(round(near_img[0])), int(round(near_img[1]))
    x0, x1 = max(u0 - radius_px, 0), min(u0 + radius_px + 1, w)
    y0, y1 = max(v0 - radius_px, 0), min(v0 + radius_px + 1, h)
    if x0 >= x1 or y0 >= y1:
        return None
    vv, uu = np.nonzero(change[y0:y1, x0:x1] > level)
    if len(uu) == 0:
        return None
    pts = np.stack([uu + x0, vv + y0], axis=1).astype(np.float64)
    far = pts[np.argmax(np.sum((pts - from_img) ** 2, axis=1))]
    return refine_tip(change, np.asarray(from_img, np.float64), far, level)


def first_crossing(change: np.ndarray, line_img: np.ndarray, level: float,
                   *, margin_px: float = 1.0) -> float | None:
    """Where a sampled image line first crosses the arm: the middle of its first run.

    The light's ray through the shadow's origin meets the arm first (from the light) where
    the arm casts that point of its shadow; projected into the side image it crosses the
    arm's silhouette there, and the middle of the crossing is the arm's axis.

    Parameters
    ----------
    change : (H, W) float32
        The side change image (``BorderAnalysis.change``).
    line_img : (N, 2) float
        Densely sampled points ``(u, v)`` of the projected line, in order from the light.
    level : float
        Edge level of ``change``.
    margin_px : float
        A run touching the image border (within this) is cut by it: no answer.

    Returns
    -------
    index : float or None
        Fractional sample index of the middle of the first run above ``level``; None when
        the line misses the arm or the crossing is cut by the image border.
    """
    h, w = change.shape
    pts = np.asarray(line_img, np.float64)
    prof = bilinear(change, pts)
    u, v = pts[:, 0], pts[:, 1]
    lo, hu, hv = margin_px, w - 1 - margin_px, h - 1 - margin_px
    if not (u.min() >= lo and u.max() <= hu and v.min() >= lo and v.max() <= hv):
        prof[~((u >= lo) & (u <= hu) & (v >= lo) & (v <= hv))] = -1.0
    above = np.flatnonzero(prof > level)
    if len(above) == 0:
        return None
    i0 = above[0]
    gaps = np.flatnonzero(np.diff(above) > 1)
    i1 = above[gaps[0]] if len(gaps) else above[-1]
    if i0 == 0 or i1 == len(prof) - 1 or prof[i0 - 1] < 0 or prof[i1 + 1] < 0:
        return None
    a, b = prof[i0 - 1], prof[i0]
    lo = i0 - 1 + (level - a) / max(b - a, 1e-9)
    a, b = prof[i1], prof[i1 + 1]
    hi = i1 + (a - level) / max(a - b, 1e-9)
    return 0.5 * (lo + hi)


def _at(t: np.ndarray, idx: float) -> float:
    """``t`` linearly interpolated at the fractional sample index ``idx``."""
    i = min(max(math.floor(idx), 0), len(t) - 2)
    return float(t[i] + (idx - i) * (t[i + 1] - t[i]))


def tip_on_line(change: np.ndarray, t: np.ndarray, line_img: np.ndarray,
                from_img: np.ndarray, params: Pointing = POINTING) -> np.ndarray | None:
    """The side fingertip next to the image of the light's ray through the shadow's tip.

    Where the sampled line ``line_img`` (parameters ``t``) last leaves the arm
    (:func:`last_exit`), the arm pixel nearby farthest from ``from_img`` (the upper-arm
    point's image), refined to sub-pixel (:func:`local_tip`).

    Returns
    -------
    tip_img : (2,) float64 or None
    """
    idx = _last_exit(change, line_img, params.side_level)
    if idx is None:
        return None
    i = min(max(math.floor(idx), 0), len(t) - 2)
    near = line_img[i] + (idx - i) * (line_img[i + 1] - line_img[i])
    return _local_tip(change, near, from_img, params.side_level,
                     radius_px=params.side_tip_radius_px)


def axis_edges(change: np.ndarray, start_img: np.ndarray, toward_img: np.ndarray,
               params: Pointing = POINTING) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """The upper arm's two outline edges next to ``start_img`` (for its axis plane).

    Parameters
    ----------
    change : (H, W) float32
        The side change image.
    start_img : (2,) float
        A point on the upper arm (the crossing's image).
    toward_img : (2,) float
        A point farther along the arm (the fingertip): the rough direction.

    Returns
    -------
    (left_img, right_img, dir_img) : ((K, 2), (K, 2), (2,)) float64 or None
        As :func:`pwb.pointing.arm_axis.edge_points`; None when the edges are not found.
        A bent arm's edges are the upper arm's too: with the shadow's they give its 3D
        axis, on which the body model places the shoulder
        (:func:`pwb.pointing.triangulation.triangulate`).
    """
    tx, ty = float(toward_img[0]) - float(start_img[0]), float(toward_img[1]) - float(start_img[1])
    edges = edge_points(change, start_img, np.array([tx, ty]), params.side_level,
                        t_range=params.side_axis_px,
                        half_width_px=params.side_axis_half_width_px)
    if edges is None:  # profiles cut by the image border, or a bent arm's turn
        edges = limb_edges(change, start_img, np.array([tx, ty]), params.side_level,
                           t_range=params.side_axis_px,
                           half_width_px=params.side_axis_half_width_px)
    if edges is None:
        return None
    return edges


def image_bend(side: SideArm) -> float:
    """Angle (rad) between the upper arm's image direction (the midline fitted with its
    edges) and the direction from the crossing to the fingertip; 0 without edges. A bent
    arm shows it (unless it bends along the side camera's line of sight)."""
    if side.axis_dir_img is None or side.crossing_img is None:
        return 0.0
    tx = float(side.tip_img[0]) - float(side.crossing_img[0])
    ty = float(side.tip_img[1]) - float(side.crossing_img[1])
    c = (float(side.axis_dir_img[0]) * tx + float(side.axis_dir_img[1]) * ty) / max(
        math.hypot(tx, ty), 1e-9)
    return math.acos(min(1.0, abs(c)))


def local_direction(change: np.ndarray, at_img: np.ndarray, level: float,
                    radius_px: float) -> np.ndarray | None:
    """(2,) unit principal axis of the silhouette (``change > level``) within ``radius_px``
    of ``at_img``: a limb's direction there, whichever way it runs (the sign is arbitrary).
    None when fewer than 10 pixels are on it or it is round (the two moments within 20 %).
    """
    h, w = change.shape
    x0, y0 = float(at_img[0]), float(at_img[1])
    r = int(math.ceil(radius_px))
    xa, xb = max(int(x0) - r, 0), min(int(x0) + r + 2, w)
    ya, yb = max(int(y0) - r, 0), min(int(y0) + r + 2, h)
    if xa >= xb or ya >= yb:
        return None
    ys, xs = np.nonzero(change[ya:yb, xa:xb] > level)
    dx, dy = xs + (xa - x0), ys + (ya - y0)
    keep = dx * dx + dy * dy <= radius_px * radius_px
    if keep.sum() < 10:
        return None
    dx, dy = dx[keep], dy[keep]
    dx, dy = dx - dx.mean(), dy - dy.mean()
    evals, evecs = np.linalg.eigh(np.array([[dx @ dx, dx @ dy], [dx @ dy, dy @ dy]]))
    if evals[1] < 1.2 * max(evals[0], 1e-9):
        return None
    return evecs[:, 1]


def look_along(regions: BorderAnalysis, lines: LightLines, side_model: CameraModel, *,
               params: Pointing = POINTING, compiled: bool = True) -> SideArm:
    """One shadow arm in the side view: crossing, fingertip and upper-arm edges.

    Parameters
    ----------
    regions : BorderAnalysis
        From :func:`analyze_side` with ``refine_tips=False``, at least one arm (its first
        is the side arm) and its change image.
    lines : LightLines
        The shadow arm's light rays in side pixels.
    side_model : CameraModel
        The side camera: the crossing's 3D point on the light's ray is projected with it
        (the upper-arm point's exact image, where the edges are searched from).
    compiled : bool
        The crossing, the fingertip and the edges in one compiled call
        (:func:`pwb.pointing.look_kernels.look`; False: step by step, the reference; the
        same result).

    Returns
    -------
    SideArm
    """
    change = regions.change
    side_arm = regions.arms[0]
    origin_img = np.asarray(side_arm.origin_img, np.float64)
    fast = model_consts(side_model)[8] if compiled else None
    if fast is not None:
        return _look_compiled(change, side_arm, origin_img, lines, fast, params,
                              regions.change_box)
    crossing_t = crossing_img = None
    idx = _first_crossing(change, lines.origin_img, params.side_level)
    if idx is not None:
        crossing_t = _at(lines.t, idx)
        crossing_img = project_points(side_model, lines.origin_point(crossing_t))[0]
    from_img = crossing_img if crossing_img is not None else origin_img
    tip_img = tip_on_line(change, lines.t, lines.tip_img, from_img, params)
    if tip_img is None:  # the region's farthest point, refined only now that it is used
        tip_img = _refine_tip(change, origin_img, np.asarray(side_arm.tip_img, np.float64),
                             params.side_level, reach_px=4.0 + params.side_bridge_px)
    edges = None
    if crossing_img is not None:
        edges = axis_edges(change, crossing_img, tip_img, params)
        if edges is None:
            edges = _along_silhouette(change, crossing_img, tip_img, params)
    left, right, axis_dir = edges if edges is not None else (None, None, None)
    return SideArm(origin_img, tip_img, crossing_t, crossing_img, left, right, axis_dir)


def _along_silhouette(change: np.ndarray, crossing_img: np.ndarray, tip_img: np.ndarray,
                      params: Pointing):
    """:func:`look_along`'s edges where :func:`axis_edges` toward the fingertip finds
    none: a bent arm, across the direction to the fingertip the profiles cut the upper
    arm lengthwise; again along the silhouette's own axis there."""
    d = local_direction(change, crossing_img, params.side_level,
                        params.side_axis_half_width_px)
    if d is None:
        return None
    if d @ (tip_img - crossing_img) < 0:
        d = -d
    return axis_edges(change, crossing_img, crossing_img + d, params)


def _look_compiled(change: np.ndarray, side_arm, origin_img: np.ndarray, lines: LightLines,
                   fast: tuple, params: Pointing, box: tuple[slice, slice] | None = None
                   ) -> SideArm:
    """:func:`look_along` by :func:`pwb.pointing.look_kernels.look` (the same steps;
    the reference's fallbacks where it finds no edges)."""
    fx, fy, cx, cy, k, R, tv = fast
    region_tip = side_arm.tip_img
    crossed, ct, cu, cv, tx, ty, state, el, er, ux, uy = _look(
        _f32(change), lines.origin_img, lines.tip_img, lines.t, lines.light_world,
        lines.origin_desk, R, tv, fx, fy, cx, cy, k, float(params.side_level),
        int(params.side_tip_radius_px), float(origin_img[0]), float(origin_img[1]),
        float(region_tip[0]), float(region_tip[1]),
        *look_steps(params), *box_bounds(change, box))
    tip_img = np.array([tx, ty])
    if not crossed:
        return SideArm(origin_img, tip_img)
    crossing_img = np.array([cu, cv])
    if state == EDGES:
        edges = (el, er, np.array([ux, uy]))
    else:  # as axis_edges goes on where edge_points finds none, then the silhouette's axis
        edges = limb_edges(change, crossing_img, tip_img - crossing_img, params.side_level,
                           t_range=params.side_axis_px,
                           half_width_px=params.side_axis_half_width_px)
        if edges is None:
            edges = _along_silhouette(change, crossing_img, tip_img, params)
    left, right, axis_dir = edges if edges is not None else (None, None, None)
    return SideArm(origin_img, tip_img, ct, crossing_img, left, right, axis_dir)


def region_labels(change: np.ndarray, params: Pointing = POINTING) -> np.ndarray:
    """(H, W) int32 connected regions of ``change > side_level``, bridged by
    ``side_bridge_px`` as the side regions are; 0 off the arm."""
    mask = (change > params.side_level).astype(np.uint8)
    k = 2 * params.side_bridge_px + 1
    mask = cv2.dilate(mask, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (k, k)))
    _, labels = cv2.connectedComponents(mask, connectivity=8)
    return labels


def observe_side(image: np.ndarray, background: np.ndarray, side_model: CameraModel,
                 lines: Sequence[LightLines | None] = (), *, timestamp: float = 0.0,
                 params: Pointing = POINTING) -> SideObservation:
    """One side frame analysed, once, for the shadow arms given by their light lines.

    Parameters
    ----------
    image, background : (H, W) float32
        As :func:`analyze_side`.
    side_model : CameraModel
        The calibrated side camera.
    lines : sequence of (LightLines or None)
        One per shadow arm (:func:`pwb.pointing.triangulation.light_lines`); None for an
        arm that is not triangulated (it gets no :class:`SideArm`).
    timestamp : float
        The frame's exposure time (s).

    Returns
    -------
    SideObservation
        ``arms`` all None when the side view shows no arm; ``region_labels`` when more
        than one arm was searched for.
    """
    regions = analyze_side(image, background, params=params, refine_tips=False)
    return side_along(regions, side_model, lines, timestamp=timestamp, params=params)


def side_along(regions: BorderAnalysis, side_model: CameraModel,
               lines: Sequence[LightLines | None] = (), *, timestamp: float = 0.0,
               params: Pointing = POINTING) -> SideObservation:
    """The second half of :func:`observe_side`: the regions of
    ``analyze_side(..., refine_tips=False)`` searched along each shadow arm's light lines
    (:func:`look_along`)."""
    if not regions.arms:
        return SideObservation(regions, tuple(None for _ in lines), None, timestamp)
    arms = tuple(None if ln is None else look_along(regions, ln, side_model, params=params)
                 for ln in lines)
    labels = (region_labels(regions.change, params)
              if sum(a is not None for a in arms) > 1 else None)
    return SideObservation(regions, arms, labels, timestamp)
