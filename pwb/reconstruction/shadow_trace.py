"""Shadow borders: a normalised shadow frame -> closed sub-pixel rings in pixels.

Stage: reconstruction, after :mod:`pwb.reconstruction.shadow_ratio`. Borders are traced with
sub-pixel precision at ``cfg.shadow_level`` (marching squares, ``contourpy``) and told apart
into outer borders and hole borders by reading the pixels just outside them (as the paper
does: lit outside -> outer border of a shadow, dark outside -> border of a hole). The rings
then go onto the desk (:mod:`pwb.reconstruction.desk_map`).

Conventions (``pwb.types``): images ``[row, col]``, pixels ``(u, v)`` with pixel centres at
integers.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pwb.config import RECONSTRUCTION, Reconstruction


@dataclass(frozen=True)
class ShadowContours:
    """Closed sub-pixel borders of the shadow in one normalised frame.

    Attributes
    ----------
    outer_img : list of (N, 2) float64
        Outer borders in pixels ``(u, v)``, each closed (last point not repeated).
    holes_img : list of (N, 2) float64
        Hole borders in pixels.
    touches_border : bool
        Some shadow reaches the image border: cut by the desk's edge.
    top_row_px : int
        Pixels of the image's top row (the desk's front edge) in shadow.
    """

    outer_img: list[np.ndarray]
    holes_img: list[np.ndarray]
    touches_border: bool
    top_row_px: int


def _signed_area(ring: np.ndarray) -> float:
    # shoelace over consecutive vertices plus the closing edge (no np.roll copies)
    x, y = ring[:, 0], ring[:, 1]
    return 0.5 * float(np.dot(x[:-1], y[1:]) - np.dot(x[1:], y[:-1])
                       + x[-1] * y[0] - x[0] * y[-1])


def _bilinear(img: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """Sample ``img`` at ``(u, v)`` points (clamped to the image)."""
    H, W = img.shape
    u = np.clip(pts[:, 0], 0, W - 1.001)
    v = np.clip(pts[:, 1], 0, H - 1.001)
    u0, v0 = np.floor(u).astype(int), np.floor(v).astype(int)
    fu, fv = u - u0, v - v0
    return ((1 - fu) * (1 - fv) * img[v0, u0] + fu * (1 - fv) * img[v0, u0 + 1]
            + (1 - fu) * fv * img[v0 + 1, u0] + fu * fv * img[v0 + 1, u0 + 1])


def outside_is_lit(ratio: np.ndarray, ring_img: np.ndarray, *, level: float = 0.5,
                   probe_px: float = 1.5) -> bool:
    """Read the pixels just outside a closed border: True if they are lit (outer border).

    Parameters
    ----------
    ratio : (H, W) float
        Normalised shadow image.
    ring_img : (N, 2) float
        Closed border in pixels, either orientation.
    """
    ring = np.asarray(ring_img, float)
    return _outside_is_lit(ratio, ring, _signed_area(ring), level, probe_px)


def _outside_is_lit(ratio: np.ndarray, ring: np.ndarray, area: float, level: float,
                    probe_px: float) -> bool:
    """:func:`outside_is_lit` given the ring's signed area (computed once by the caller)."""
    # counter-clockwise in (u, v) maths orientation puts the exterior on the right; a
    # clockwise ring has it on the left, so flip the normal instead of the ring
    sign = 1.0 if area >= 0 else -1.0
    # the median of up to _PROBES points spread evenly along the ring decides (a long
    # border reads the same from a sample; its cost then stays flat)
    idx = np.unique(np.linspace(0, len(ring) - 1, min(len(ring), _PROBES)).astype(np.intp))
    tangent = ring[(idx + 1) % len(ring)] - ring[idx - 1]
    n = np.empty((len(idx), 2))
    n[:, 0], n[:, 1] = tangent[:, 1], -tangent[:, 0]  # right of travel = outside (CCW)
    n *= sign * probe_px / np.maximum(np.hypot(n[:, 0], n[:, 1]), 1e-12)[:, None]
    vals = _bilinear(ratio, ring[idx] + n)
    return bool(np.median(vals) > level)


_PROBES = 64


