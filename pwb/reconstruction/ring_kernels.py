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


@njit(cache=True)
def ring_prep(line, s, sx, sy):
    """One marching-squares line of :func:`pwb.reconstruction.shadow_trace.shadow_contours`
    made ready: its closing point dropped (where the last point repeats the first within
    1e-9), its signed area (:func:`~pwb.reconstruction.shadow_trace._signed_area`'s
    shoelace, summed in order) and its points in the frame's pixels (``/ s + (sx, sy)``).

    Parameters
    ----------
    line : (N, 2) float64
        In the padded, upsampled trace's samples.
    s : int
        Samples per pixel.

    Returns
    -------
    ring_pad : (n, 2) float64
        The line without its closing point (``n < 3``: too short, the rest is unset).
    area : float
    ring : (n, 2) float64
    """
    n = line.shape[0]
    if n > 1 and max(abs(line[0, 0] - line[n - 1, 0]), abs(line[0, 1] - line[n - 1, 1])) < 1e-9:
        n -= 1
    ring_pad = line[:n].copy()
    ring = np.empty((n, 2))
    if n < 3:
        return ring_pad, 0.0, ring
    a = 0.0
    b = 0.0
    for i in range(n - 1):
        a += ring_pad[i, 0] * ring_pad[i + 1, 1]
        b += ring_pad[i + 1, 0] * ring_pad[i, 1]
    area = 0.5 * (a - b + ring_pad[n - 1, 0] * ring_pad[0, 1]
                  - ring_pad[0, 0] * ring_pad[n - 1, 1])
    for i in range(n):
        ring[i, 0] = ring_pad[i, 0] / s + sx
        ring[i, 1] = ring_pad[i, 1] / s + sy
    return ring_pad, area, ring
