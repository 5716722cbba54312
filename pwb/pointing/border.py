"""Border-touching regions: the arm's origin and fingertip in one camera image.

Stage: pointing, the image primitives shared by the shadow view
(:mod:`pwb.pointing.shadow_view`) and the side view (:mod:`pwb.pointing.side_view`); it
imports nothing else of :mod:`pwb.pointing` but its compiled loops
(:mod:`pwb.pointing.line_kernels`, :mod:`pwb.pointing.region_kernels`),
:func:`pwb.pointing.frozen.fast_init` and the change images' boxes
(:mod:`pwb.pointing.change_buffer`). The caller turns
its frame into a *normalised change image* ``c`` (0 = unchanged, 1 = fully changed:
fully shadowed, or as bright as the arm) and a change mask; this module does what the
paper does with it:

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

import math
import re
from dataclasses import dataclass, field
from functools import lru_cache

import cv2
import numpy as np

from pwb.pointing.change_buffer import grown_box
from pwb.pointing.frozen import fast_init
from pwb.pointing.line_kernels import _arange
from pwb.pointing.line_kernels import refine_tip as _refine_tip
from pwb.pointing.region_kernels import ARM as _ARM
from pwb.pointing.region_kernels import MERGED as _MERGED
from pwb.pointing.region_kernels import SMALL as _SMALL
from pwb.pointing.region_kernels import UNTOUCHED as _UNTOUCHED
from pwb.pointing.region_kernels import contour_arm as _contour_arm
from pwb.pointing.region_kernels import contour_arm_tip as _contour_arm_tip

#: Borders of an image: the row or column the user's arm enters through.
BORDERS = ("top", "left")


@fast_init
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
        """Origin to fingertip (px): ``np.linalg.norm(tip_img - origin_img)``, as floats
        (its dot product of two coordinates is their products' plain sum)."""
        (tx, ty), (ox, oy) = self.tip_img.tolist(), self.origin_img.tolist()
        dx, dy = tx - ox, ty - oy
        return math.sqrt(dx * dx + dy * dy)


@fast_init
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
    #: (rows, cols) slices outside which ``change`` is 0, where known (else None).
    change_box: tuple[slice, slice] | None = field(default=None, repr=False, compare=False)


def bilinear(img: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """Sample ``img`` (H, W) at (N, 2) ``(u, v)`` points, clamped to the image.

    Bilinear interpolation by ``cv2.remap`` (float maps, replicated border): the same
    values as the textbook formula to float32 precision, several times faster.

    Returns
    -------
    values : (N,) float64
    """
    p = np.asarray(pts, np.float32).reshape(1, -1, 2)
    out = cv2.remap(np.asarray(img, np.float32), p, None, cv2.INTER_LINEAR,
                    borderMode=cv2.BORDER_REPLICATE)
    return out.ravel().astype(np.float64)


def _crossing(profile: np.ndarray, level: float) -> float | None:
    """Fractional index where a profile that starts above ``level`` first drops below it."""
    below = np.flatnonzero(profile < level)
    if len(below) == 0 or below[0] == 0:
        return None
    i = below[0]
    a, b = profile[i - 1], profile[i]
    return float(i - 1 + (a - level) / max(a - b, 1e-9))


def _runs(line: np.ndarray) -> list[tuple[int, int]]:
    """Inclusive ``(start, end)`` index runs of True (nonzero) in a 1D array, in order."""
    if line.dtype.itemsize == 1:  # a mask row: the runs of nonzero bytes, found in C
        return [(m.start(), m.end() - 1) for m in _NONZERO_RUN.finditer(line.tobytes())]
    runs: list[list[int]] = []
    for i in np.flatnonzero(line).tolist():
        if runs and i == runs[-1][1] + 1:
            runs[-1][1] = i
        else:
            runs.append([i, i])
    return [(a, b) for a, b in runs]


_NONZERO_RUN = re.compile(b"[^\\x00]+")


def _refine_run(prof: np.ndarray, s: int, e: int, level: float) -> tuple[float, float]:
    """Sub-pixel ends of run [s, e] of ``prof > level`` (linear interpolation)."""
    lo, hi = float(s) - 0.5, float(e) + 0.5
    if s > 0:
        a, b = prof[s - 1], prof[s]
        lo = (s - 1) + float((level - a) / max(b - a, 1e-9))  # fraction as the profile's type
    if e < len(prof) - 1:
        a, b = prof[e], prof[e + 1]
        hi = e + float((a - level) / max(a - b, 1e-9))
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
    tip = np.asarray(tip, np.float64)
    tx, ty = float(tip[0]), float(tip[1])
    dx, dy = tx - float(origin[0]), ty - float(origin[1])
    n = math.hypot(dx, dy)
    if n < 1e-6:
        return tip.copy()
    dx, dy = dx / n, dy / n
    px, py = -dy, dx  # across the axis
    img = np.asarray(change, np.float32)
    # lateral: change-weighted centre of a profile across the axis, one pixel behind the tip
    offs = _steps(-across_px - 1.0, across_px + 1.0, 0.5)
    w = _sample(img, (tx - dx) + offs * px, (ty - dy) + offs * py) - 0.05
    np.maximum(w, 0.0, out=w)
    ws = float(w.sum())
    lat = float(offs @ w) / ws if ws > 1e-6 else 0.0
    lat = min(max(lat, -across_px), across_px)
    bx, by = tx + lat * px, ty + lat * py
    ts = _steps(-reach_px, reach_px, step_px)
    prof = _sample(img, bx + ts * dx, by + ts * dy)
    inside = np.flatnonzero(prof >= level)
    if len(inside) == 0:
        return tip.copy()
    k = inside[0]
    c = _crossing(prof[k:], level)
    if c is None:
        return np.array([bx, by])
    t = ts[0] + (k + c) * step_px
    return np.array([bx + t * dx, by + t * dy])


def _sample(img: np.ndarray, u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """:func:`bilinear` of a float32 image at points given as their (N,) ``u`` and ``v``."""
    out = cv2.remap(img, u.astype(np.float32).reshape(1, -1), v.astype(np.float32).reshape(1, -1),
                    cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    return out.ravel().astype(np.float64)


@lru_cache(maxsize=16)
def _steps_cached(lo: float, hi: float, step: float) -> np.ndarray:
    a = np.arange(lo, hi + 1e-9, step)
    a.flags.writeable = False
    return a


def _steps(lo: float, hi: float, step: float) -> np.ndarray:
    """``np.arange(lo, hi + eps, step)``, made once per argument set (read-only)."""
    return _steps_cached(float(lo), float(hi), float(step))


@lru_cache(maxsize=8)
def _ellipse(k: int) -> np.ndarray:
    """The (k, k) elliptic structuring element (read-only)."""
    e = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (k, k))
    e.flags.writeable = False
    return e


def analyze_border(change: np.ndarray, mask: np.ndarray, border: str, *, level: float,
                   min_area_px: int, min_segment_px: float, bridge_px: int = 0,
                   join_segments: bool = False,
                   roi: tuple[slice, slice] | None = None,
                   refine_tips: bool = True,
                   mask_box: tuple[int, int, int, int] | None = None,
                   change_box: tuple[slice, slice] | None = None) -> BorderAnalysis:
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
    roi : (rows, cols) slices, optional
        A box holding every nonzero pixel of ``mask`` with at least ``bridge_px`` to
        spare where it does not reach the image's edge (as
        :func:`pwb.pointing.change_buffer.roi_of` gives): the regions are traced on it alone
        (the same contours, in image coordinates).
    refine_tips : bool
        False: each ``tip_img`` is the pixel-level tip (the contour point farthest from the
        origin), for a caller that refines it later only if it needs it
        (``refine_tip(change, origin_img, tip_img, level, reach_px=4.0 + bridge_px)``).
    mask_box : (x, y, w, h) int, optional
        With ``roi``: the mask's own bounding box (``cv2.boundingRect``); the regions are
        then traced on it grown by ``bridge_px + 1`` only (fewer pixels for the
        dilation and the tracing, the same contours).
    change_box : (rows, cols) slices, optional
        A box outside which ``change`` is 0, kept in the result (``change_box``) for the
        searches that sample it.

    Returns
    -------
    BorderAnalysis
    """
    if border not in BORDERS:
        raise ValueError(f"border must be one of {BORDERS}, got {border!r}")
    grouped, x0, y0 = mask, 0, 0
    if roi is not None:
        rows, cols = roi
        if mask_box is not None:
            # every mask pixel lies in mask_box: traced with a pixel to spare beyond the
            # dilation's reach (OpenCV's contours of a crop are the crop's offset)
            rows, cols = grown_box(mask_box, bridge_px + 1, mask.shape)
        grouped = mask[rows, cols]
        y0, x0 = rows.start or 0, cols.start or 0
    if grouped.size == 0:
        contours = ()
    else:
        if bridge_px > 0:
            grouped = cv2.dilate(grouped, _ellipse(2 * bridge_px + 1))
        contours, _ = cv2.findContours(grouped, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE,
                                       offset=(x0, y0))
    axis = 1 if border == "top" else 0  # contour coordinate that is 0 on the border
    if border == "top":
        line, prof = mask[0], change[0]
    else:
        line, prof = mask[:, 0], change[:, 0]
    # the stretch of the border the runs are looked for in (their sub-pixel ends read a
    # pixel beside each: _runs and _refine_run, compiled in contour_arm)
    n = len(line)
    lo_r, hi_r = 0, n
    if roi is not None:
        if ((roi[0] if border == "top" else roi[1]).start or 0) > 0:
            hi_r = 0  # no mask pixel on the border
        else:  # every mask pixel lies in roi; a column is a cache line a pixel
            along = roi[1] if border == "top" else roi[0]
            lo_r = max((along.start or 0) - 1, 0)
            hi_r = min(n if along.stop is None else along.stop + 1, n)
    # one compiled signature whatever number types the caller's parameters hold
    level_f, min_area, min_seg = float(level), int(min_area_px), float(min_segment_px)
    arms: list[ArmObservation] = []
    merged = untouched = 0
    fused = refine_tips and change.dtype == np.float32
    if fused:  # refine_tip's offsets and steps (reach_px 4 + bridge_px, step 0.125 px)
        steps = _TIP_STEPS.get(bridge_px)
        if steps is None:
            reach = 4.0 + bridge_px
            steps = _TIP_STEPS[bridge_px] = (_arange(-3.0, 3.0, 0.5),
                                             _arange(-reach, reach, 0.125))
        offs, ts = steps
    for c in contours:
        pts_i = c.reshape(-1, 2)
        # its pixel count, the border's runs it touches and its farthest point, in one
        # compiled call (contour_arm_reference: the same steps in Python); with
        # refine_tips the fingertip refined in that call too (refine_tip's steps)
        if fused:
            state, area, lo, hi, k, rx, ry = _contour_arm_tip(
                pts_i, axis, line, prof, level_f, lo_r, hi_r, min_area, min_seg,
                bool(join_segments), change, offs, ts, 0.125)
        else:
            state, area, lo, hi, k = _contour_arm(pts_i, axis, line, prof, level_f, lo_r,
                                                  hi_r, min_area, min_seg, bool(join_segments))
        if state == _SMALL:
            continue
        if state == _UNTOUCHED:
            untouched += 1
            continue
        if state == _MERGED:
            merged += 1
            continue
        mid = 0.5 * (lo + hi)
        if border == "top":
            ox, oy = mid, 0.0
            seg = np.array([lo, 0.0, hi, 0.0]).reshape(2, 2)  # (flat: a faster np.array)
        else:
            ox, oy = 0.0, mid
            seg = np.array([0.0, lo, 0.0, hi]).reshape(2, 2)
        origin = np.array([ox, oy])
        # the contour point farthest from the origin (squared distances, as floats)
        if fused:
            tip = np.array([rx, ry])
        else:
            far = pts_i[k].astype(np.float64)  # a new array
            tip = (_refine_tip(change, origin, far, level, reach_px=4.0 + bridge_px)
                   if refine_tips else far)
        arms.append(ArmObservation(origin, tip, seg, area))
    if len(arms) > 1:
        key = 0 if border == "top" else 1
        arms.sort(key=lambda a: a.origin_img[key])
    reason = ""
    if not arms:
        reason = "merged_arms" if merged else "not_at_border" if untouched else "no_arm"
    return BorderAnalysis(tuple(arms), merged, untouched, reason, change, change_box)


#: bridge_px: refine_tip's lateral offsets and steps along (read-only arrays), as
#: analyze_border passes them to the fused contour call
_TIP_STEPS: dict = {}


def contour_arm_reference(pts_i: np.ndarray, axis: int, runs, spans_all, min_area_px: int,
                          min_segment_px: float, join_segments: bool) -> tuple:
    """:func:`pwb.pointing.region_kernels.contour_arm` step by step: one contour's pixel
    count (its polygon area plus half its boundary), the border runs it touches and its
    point farthest from their middle. ``runs``, ``spans_all``: inclusive ``(start, end)``
    and sub-pixel ``(lo, hi)`` per run along the border (:func:`_runs`, :func:`_refine_run`).
    """
    area = int(abs(cv2.contourArea(pts_i.reshape(-1, 1, 2))) + 0.5 * len(pts_i) + 1)
    if area < min_area_px:
        return _SMALL, area, 0.0, 0.0, 0
    on = pts_i[pts_i[:, axis] == 0, 1 - axis]
    spans = []
    if len(on):
        lo_b, hi_b = int(on.min()), int(on.max())
        spans = [(float(sp[0]), float(sp[1])) for (s_, e_), sp in zip(runs, spans_all, strict=True)
                 if s_ <= hi_b and e_ >= lo_b and sp[1] - sp[0] >= min_segment_px]
    if not spans:
        return _UNTOUCHED, area, 0.0, 0.0, 0
    if len(spans) > 1 and not join_segments:
        return _MERGED, area, 0.0, 0.0, 0
    lo, hi = spans[0][0], spans[-1][1]
    mid = 0.5 * (lo + hi)
    o = np.array([mid, 0.0] if axis == 1 else [0.0, mid])
    d2 = ((pts_i - o) ** 2).sum(axis=1)
    return _ARM, area, lo, hi, int(np.argmax(d2))