def _contour_lines(z: np.ndarray, level: float) -> list[np.ndarray]:
    """Marching-squares lines of ``z`` (float64) at ``level``, as ``(u, v)`` points.

    ``contourpy``'s serial generator, constructed directly: the same algorithm and options
    as ``contourpy.contour_generator(z=z, line_type=LineType.Separate)`` (corner mask on,
    linear interpolation, one chunk), without its argument checking (~0.1 ms a call).
    """
    import contourpy
    from contourpy import _contourpy

    if not np.isfinite(z).all():  # NaNs are masked: leave that to the checked path
        gen = contourpy.contour_generator(z=z, line_type=contourpy.LineType.Separate)
        return gen.lines(level)
    ny, nx = z.shape
    x, y = np.meshgrid(np.arange(nx, dtype=np.float64), np.arange(ny, dtype=np.float64))
    gen = _contourpy.SerialContourGenerator(
        x, y, z, None, corner_mask=True, line_type=contourpy.LineType.Separate,
        fill_type=contourpy.FillType.OuterOffset, quad_as_tri=False,
        z_interp=contourpy.ZInterp.Linear, x_chunk_size=0, y_chunk_size=0)
    return gen.lines(level)


def shadow_contours(ratio: np.ndarray, *, cfg: Reconstruction = RECONSTRUCTION,
                    min_area_px: float = 2.0) -> ShadowContours:
    """Trace the shadow borders of a normalised frame at ``cfg.shadow_level``.

    The image is padded by one lit pixel so that a shadow reaching the border still gives
    a closed contour (and is flagged ``touches_border``).

    Parameters
    ----------
    ratio : (H, W) float
        :func:`normalise_shadow` output.
    min_area_px : float
        Rings enclosing less than this (pixels^2) are noise and dropped.
    """
    ratio = np.asarray(ratio)
    if ratio.dtype not in (np.float32, np.float64):
        ratio = ratio.astype(np.float64)
    H, W = ratio.shape
    level = np.float64(cfg.shadow_level)  # compared in float64, whatever the dtype
    dark = ratio < level
    rows = np.flatnonzero(dark.any(axis=1))
    cols = np.flatnonzero(dark.any(axis=0))
    outer, holes = [], []
    touches = False
    if len(rows) == 0:
        return ShadowContours(outer, holes, False, 0)
    # trace only the box around the shadow (2 px margin), padded with lit pixels so that a
    # shadow reaching the image border still closes (and is flagged)
    r0, r1 = max(rows[0] - 2, 0), min(rows[-1] + 3, H)
    c0, c1 = max(cols[0] - 2, 0), min(cols[-1] + 3, W)
    crop = ratio[r0:r1, c0:c1].astype(np.float64)  # only the crop is traced
    if cfg.contour_smooth_px > 0:
        import cv2

        crop = cv2.GaussianBlur(crop, (0, 0), cfg.contour_smooth_px,
                                borderType=cv2.BORDER_REPLICATE)
    padded = np.ones((crop.shape[0] + 2, crop.shape[1] + 2))
    padded[1:-1, 1:-1] = crop
    lines = _contour_lines(padded, cfg.shadow_level)
    m = cfg.border_margin_px
    shift = np.array([c0 - 1.0, r0 - 1.0])
    for line in lines:
        ring_pad = np.asarray(line, float)
        if len(ring_pad) > 1 and abs(ring_pad[0] - ring_pad[-1]).max() < 1e-9:
            ring_pad = ring_pad[:-1]
        if len(ring_pad) < 3:
            continue
        area = _signed_area(ring_pad)
        if abs(area) < min_area_px:
            continue
        ring = ring_pad + shift  # (u, v) of the frame
        is_outer = _outside_is_lit(padded, ring_pad, area, cfg.shadow_level,
                                   cfg.outside_probe_px)
        if is_outer:
            outer.append(ring)
            if (ring[:, 0].min() < m or ring[:, 1].min() < m or ring[:, 0].max() > W - 1 - m
                    or ring[:, 1].max() > H - 1 - m):
                touches = True
        else:
            holes.append(ring)
    top = int(np.count_nonzero(ratio[0] < level))
    return ShadowContours(outer, holes, touches, top)
