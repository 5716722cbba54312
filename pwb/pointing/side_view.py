"""The arm in the side camera: origin at the left border and fingertip, in pixels.

Stage: pointing, 2D analysis of the side frame (the side spotlight and the gesture light
on). The spotlight lights the arm but never the desk, so the empty-desk background is
nearly black and the arm is the region brighter than it by
``side_level * side_full_level``. The side
camera has the desk's front edge, where the user stands, on its **left**: the arm (carried
by the body out of view) enters through the left column. The change image for sub-pixel
edges is the brightness above background over a typical silhouette-edge level
(``side_full_level``), clipped to 1.
"""

from __future__ import annotations

import cv2
import numpy as np

from pwb.config import POINTING, Pointing
from pwb.errors import FrameError
from pwb.pointing.border import BorderAnalysis, analyze_border, bilinear, refine_tip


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
                 params: Pointing = POINTING, refine_tips: bool = True) -> BorderAnalysis:
    """Arms in a side frame: bright regions touching the left column.

    The mask is one comparison with ``background + side_level * side_full_level``; the
    change image is computed only around it (:func:`pwb.pointing.arm_shadow.roi_of`), 0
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

    Returns
    -------
    BorderAnalysis
        Origins and fingertips in side-camera pixels.
    """
    from pwb.pointing.arm_shadow import ROI_MARGIN_PX, _cached, roi_of

    image = np.asarray(image, np.float32)
    background = np.asarray(background, np.float32)
    if image.shape != background.shape:
        raise FrameError(f"side frame is {image.shape}, its background {background.shape}; "
                         "record the background at the camera's resolution")
    # change > level  <=>  image > background + level * full_level: one comparison
    k = params.side_level * params.side_full_level
    mask = cv2.compare(image, _cached(background, ("side_thr", k), lambda: background + k),
                       cv2.CMP_GT)
    rows, cols = roi_of(mask, ROI_MARGIN_PX + params.side_bridge_px)
    change = np.zeros(image.shape, np.float32)  # calloc: only the box's pages are touched
    change[rows, cols] = side_change(image[rows, cols], background[rows, cols], params=params)
    return analyze_border(change, mask, "left", level=params.side_level,
                          min_area_px=params.min_area_px, min_segment_px=params.min_segment_px,
                          bridge_px=params.side_bridge_px, join_segments=True,
                          roi=(rows, cols), refine_tips=refine_tips)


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
