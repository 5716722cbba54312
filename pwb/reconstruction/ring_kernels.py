"""Compiled kernel of the traced border's smoothing along its length.

Stage: reconstruction, inside the fine shadow trace (issue 15: a capture of a shadow with
many holes smooths tens of rings, and scipy's per-call cost dominated). :func:`smooth_ring`
is the compiled twin of :func:`pwb.reconstruction.trace_ref._smooth_ring_ref` (which
:func:`pwb.reconstruction.shadow_trace.smooth_ring` documents): the same resampling, the
same Gaussians as ``scipy.ndimage.gaussian_filter1d`` (truncated at 4 sigma, periodic) and
``maximum_filter1d`` (periodic), to float rounding; checked by
``tests/pwb/reconstruction/test_recon_kernels.py`` on rendered frames. Compiled by numba
on first use and cached in ``__pycache__``; ``scripts/setup.sh`` compiles it ahead
(:mod:`pwb.reconstruction.jit`).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True)
def _gauss_weights(sigma):
    """scipy.ndimage's ``_gaussian_kernel1d(sigma, 0, int(4 sigma + 0.5))``."""
    r = int(4.0 * sigma + 0.5)
    w = np.empty(2 * r + 1)
    s = 0.0
    for k in range(-r, r + 1):
        w[k + r] = math.exp(-0.5 / (sigma * sigma) * k * k)
        s += w[k + r]
    return w / s


@njit(cache=True)
def _gauss_wrap(x, sigma):
    """``gaussian_filter1d(x, sigma, axis=0, mode="wrap")`` of (n, c) samples."""
    w = _gauss_weights(sigma)
    r = (w.shape[0] - 1) // 2
    n, c = x.shape
    out = np.zeros((n, c))
    if r >= n:  # a kernel longer than the ring: indices wrap more than once
        for i in range(n):
            for k in range(-r, r + 1):
                j = (i + k) % n
                for q in range(c):
                    out[i, q] += w[k + r] * x[j, q]
        return out
    # the same sums in the same order (taps -r..r), over a wrapped copy of each column:
    # the loop over the samples is innermost and runs without a division or a branch
    xp = np.empty(n + 2 * r)
    acc = np.empty(n)
    for q in range(c):
        for i in range(n + 2 * r):
            j = i - r
            if j < 0:
                j += n
            elif j >= n:
                j -= n
            xp[i] = x[j, q]
        acc[:] = 0.0
        for k in range(2 * r + 1):
            wk = w[k]
            for i in range(n):
                acc[i] += wk * xp[i + k]
        for i in range(n):
            out[i, q] = acc[i]
    return out


@njit(cache=True)
def _sharp_turn_weight(g, keep_radius_px, sig):
    """Twin of :func:`pwb.reconstruction.trace_ref._sharp_turn_weight`."""
    n = g.shape[0]
    w = np.empty((n, 1))
    anyw = False
    for i in range(n):
        a, b = g[(i + 1) % n], g[(i - 1) % n]
        d1x, d1y = 0.5 * (a[0] - b[0]), 0.5 * (a[1] - b[1])
        d2x, d2y = a[0] - 2.0 * g[i, 0] + b[0], a[1] - 2.0 * g[i, 1] + b[1]
        speed = max(math.hypot(d1x, d1y), 1e-12)
        kappa = abs(d1x * d2y - d1y * d2x) / speed ** 3
        w[i, 0] = min(max(2.0 * kappa * keep_radius_px - 1.0, 0.0), 1.0)
        anyw = anyw or w[i, 0] > 0.0
    if not anyw:
        return w[:, 0].copy()
    half = max(int(round(2 * sig)), 1)
    m = np.empty((n, 1))
    for i in range(n):  # maximum_filter1d(w, 2 half + 1, mode="wrap")
        v = w[i, 0]
        for k in range(-half, half + 1):
            j = i + k
            if j < 0 or j >= n:
                j %= n
            v = max(v, w[j, 0])
        m[i, 0] = v
    out = _gauss_wrap(m, 0.5 * sig)[:, 0]
    for i in range(n):
        out[i] = min(max(out[i], 0.0), 1.0)
    return out


@njit(cache=True)
def smooth_ring(ring, sigma_px, step_px, keep_radius_px):
    """Twin of :func:`pwb.reconstruction.trace_ref._smooth_ring_ref` (same arguments:
    ``ring`` (N, 2) float64 pixels, closed without repeating its first point; returns the
    resampled, smoothed (M, 2) ring, or a copy of ``ring`` when too short)."""
    n0 = ring.shape[0]
    t = np.empty(n0 + 1)
    t[0] = 0.0
    for i in range(n0):
        j = (i + 1) % n0
        t[i + 1] = t[i] + math.hypot(ring[j, 0] - ring[i, 0], ring[j, 1] - ring[i, 1])
    length = t[n0]
    if sigma_px <= 0 or length < 8 * sigma_px:
        return ring.copy()
    n = max(int(math.ceil(length / step_px)), 8)
    closed = np.empty((n0 + 1, 2))
    closed[:n0] = ring
    closed[n0] = ring[0]
    ts = np.arange(n) * (length / n)
    pts = np.empty((n, 2))
    pts[:, 0] = np.interp(ts, t, closed[:, 0])
    pts[:, 1] = np.interp(ts, t, closed[:, 1])
    sig = sigma_px * n / length
    g = _gauss_wrap(pts, sig)
    gg = _gauss_wrap(g, sig)
    out = 2.0 * g - gg
    if keep_radius_px <= 0:
        return out
    w = _sharp_turn_weight(g, keep_radius_px, sig)
    for i in range(n):
        if w[i] != 0.0:
            out[i, 0] += w[i] * (pts[i, 0] - out[i, 0])
            out[i, 1] += w[i] * (pts[i, 1] - out[i, 1])
    return out
