"""Compiled kernel of the simplification's refit (:mod:`pwb.reconstruction.simplify`).

Stage: reconstruction, the last step of a shadow polygon (issue 15: a shadow with many
holes refits tens of rings a capture, and numpy's per-call cost dominated).
:func:`refit_rings` does, for every ring of a polygon in one call, what
:func:`pwb.reconstruction.simplify._kept_indices` and
:func:`pwb.reconstruction.simplify._fitted_rings` do (their reference): the same kept
vertices (each the first sample with its x, found by one pass over the ring instead of the
reference's sort of it), the same running sums in the same order, the same line fits and
corners, to float rounding; checked by
``tests/pwb/reconstruction/test_recon_kernels.py``. Compiled by numba on first use and
cached in ``__pycache__``; ``scripts/setup.sh`` compiles it ahead
(:mod:`pwb.reconstruction.jit`).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True)
def _kept(orig, simple, out):
    """Twin of :func:`pwb.reconstruction.simplify._kept_indices`: writes the sorted indices
    into ``out[:len(simple)]`` and returns True, or returns False where it gives None.

    The reference's stable sort of the ring's x finds, for each kept vertex, the first
    sample of the ring with its x; here one pass over the ring against the kept vertices'
    x (few: sorted, searched) finds the same sample without sorting the ring."""
    n, m = orig.shape[0], simple.shape[0]
    if m < 3:
        return False
    so = np.argsort(simple[:, 0], kind="mergesort")
    sx = np.empty(m)
    for r in range(m):
        sx[r] = simple[so[r], 0]
    first = np.full(m, -1, np.int64)  # per sorted kept vertex: the first sample with its x
    for k in range(n):
        x = orig[k, 0]
        if x < sx[0] or x > sx[m - 1]:
            continue
        p = np.searchsorted(sx, x)
        while p < m and sx[p] == x:
            if first[p] < 0:
                first[p] = k
            p += 1
    for r in range(m):
        k = first[r]
        q = so[r]
        if k < 0 or orig[k, 1] != simple[q, 1]:
            return False
        out[q] = k
    idx = np.sort(out[:m])
    for r in range(1, m):
        if idx[r] <= idx[r - 1]:
            return False
    out[:m] = idx
    return True


@njit(cache=True)
def refit_rings(orig, o_start, simple, s_start, tol_m):
    """The refit of every ring of one polygon.

    Parameters
    ----------
    orig : (N, 2) float64
        The unsimplified rings one after another (m, unclosed); ring ``r`` is
        ``orig[o_start[r]:o_start[r + 1]]``.
    simple : (M, 2) float64
        Their Douglas-Peucker rings (unclosed), ``simple[s_start[r]:s_start[r + 1]]``.
    tol_m : float

    Returns
    -------
    (M, 2) float64
        Each ring's refitted vertices (:func:`pwb.reconstruction.simplify._fitted_rings`),
        or its simplified ring as it was where its kept vertices are not found.
    """
    R = len(o_start) - 1
    out = simple.copy()
    idx = np.empty(simple.shape[0], np.int64)
    ok = np.zeros(R, np.bool_)
    for r in range(R):
        ok[r] = _kept(orig[o_start[r]:o_start[r + 1]], simple[s_start[r]:s_start[r + 1]],
                      idx[s_start[r]:])
    # running sums over the kept rings, each about its first sample and doubled (spans
    # wrap past the start), as _fitted_rings lays them out
    total = 0
    for r in range(R):
        if ok[r]:
            total += 2 * (o_start[r + 1] - o_start[r])
    cs = np.zeros((total + 1, 5))
    off = 0
    for r in range(R):
        if not ok[r]:
            continue
        o0, o1 = o_start[r], o_start[r + 1]
        for rep in range(2):
            for k in range(o0, o1):
                x = orig[k, 0] - orig[o0, 0]
                y = orig[k, 1] - orig[o0, 1]
                i = off + rep * (o1 - o0) + (k - o0) + 1
                cs[i, 0] = cs[i - 1, 0] + x
                cs[i, 1] = cs[i - 1, 1] + y
                cs[i, 2] = cs[i - 1, 2] + x * x
                cs[i, 3] = cs[i - 1, 3] + x * y
                cs[i, 4] = cs[i - 1, 4] + y * y
        off += 2 * (o1 - o0)
    off = 0
    for r in range(R):
        if not ok[r]:
            continue
        o0, o1 = o_start[r], o_start[r + 1]
        n = o1 - o0
        s0, s1 = s_start[r], s_start[r + 1]
        m = s1 - s0
        mx = np.empty(m)
        my = np.empty(m)
        dx = np.empty(m)
        dy = np.empty(m)
        for a in range(m):
            lo = off + idx[s0 + a]
            hi = off + (idx[s0 + a + 1] if a + 1 < m else idx[s0] + n)
            c = float(hi - lo + 1)
            s = np.empty(5)
            for q in range(5):
                s[q] = (cs[hi + 1, q] - cs[lo, q]) / c
            mx[a], my[a] = s[0], s[1]
            th = 0.5 * math.atan2(2 * (s[3] - s[0] * s[1]),
                                  (s[2] - s[0] * s[0]) - (s[4] - s[1] * s[1]))
            dx[a], dy[a] = math.cos(th), math.sin(th)
        for a in range(m):
            p = a - 1 if a > 0 else m - 1
            ox = orig[o0 + idx[s0 + a], 0] - orig[o0, 0]
            oy = orig[o0 + idx[s0 + a], 1] - orig[o0, 1]
            cross = dx[p] * dy[a] - dy[p] * dx[a]
            wx, wy = mx[a] - mx[p], my[a] - my[p]
            t = (wx * dy[a] - wy * dx[a]) / cross if cross != 0 else np.inf
            vx, vy = mx[p] + t * dx[p], my[p] + t * dy[p]
            if not (np.isfinite(vx) and np.isfinite(vy)) or math.hypot(vx - ox, vy - oy) > tol_m:
                vx, vy = ox, oy
            out[s0 + a, 0] = vx + orig[o0, 0]
            out[s0 + a, 1] = vy + orig[o0, 1]
        off += 2 * n
    return out
