"""A limb's two outline edges near the image border, on its straight stretch only.

Stage: pointing, 2D analysis for the upper arm's 3D axis (issue 16). Like
:func:`pwb.pointing.arm_axis.edge_points` (profiles across the limb, sub-pixel crossings
of ``level`` on both sides), with two differences that the shadow's upper arm needs:

- profiles are clipped to the image instead of dropped when one end leaves it: next to
  the border an oblique limb's profiles always leave it on one side, and a profile counts
  where both its edges lie inside;
- only the straight stretch from the start is kept: the midpoints are followed away from
  the border while they stay within ``straight_px`` of the line through the first ones,
  so that a bent arm's forearm (its shadow turns at the elbow) does not bend the fit.

The returned edges back-project, with :func:`pwb.pointing.arm_axis.axis_plane`, to the
plane through the camera (or the light that cast the shadow) and the limb's axis.
"""

from __future__ import annotations

import math

import cv2
import numpy as np


def limb_edges(change: np.ndarray, start_img: np.ndarray, dir_img: np.ndarray, level: float,
               *, t_range: tuple[float, float], step_px: float = 1.0,
               half_width_px: float = 20.0, straight_px: float = 1.0, min_profiles: int = 5
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """Edges on both sides of a limb's straight stretch along ``start + t dir``.

    Parameters
    ----------
    change : (H, W) float32
        Normalised change image (0 unchanged, 1 the limb).
    start_img, dir_img : (2,) float
        A point on the limb (its origin on the border) and its rough direction ``(u, v)``.
    level : float
        Edge level of ``change``.
    t_range : (2,) float
        Stretch along ``dir`` (px) to sample, from the start.
    straight_px : float
        A midpoint farther than this (px) from the line of the stretch so far ends it.
    min_profiles : int
        Fewer profiles with both edges: None.

    Returns
    -------
    (left_img, right_img, dir_img) : ((K, 2), (K, 2), (2,) float64) or None
        Edge points, paired by profile (left of ``dir`` first), and the stretch's unit
        direction.
    """
    h, w = change.shape
    p0 = np.asarray(start_img, np.float64)
    d = np.asarray(dir_img, np.float64)
    n = math.hypot(float(d[0]), float(d[1]))
    if n < 1e-9:
        return None
    d = d / n
    ts = np.arange(t_range[0], t_range[1] + 1e-9, step_px)
    ss = np.arange(-half_width_px, half_width_px + 1e-9, 0.5)
    mid = len(ss) // 2
    img = change if change.dtype == np.float32 else change.astype(np.float32)
    el = er = None
    for _ in range(2):
        perp = np.array([-d[1], d[0]])
        X = p0[0] + ts[:, None] * d[0] + ss[None] * perp[0]
        Y = p0[1] + ts[:, None] * d[1] + ss[None] * perp[1]
        inside = (X >= 0) & (X <= w - 1) & (Y >= 0) & (Y <= h - 1)
        prof = cv2.remap(img, X.astype(np.float32), Y.astype(np.float32), cv2.INTER_LINEAR,
                         borderMode=cv2.BORDER_REPLICATE).astype(np.float64)
        below = (prof <= level) | ~inside
        # each profile's run: the one holding the line, else the one nearest it (a start
        # on the outline, a first direction across the limb's bend)
        dist = np.where(below, np.inf, np.abs(np.arange(len(ss)) - mid)[None, :])
        jc = np.argmin(dist, axis=1)
        rows = np.arange(len(ts))
        found = np.isfinite(dist[rows, jc])
        jl = np.empty(len(ts), int)
        jr = np.empty(len(ts), int)
        for i in np.flatnonzero(found):
            b_row = below[i]
            lo = np.flatnonzero(b_row[:jc[i]])
            hi = np.flatnonzero(b_row[jc[i]:])
            jl[i] = lo[-1] if len(lo) else -1
            jr[i] = jc[i] + hi[0] if len(hi) else -1
        ok = found.copy()
        ok[found] &= (jl[found] >= 0) & (jr[found] >= 0)
        r = np.flatnonzero(ok)
        ok[r] &= inside[r, jl[r]] & inside[r, jr[r]]
        r = np.flatnonzero(ok)
        if len(r) < min_profiles:
            return None
        a, b = prof[r, jl[r]], prof[r, jl[r] + 1]
        sl = ss[jl[r]] + 0.5 * (level - a) / np.maximum(b - a, 1e-9)
        a, b = prof[r, jr[r] - 1], prof[r, jr[r]]
        sr = ss[jr[r] - 1] + 0.5 * (a - level) / np.maximum(a - b, 1e-9)
        base = p0 + ts[r, None] * d
        el, er = base + sl[:, None] * perp, base + sr[:, None] * perp
        m = 0.5 * (el + er)
        # keep the straight stretch: cut at the first midpoint off the line of those before
        k = len(m)
        for _ in range(2):
            c, u = _line(m[:max(min_profiles, k // 2)])
            q = m - c
            res = np.abs(q[:, 0] * u[1] - q[:, 1] * u[0])
            off = np.flatnonzero(res > straight_px)
            k = int(off[0]) if len(off) else len(m)
            if k < min_profiles:
                return None
        el, er, m = el[:k], er[:k], m[:k]
        c, u = _line(m)
        if u @ d < 0:
            u = -u
        p0 = c + ((p0 - c) @ u) * u
        d = u
    return el, er, d


def _line(pts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Centroid and unit direction of the total-least-squares line through (N, 2) points."""
    c = pts.mean(axis=0)
    q = pts - c
    sxx, syy, sxy = float(q[:, 0] @ q[:, 0]), float(q[:, 1] @ q[:, 1]), float(q[:, 0] @ q[:, 1])
    th = 0.5 * math.atan2(2 * sxy, sxx - syy)
    return c, np.array([math.cos(th), math.sin(th)])
