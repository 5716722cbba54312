"""Border-touching regions: the arm's origin and fingertip in one camera image.

Stage: pointing, 2D analysis shared by the shadow view (:mod:`pwb.pointing.arm_shadow`)
and the side view (:mod:`pwb.pointing.side_view`). The caller turns its frame into a
*normalised change image* ``c`` (0 = unchanged, 1 = fully changed: fully shadowed, or as
bright as the arm) and a change mask; this module does what the paper does with it:

1. take the regions of change (external contours, OpenCV);
2. keep those that touch the image border the user stands at (the under-desk camera's top
   row, the side camera's left column);
3. the arm's origin is the middle of the touching segment, refined to sub-pixel by where
   ``c`` crosses ``level`` along the border;
4. the fingertip is the contour point farthest from the origin, refined to sub-pixel along
   the origin-fingertip line (where ``c`` falls through ``level``) and across it (the
   ``c``-weighted centre of a short profile).

Several touching regions, or one region touching the border in several places, are
reported as such: two arms (or two users) must not be merged into one wrong ray.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np

#: Borders of an image: the row or column the user's arm enters through.
BORDERS = ("top", "left")


@dataclass(frozen=True)
class ArmObservation:
    """One arm found in one camera image (pixels, ``(u, v)`` as in :mod:`pwb.types`).

    Attributes
    ----------
    origin_img : (2,) float64
        Middle of the segment where the region touches the border (sub-pixel).
    tip_img : (2,) float64
        Contour point farthest from the origin (sub-pixel).
    segment_img : (2, 2) float64
        Ends of the touching segment along the border.
    area_px : int
        Pixels in the region.
    """

    origin_img: np.ndarray
    tip_img: np.ndarray
    segment_img: np.ndarray
    area_px: int

    @property
    def length_px(self) -> float:
        return float(np.linalg.norm(self.tip_img - self.origin_img))


@dataclass(frozen=True)
class BorderAnalysis:
    """Every border-touching region of one image.

    Attributes
    ----------
    arms : tuple of ArmObservation
        One per region that touches the border once, left to right (top border) or top to
        bottom (left border) by origin.
    merged : int
        Regions that touch the border in more than one segment (two arms merged).
    untouched : int
        Regions of change large enough to matter that do not touch the border (an object,
        a hand reaching in from elsewhere).
    reason : str
        ``""`` when at least one arm was found, else why not (see :mod:`pwb.pointing.ray`).
    """

    arms: tuple[ArmObservation, ...]
    merged: int = 0
    untouched: int = 0
    reason: str = ""
    #: (H, W) float32 the normalised change image the analysis ran on (for later sampling).
    change: np.ndarray | None = field(default=None, repr=False, compare=False)


def bilinear(img: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """Sample ``img`` (H, W) at (N, 2) ``(u, v)`` points, clamped to the image."""
    h, w = img.shape
    u = np.clip(pts[:, 0], 0, w - 1.001)
    v = np.clip(pts[:, 1], 0, h - 1.001)
    u0, v0 = u.astype(np.intp), v.astype(np.intp)
    a, b = u - u0, v - v0
    i = v0 * w + u0
    flat = img.ravel()
    top = flat[i] + a * (flat[i + 1] - flat[i])
    bot = flat[i + w] + a * (flat[i + w + 1] - flat[i + w])
    return top + b * (bot - top)


def _crossing(profile: np.ndarray, level: float) -> float | None:
    """Fractional index where a profile that starts above ``level`` first drops below it."""
    below = np.flatnonzero(profile < level)
    if len(below) == 0 or below[0] == 0:
        return None
    i = below[0]
    a, b = profile[i - 1], profile[i]
    return float(i - 1 + (a - level) / max(a - b, 1e-9))


def _runs(line: np.ndarray) -> np.ndarray:
    """(K, 2) inclusive [start, end] index runs of True in a 1D bool array."""
    d = np.diff(np.concatenate([[0], line.view(np.int8), [0]]))
    starts = np.flatnonzero(d == 1)
    ends = np.flatnonzero(d == -1) - 1
    return np.stack([starts, ends], axis=1)


def _refine_run(prof: np.ndarray, s: int, e: int, level: float) -> tuple[float, float]:
    """Sub-pixel ends of run [s, e] of ``prof > level`` (linear interpolation)."""
    lo, hi = float(s) - 0.5, float(e) + 0.5
    if s > 0:
        a, b = prof[s - 1], prof[s]
        lo = s - 1 + (level - a) / max(b - a, 1e-9)
    if e < len(prof) - 1:
        a, b = prof[e], prof[e + 1]
        hi = e + (a - level) / max(a - b, 1e-9)
    return lo, hi


def refine_tip(change: np.ndarray, origin: np.ndarray, tip: np.ndarray, level: float,
               *, reach_px: float = 4.0, step_px: float = 0.125,
               across_px: float = 2.0) -> np.ndarray:
    """Sub-pixel fingertip: the ``level`` crossing of ``change`` along origin -> tip.

    Parameters
    ----------
    change : (H, W) float32
        Normalised change image.
    origin, tip : (2,) float
        Origin and the pixel-level tip ``(u, v)``.
    level : float
        Edge level of ``change`` (0.5 for a hard edge: half the pixel is covered).

    Returns
    -------
    tip_img : (2,) float64
        The refined tip; the pixel tip itself when the profile does not cross ``level``.
    """
    d = tip - origin
    n = np.linalg.norm(d)
    if n < 1e-6:
        return tip.astype(np.float64)
    d = d / n
    perp = np.array([-d[1], d[0]])
    # lateral: change-weighted centre of a profile across the axis, one pixel behind the tip
    offs = np.arange(-across_px - 1.0, across_px + 1.0 + 1e-9, 0.5)
    back = tip - d * 1.0
    w = np.clip(bilinear(change, back + offs[:, None] * perp) - 0.05, 0, None)
    lat = float(offs @ w / w.sum()) if w.sum() > 1e-6 else 0.0
    lat = float(np.clip(lat, -across_px, across_px))
    base = tip + lat * perp
    ts = np.arange(-reach_px, reach_px + 1e-9, step_px)
    prof = bilinear(change, base + ts[:, None] * d)
    inside = np.flatnonzero(prof >= level)
    if len(inside) == 0:
        return tip.astype(np.float64)
    k = inside[0]
    c = _crossing(prof[k:], level)
    if c is None:
        return base.astype(np.float64)
    return (base + (ts[0] + (k + c) * step_px) * d).astype(np.float64)


def analyze_border(change: np.ndarray, mask: np.ndarray, border: str, *, level: float,
                   min_area_px: int, min_segment_px: float, bridge_px: int = 0,
                   join_segments: bool = False) -> BorderAnalysis:
    """Find the arms entering an image through ``border``.

    Parameters
    ----------
    change : (H, W) float32
        Normalised change image (0 unchanged, 1 fully changed).
    mask : (H, W) uint8
        ``change > level`` as 0/255 (the caller may clean it).
    border : {"top", "left"}
        The image border on the user's side.
    level : float
        Edge level of ``change``.
    min_area_px : int
        Smaller regions are noise.
    min_segment_px : float
        Shorter touching segments are noise along the border.
    bridge_px : int
        Pieces of change closer than ``2 * bridge_px`` belong to one region (a finger
        parted from the hand by a dark, unlit facet in the side view); 0 for none.
    join_segments : bool
        One region touching the border in several segments is one arm whose segment spans
        them all (the side view: body and upper arm may both touch it); otherwise it is
        counted in ``merged`` (two arms merged into one region).

    Returns
    -------
    BorderAnalysis
    """
    if border not in BORDERS:
        raise ValueError(f"border must be one of {BORDERS}, got {border!r}")
    grouped = mask
    if bridge_px > 0:
        k = 2 * bridge_px + 1
        grouped = cv2.dilate(mask, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (k, k)))
    contours, _ = cv2.findContours(grouped, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    axis = 1 if border == "top" else 0  # contour coordinate that is 0 on the border
    if border == "top":
        line, prof = mask[0], change[0]
    else:
        line, prof = mask[:, 0], change[:, 0]
    runs = _runs(line.astype(bool))
    spans_all = [_refine_run(prof, s, e, level) for s, e in runs]
    arms: list[ArmObservation] = []
    merged = untouched = 0
    for c in contours:
        pts_i = c.reshape(-1, 2)
        # pixel count of a traced region: its polygon area plus half its boundary
        area = int(cv2.contourArea(c) + 0.5 * len(pts_i) + 1)
        if area < min_area_px:
            continue
        on_border = pts_i[pts_i[:, axis] == 0, 1 - axis]
        spans = []
        if len(on_border):
            lo_b, hi_b = on_border.min(), on_border.max()
            spans = [sp for (s_, e_), sp in zip(runs, spans_all, strict=True)
                     if s_ <= hi_b and e_ >= lo_b and sp[1] - sp[0] >= min_segment_px]
        if not spans:
            untouched += 1
            continue
        if len(spans) > 1 and not join_segments:
            merged += 1
            continue
        lo, hi = spans[0][0], spans[-1][1]
        mid = 0.5 * (lo + hi)
        if border == "top":
            origin = np.array([mid, 0.0])
            seg = np.array([[lo, 0.0], [hi, 0.0]])
        else:
            origin = np.array([0.0, mid])
            seg = np.array([[0.0, lo], [0.0, hi]])
        pts = pts_i.astype(np.float64)
        far = pts[np.argmax(np.sum((pts - origin) ** 2, axis=1))]
        tip = refine_tip(change, origin, far, level, reach_px=4.0 + bridge_px)
        arms.append(ArmObservation(origin, tip, seg, area))
    key = 0 if border == "top" else 1
    arms.sort(key=lambda a: a.origin_img[key])
    reason = ""
    if not arms:
        reason = "merged_arms" if merged else "not_at_border" if untouched else "no_arm"
    return BorderAnalysis(tuple(arms), merged, untouched, reason, change)
