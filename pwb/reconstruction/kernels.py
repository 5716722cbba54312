"""Compiled kernels of the shadow-polygon stage.

Stage: reconstruction, speed (issue 15). Each kernel is the compiled twin of a reference
computation kept beside it in numpy / shapely (the same results to float rounding, checked
by ``tests/pwb/reconstruction/test_recon_kernels.py``):

- :func:`any_point_farther` of the thin check's border distance
  (:func:`pwb.reconstruction.polygons._border_distance_exceeds`, reference
  :func:`pwb.reconstruction.polygons._border_distance_exceeds_ref`);
- :func:`normalise_into` of the lit-level division
  (:func:`pwb.reconstruction.shadow_ratio.normalise_shadow`: the fitted polynomial
  evaluated at every pixel, the division and the clip, and the shadow's box in the same
  pass).

Compiled by numba on first use and cached in ``__pycache__`` beside this module
(``cache=True``); ``scripts/setup.sh`` compiles them ahead (:mod:`pwb.reconstruction.jit`).
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, inline="always")
def _seg_dist2(px, py, ax, ay, bx, by):
    """Squared distance from point ``p`` to segment ``a b``."""
    dx, dy = bx - ax, by - ay
    wx, wy = px - ax, py - ay
    L = dx * dx + dy * dy
    t = 0.0
    if L > 0.0:
        t = (wx * dx + wy * dy) / L
        if t < 0.0:
            t = 0.0
        elif t > 1.0:
            t = 1.0
    ex, ey = wx - t * dx, wy - t * dy
    return ex * ex + ey * ey


@njit(cache=True)
def any_point_farther(p, q, q_next, dist):
    """Is some point of ``p`` farther than ``dist`` from every segment of ``q``?

    Parameters
    ----------
    p : (N, 2) float64
        Points (pixels).
    q : (M, 2) float64
        The other border's vertices, its rings one after the other.
    q_next : (M,) int64
        Index in ``q`` of each vertex's successor along its (closed) ring: segment ``i``
        runs from ``q[i]`` to ``q[q_next[i]]``.
    dist : float

    Returns
    -------
    bool
        The exact test (point to segment), early out per point: the search for a segment
        within ``dist`` starts at the previous point's and widens both ways along ``q``
        (consecutive points of a border lie near consecutive segments of the other), so a
        border near the other costs a few segments per point.
    """
    m = len(q)
    if m == 0:
        return len(p) > 0
    d2 = dist * dist
    hint = 0
    for j in range(len(p)):
        px, py = p[j, 0], p[j, 1]
        found = -1
        for k in range(m):
            # k = 0, 1, 2, ... -> offsets 0, +1, -1, +2, -2, ...
            off = (k + 1) // 2 if k % 2 else -(k // 2)
            i = (hint + off) % m
            n = q_next[i]
            if _seg_dist2(px, py, q[i, 0], q[i, 1], q[n, 0], q[n, 1]) <= d2:
                found = i
                break
        if found < 0:
            return True
        hint = found
    return False


@njit(cache=True)
def normalise_into(img, row_terms, Ut, min_lit, level, out):
    """``out = clip(img / max(lit, min_lit), 0, 1.5)``, ``lit[v, u] = row_terms[v] @ Ut[:, u]``
    (the lit-level polynomial, evaluated separably), and the box of ``out < level``.

    Parameters
    ----------
    img : (H, W) float32
    row_terms : (H, T) float32
        Per row, the polynomial's coefficients of the column powers (``V C``).
    Ut : (T, W) float32
        Column powers.
    min_lit : float
        Floor of the lit level (``max(cfg.min_lit_level, 1e-6)``).
    level : float
        The shadow level (compared in float64).
    out : (H, W) float32
        Written.

    Returns
    -------
    (r0, r1, c0, c1, top) : int
        Rows ``[r0, r1)`` and columns ``[c0, c1)`` holding every pixel below ``level``
        (``r1 = 0`` where none is), and the count of them in row 0.
    """
    H, W = img.shape
    T = Ut.shape[0]
    lo32 = np.float32(min_lit)
    hi32 = np.float32(1.5)
    zero = np.float32(0.0)
    r0, r1, c0, c1, top = H, 0, W, 0, 0
    for v in range(H):
        row_dark = False
        for u in range(W):
            lit = np.float32(0.0)
            for t in range(T):
                lit += row_terms[v, t] * Ut[t, u]
            if lit < lo32:
                lit = lo32
            x = img[v, u] / lit
            if x < zero:
                x = zero
            elif x > hi32:
                x = hi32
            out[v, u] = x
            if np.float64(x) < level:
                row_dark = True
                if u < c0:
                    c0 = u
                if u + 1 > c1:
                    c1 = u + 1
                if v == 0:
                    top += 1
        if row_dark:
            if v < r0:
                r0 = v
            r1 = v + 1
    if r1 == 0:
        r0 = 0
        c0 = 0
    return r0, r1, c0, c1, top
