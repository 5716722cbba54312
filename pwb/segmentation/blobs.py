"""Blobs of a normalised under-lit frame: one global threshold, then one threshold per blob.

Stage: segmentation. ``N > threshold`` (one global threshold, thanks to the white-image
normalisation) and ``cv2.connectedComponentsWithStats`` give candidate blobs. Each blob
then gets its own optimal (Otsu) threshold over its pixels: when the blob holds a dim
class well below its bright one (the blurred reflection of a hand or arm moving the
object), the dim class is dropped. The blob's outer border and holes are traced with
``cv2.findContours`` and refined to sub-pixel (:mod:`pwb.segmentation.contours`). Blobs
that touch the image border or leave the desk's active area are flagged ``cut``.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from pwb.config import OBJECTS
from pwb.segmentation.contours import refine_contour, refine_contours

_MARGIN = 3  # crop margin (px) around a blob's box: room for the sub-pixel search
_OTSU_BINS = 32
_CROSS = cv2.getStructuringElement(cv2.MORPH_CROSS, (3, 3))


@dataclass(frozen=True)
class Blob:
    """One bright region of an under-lit frame, in image coordinates.

    Attributes
    ----------
    outer_img : (N, 2) float64
        Sub-pixel outer contour ``(u, v)``.
    holes_img : tuple of (M, 2) float64
        Sub-pixel hole borders.
    area_px : int
        Pixels above the blob's threshold.
    mean_intensity : float
        Mean normalised intensity over those pixels.
    plateau : float
        The blob's bright level (90th percentile), whose half is the contour level.
    threshold : float
        The threshold used (global, or the blob's Otsu when a reflection was dropped).
    cut : bool
        Touches the image border or the edge of the desk's active area: incomplete.
    bbox : (x, y, w, h) int
    """

    outer_img: np.ndarray
    holes_img: tuple[np.ndarray, ...]
    area_px: int
    mean_intensity: float
    plateau: float
    threshold: float
    cut: bool
    bbox: tuple[int, int, int, int]


def otsu_split(values: np.ndarray, lo: float, hi: float,
               nbins: int = _OTSU_BINS) -> tuple[float, float, float, float]:
    """Otsu's threshold of ``values`` over ``[lo, hi]``.

    Returns
    -------
    t : float
        Threshold.
    dim_mean, bright_mean : float
        Class means.
    dim_fraction : float
        Fraction of values below ``t``.
    """
    if hi <= lo:
        return lo, lo, lo, 0.0
    idx = ((values - lo) * (nbins / (hi - lo))).astype(np.intp)
    hist = np.bincount(np.clip(idx, 0, nbins - 1), minlength=nbins).astype(np.float64)
    centres = lo + (np.arange(nbins) + 0.5) * (hi - lo) / nbins
    w0 = np.cumsum(hist)
    m0 = np.cumsum(hist * centres)
    total, mtot = w0[-1], m0[-1]
    w1 = total - w0
    with np.errstate(divide="ignore", invalid="ignore"):
        sb = (mtot * w0 - m0 * total) ** 2 / (w0 * w1)
    sb = np.nan_to_num(sb[:-1], nan=0.0, posinf=0.0)
    k = int(np.argmax(sb))
    t = lo + (k + 1) * (hi - lo) / nbins
    dim_mean = m0[k] / max(w0[k], 1.0)
    bright_mean = (mtot - m0[k]) / max(w1[k], 1.0)
    return t, float(dim_mean), float(bright_mean), float(w0[k] / total)


def _mean32(vals: np.ndarray) -> float:
    """``float(vals.mean())`` of a float32 array, bit for bit, without ``np.mean``'s Python
    layer (the float32 sum divided in float64 by the count, rounded back to float32)."""
    return float(np.float32(float(vals.sum()) / len(vals)))


def border_zone(active: np.ndarray) -> np.ndarray:
    """(H, W) bool: pixels on the image border or next to the edge of the active area."""
    zone = ~active
    zone = cv2.dilate(zone.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool)
    zone[0, :] = zone[-1, :] = zone[:, 0] = zone[:, -1] = True
    return zone


def find_blobs(norm: np.ndarray, *, min_area_px: int, zone: np.ndarray | None = None,
               threshold: float = OBJECTS.threshold, min_hole_px: float = 4.0,
               clock=None) -> list[Blob]:
    """Segment a normalised frame into blobs with sub-pixel contours.

    Parameters
    ----------
    norm : (H, W) float32
        Normalised frame (:class:`~pwb.segmentation.normalise.Normaliser`).
    min_area_px : int
        Smaller components are dropped.
    zone : (H, W) bool, optional
        :func:`border_zone` of the active area; default the image border.
    threshold : float
        Global threshold.
    min_hole_px : float
        Smaller holes are ignored (a gap between two feet, noise).
    clock : StageClock, optional
        Laps ``blobs`` (threshold, borders, per-blob Otsu) and ``contours`` (sub-pixel
        refinement) (:mod:`pwb.stageclock`).

    Returns
    -------
    blobs : list of Blob
    """
    if zone is None:
        zone = border_zone(np.ones(norm.shape, bool))
    mask = (norm > threshold).view(np.uint8)
    # findContours is ~25x faster than connectedComponentsWithStats here, and the
    # contours are needed anyway: each outer border is one blob, its children its holes
    contours, hier = cv2.findContours(mask, cv2.RETR_CCOMP, cv2.CHAIN_APPROX_NONE)
    if hier is None:
        if clock:
            clock.lap("blobs")
        return []
    hier = hier[0].tolist()  # Python ints: indexed per contour below
    h, w = norm.shape
    out: list = []  # Blob, or the fields of one whose borders are still to be refined
    todo: list[tuple[np.ndarray, float, bool]] = []  # (border pixels, level, is a hole)
    for ci, c in enumerate(contours):
        if hier[ci][3] != -1 or len(c) < 6:
            continue
        x, y, bw, bh = cv2.boundingRect(c)
        if bw * bh < min_area_px:
            continue
        x0, y0 = max(x - _MARGIN, 0), max(y - _MARGIN, 0)
        x1, y1 = min(x + bw + _MARGIN, w), min(y + bh + _MARGIN, h)
        crop = norm[y0:y1, x0:x1]
        lab = np.zeros(crop.shape, np.uint8)
        cv2.drawContours(lab, (c,), 0, 1, -1, offset=(-x0, -y0))  # not all: each is copied
        lab = np.bitwise_and(lab, mask[y0:y1, x0:x1], out=lab).view(bool)  # holes are 0
        vals = crop[lab]
        if len(vals) < min_area_px:
            continue
        t_blob = threshold
        # Otsu only where a dim class is more than the blob's own edge pixels (a sharp
        # object's edge pixels are dim too; a reflection halo is wider than one pixel)
        kq = int(0.9 * (len(vals) - 1))
        part = vals.copy()  # np.partition without its Python layer; vals keeps its order
        part.partition(kq)
        plateau = float(part[kq])
        dim_px = int(np.count_nonzero(vals < OBJECTS.otsu_dim_ratio * plateau))
        if dim_px >= OBJECTS.otsu_dim_fraction * len(vals):
            edge_px = len(vals) - int(cv2.erode(lab.view(np.uint8), _CROSS).sum())
            if dim_px > OBJECTS.otsu_edge_factor * edge_px:
                t, dim, bright, frac = otsu_split(vals, threshold, float(vals.max()))
                if frac >= OBJECTS.otsu_dim_fraction and dim < OBJECTS.otsu_dim_ratio * bright:
                    t_blob = t
                    lab = lab & (crop > t)
        if t_blob != threshold:
            out.extend(_trace(crop, lab, (x0, y0), t_blob, min_area_px, zone, min_hole_px))
            continue
        # the crop's margin keeps every profile sample inside it, so refining on the whole
        # frame reads the same pixels; all blobs' borders are refined together below
        level = OBJECTS.contour_level * plateau
        first = len(todo)
        todo.append((c.reshape(-1, 2), level, False))
        child = hier[ci][2]
        while child != -1:
            hc = contours[child]
            if len(hc) >= 6 and cv2.contourArea(hc) >= min_hole_px:
                todo.append((hc.reshape(-1, 2), level, True))
            child = hier[child][0]
        cut = bool((zone[y0:y1, x0:x1] & lab).any())
        out.append((first, len(todo), len(vals), _mean32(vals), plateau, t_blob, cut,
                    (x, y, bw, bh)))
    if clock:
        clock.lap("blobs")
    if todo:
        ref = refine_contours(norm, [t[0] for t in todo], [t[1] for t in todo],
                              [t[2] for t in todo])
        out = [b if isinstance(b, Blob) else
               Blob(ref[b[0]], tuple(ref[b[0] + 1:b[1]]), *b[2:]) for b in out]
    if clock:
        clock.lap("contours")
    return out


def _trace(crop: np.ndarray, lab: np.ndarray, offset: tuple[int, int], t_blob: float,
           min_area_px: int, zone: np.ndarray, min_hole_px: float) -> list[Blob]:
    """Contours of one thresholded blob crop (after an Otsu split it may fall apart)."""
    contours, hier = cv2.findContours(lab.view(np.uint8), cv2.RETR_CCOMP,
                                      cv2.CHAIN_APPROX_NONE)
    if hier is None:
        return []
    hier = hier[0]
    blobs = []
    ox, oy = offset
    for ci, c in enumerate(contours):
        if hier[ci][3] != -1 or len(c) < 6:
            continue
        x, y, bw, bh = cv2.boundingRect(c)
        sub = lab[y:y + bh, x:x + bw]
        if bw * bh < min_area_px:
            continue
        region = sub
        if len(contours) > 1:  # keep only the pixels of this outer contour
            m = np.zeros(lab.shape, np.uint8)
            cv2.drawContours(m, contours, ci, 1, -1, hierarchy=hier[None], maxLevel=1)
            region = m[y:y + bh, x:x + bw].astype(bool) & sub
        area = int(region.sum())
        if area < min_area_px:
            continue
        vals = crop[y:y + bh, x:x + bw][region]
        kq = int(0.9 * (len(vals) - 1))
        plateau = float(np.partition(vals, kq)[kq])
        level = OBJECTS.contour_level * plateau
        outer = refine_contour(crop, c.reshape(-1, 2), level) + (ox, oy)
        holes = []
        child = hier[ci][2]
        while child != -1:
            hc = contours[child]
            if len(hc) >= 6 and cv2.contourArea(hc) >= min_hole_px:
                holes.append(refine_contour(crop, hc.reshape(-1, 2), level, hole=True) + (ox, oy))
            child = hier[child][0]
        zz = zone[oy + y:oy + y + bh, ox + x:ox + x + bw]
        cut = bool((zz & region).any())
        blobs.append(Blob(outer, tuple(holes), area, _mean32(vals), plateau, t_blob, cut,
                          (ox + x, oy + y, bw, bh)))
    return blobs
