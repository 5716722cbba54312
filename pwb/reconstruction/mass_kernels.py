"""Compiled kernels of the partial-area border refinement.

Stage: reconstruction, inside the fine shadow trace (issues 15 and 16). The compiled twins
of :func:`pwb.reconstruction.border_mass._refine_ring_by_mass_ref` (:func:`refine_by_mass`)
and :func:`~pwb.reconstruction.border_mass._pae_offsets_ref` (:func:`pae_offsets`): the same
results to float rounding, checked by ``tests/pwb/reconstruction/test_recon_kernels.py`` on
rendered frames. Compiled by numba on first use and cached in ``__pycache__``;
``scripts/setup.sh`` compiles them ahead (:mod:`pwb.reconstruction.jit`).
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def pae_offsets(img, cu, cv, xv, m, saturated):
    """Compiled twin of :func:`pwb.reconstruction.border_mass._pae_offsets_ref` (same
    arguments and results: the partial-area edge offsets of the border points ``(cu, cv)``
    in windows of up to ``(2 m + 1) x 3`` pixels, and which points have one)."""
    H, W = img.shape
    n = cu.shape[0]
    dark_lim = 0.3 * saturated
    lit_lim = 1.0 - 0.3 * saturated
    dsum, dn, lsum, ln = 0.0, 0, 0.0, 0
    for i in range(n):  # the levels of full shadow and light, over every window's pixels
        for r in range(-m, m + 1):
            rr = min(max(cv[i] + r, 0), H - 1)
            for c in range(-1, 2):
                w = float(img[rr, min(max(cu[i] + c, 0), W - 1)])
                if w < dark_lim:
                    dsum += w
                    dn += 1
                if w > lit_lim:
                    lsum += w
                    ln += 1
    dark = dsum / dn if dn else 0.0
    lit = lsum / ln if ln else 1.0
    y = np.zeros(n)
    ok = np.zeros(n, np.bool_)
    win = np.empty((2 * m + 1, 3))
    S = np.empty(3)
    for i in range(n):
        if cv[i] - m < 0 or cv[i] + m >= H or cu[i] - 1 < 0 or cu[i] + 1 >= W:
            continue
        for r in range(2 * m + 1):
            for c in range(3):
                win[r, c] = img[cv[i] - m + r, cu[i] - 1 + c]
        for j in range(m, 0, -1):  # the largest window that holds only this edge
            t = win[m - j, 0] + win[m - j, 1] + win[m - j, 2]
            i_lo = 1.0 if t > 1.5 else 0.0
            i_hi = 1.0 - i_lo
            good = True
            for c in range(3):
                if abs(win[m - j, c] - i_lo) >= saturated or \
                        abs(win[m + j, c] - i_hi) >= saturated:
                    good = False
            if not good:
                continue
            for c in range(3):
                acc = 0.0
                for r in range(m - j, m + j + 1):
                    acc += win[r, c]
                S[c] = acc
            lo = dark + (lit - dark) * i_lo
            hi = dark + (lit - dark) * i_hi
            f0 = (S[0] - (j + 0.5) * (lo + hi)) / (lo - hi)
            f1 = (S[1] - (j + 0.5) * (lo + hi)) / (lo - hi)
            f2 = (S[2] - (j + 0.5) * (lo + hi)) / (lo - hi)
            cc = 0.5 * (f2 + f0 - 2.0 * f1)
            b = 0.5 * (f2 - f0)
            a = f1 - cc / 12.0
            x = xv[i]
            y[i] = a + b * x + cc * x * x
            ok[i] = True
            break
    return y, ok


@njit(cache=True)
def refine_by_mass(img, ring, m, saturated, max_shift_px):
    """Compiled twin of :func:`pwb.reconstruction.border_mass._refine_ring_by_mass_ref`
    (one call a ring: the points split by their border's axis, each axis's offsets from
    :func:`pae_offsets` on the image or its transpose, moves over ``max_shift_px`` kept
    out). ``ring`` (N, 2) float64 pixels; returns the refined (N, 2) copy."""
    n = ring.shape[0]
    out = ring.copy()
    horiz = np.empty(n, np.bool_)
    for i in range(n):
        a, b = (i + 1) % n, (i - 1) % n
        horiz[i] = abs(ring[a, 0] - ring[b, 0]) >= abs(ring[a, 1] - ring[b, 1])
    for axis in range(2):
        iu, iv = (0, 1) if axis == 0 else (1, 0)
        im = img if axis == 0 else img.T
        k = 0
        for i in range(n):
            if horiz[i] == (axis == 0):
                k += 1
        if k == 0:
            continue
        idx = np.empty(k, np.int64)
        cu = np.empty(k, np.int64)
        cv = np.empty(k, np.int64)
        xv = np.empty(k)
        k = 0
        for i in range(n):
            if horiz[i] == (axis == 0):
                idx[k] = i
                cu[k] = np.int64(np.rint(ring[i, iu]))
                cv[k] = np.int64(np.rint(ring[i, iv]))
                xv[k] = ring[i, iu] - cu[k]
                k += 1
        y, ok = pae_offsets(im, cu, cv, xv, m, saturated)
        for q in range(idx.shape[0]):
            new = cv[q] + y[q]
            if ok[q] and abs(new - ring[idx[q], iv]) <= max_shift_px:
                out[idx[q], iv] = new
    return out
