"""Numpy references of the shadow trace's compiled steps (tests and reading).

Stage: reconstruction, speed (issue 15). :mod:`pwb.reconstruction.shadow_trace` runs these
steps compiled (:mod:`pwb.reconstruction.kernels`); here they are as numpy computes them,
the references that ``tests/pwb/reconstruction/test_recon_kernels.py`` holds the compiled
twins to:

- :func:`_outside_median_ref` (and :func:`_outside_is_lit_ref`): the probe just outside a
  traced border (:func:`pwb.reconstruction.kernels.outside_median`);
- :func:`_upsample_cubic_ref`: the cubic upsampling, one axis at a time
  (:func:`pwb.reconstruction.kernels.upsample_cubic`);
- :func:`_smooth_ring_ref` (and :func:`_sharp_turn_weight`): the border's smoothing along
  its length (:func:`pwb.reconstruction.ring_kernels.smooth_ring`).

Conventions (``pwb.types``): images ``[row, col]``, pixels ``(u, v)`` with pixel centres at
integers.
"""

from __future__ import annotations

import numpy as np

from pwb.reconstruction.shadow_trace import _PROBES, _keys_weights


def _bilinear(img: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """Sample ``img`` at ``(u, v)`` points (clamped to the image)."""
    H, W = img.shape
    u = np.clip(pts[:, 0], 0, W - 1.001)
    v = np.clip(pts[:, 1], 0, H - 1.001)
    u0, v0 = np.floor(u).astype(int), np.floor(v).astype(int)
    fu, fv = u - u0, v - v0
    return ((1 - fu) * (1 - fv) * img[v0, u0] + fu * (1 - fv) * img[v0, u0 + 1]
            + (1 - fu) * fv * img[v0 + 1, u0] + fu * fv * img[v0 + 1, u0 + 1])


def _outside_is_lit_ref(ratio: np.ndarray, ring: np.ndarray, area: float, level: float,
                        probe_px: float) -> bool:
    """Reference of :func:`pwb.reconstruction.shadow_trace._outside_is_lit` (numpy)."""
    return bool(_outside_median_ref(ratio, ring, area, probe_px) > level)


def _outside_median_ref(ratio: np.ndarray, ring: np.ndarray, area: float,
                        probe_px: float) -> float:
    """The median that :func:`_outside_is_lit_ref` compares with the level (numpy; the
    reference of :func:`pwb.reconstruction.kernels.outside_median`)."""
    # counter-clockwise in (u, v) maths orientation puts the exterior on the right; a
    # clockwise ring has it on the left, so flip the normal instead of the ring
    sign = 1.0 if area >= 0 else -1.0
    # the median of up to _PROBES points spread evenly along the ring decides (a long
    # border reads the same from a sample; its cost then stays flat). The samples are
    # distinct: a step of at least one where the ring is longer than _PROBES, every point
    # where it is not.
    n_ring = len(ring)
    idx = (np.linspace(0, n_ring - 1, _PROBES).astype(np.intp) if n_ring > _PROBES
           else np.arange(n_ring))
    nxt = idx + 1
    nxt[-1] %= n_ring
    tangent = ring[nxt] - ring[idx - 1]
    tu, tv = tangent[:, 0], tangent[:, 1]
    scale = (sign * probe_px) / np.maximum(np.hypot(tu, tv), 1e-12)
    # right of travel = outside (CCW): the normal (tv, -tu)
    vals = _bilinear(ratio, ring[idx] + np.column_stack([tv * scale, -tu * scale]))
    return _median(vals)


def _median(x: np.ndarray) -> float:
    """``np.median`` of a short 1-D array (its partial sort, without the reduction's
    overhead)."""
    n = len(x)
    k = n // 2
    if n % 2:
        return float(np.partition(x, k)[k])
    part = np.partition(x, [k - 1, k])
    return float(0.5 * (part[k - 1] + part[k]))


def _upsample_axis0(z: np.ndarray, s: int) -> np.ndarray:
    """Cubic interpolation of ``z`` along axis 0 at steps of 1/s: ((n - 1) s + 1, ...)."""
    n = z.shape[0]
    p = np.concatenate([z[:1], z, z[-1:], z[-1:]], axis=0)  # p[i + 1] = z[i], edges held
    w = _keys_weights(s)
    out = np.empty(((n - 1) * s + 1,) + z.shape[1:])
    for ph in range(s):
        m = n if ph == 0 else n - 1
        o = out[ph::s]
        np.multiply(p[0:m], w[ph, 0], out=o)
        for j in range(1, 4):
            o += w[ph, j] * p[j:j + m]
    return out


def _upsample_cubic_ref(z: np.ndarray, s: int) -> np.ndarray:
    """Reference of :func:`pwb.reconstruction.shadow_trace.upsample_cubic` (numpy, one axis
    at a time)."""
    z = np.asarray(z, np.float64)
    if s <= 1:
        return z
    return _upsample_axis0(_upsample_axis0(z, s).T, s).T


def _smooth_ring_ref(ring: np.ndarray, sigma_px: float, step_px: float = 0.25, *,
                     keep_radius_px: float = 0.0) -> np.ndarray:
    """The readable definition of :func:`pwb.reconstruction.shadow_trace.smooth_ring`
    (its docstring says what and why; the trace runs the compiled twin,
    :func:`pwb.reconstruction.ring_kernels.smooth_ring`)."""
    from scipy.ndimage import gaussian_filter1d

    ring = np.asarray(ring, np.float64)
    closed = np.vstack([ring, ring[:1]])
    seg = np.hypot(*np.diff(closed, axis=0).T)
    length = float(seg.sum())
    if sigma_px <= 0 or length < 8 * sigma_px:
        return ring
    t = np.concatenate([[0.0], np.cumsum(seg)])
    n = max(int(np.ceil(length / step_px)), 8)
    ts = np.arange(n) * (length / n)
    pts = np.stack([np.interp(ts, t, closed[:, 0]), np.interp(ts, t, closed[:, 1])], axis=1)
    sig = sigma_px * n / length
    g = gaussian_filter1d(pts, sig, axis=0, mode="wrap")
    gg = gaussian_filter1d(g, sig, axis=0, mode="wrap")
    out = 2.0 * g - gg
    if keep_radius_px <= 0:
        return out
    w = _sharp_turn_weight(g, keep_radius_px, sig)
    if not w.any():
        return out
    return out + w[:, None] * (pts - out)


def _sharp_turn_weight(g: np.ndarray, keep_radius_px: float, sig: float) -> np.ndarray:
    """Per point of a resampled ring, how much of the traced border
    :func:`smooth_ring` keeps (evenly spaced samples, ``sig``: the Gaussian's sigma in
    samples): 1 where the ``G``-smoothed ring ``g`` turns with a radius under
    ``keep_radius_px``, 0 beyond twice it, widened by ``2 sig`` samples along the ring."""
    from scipy.ndimage import gaussian_filter1d, maximum_filter1d

    d1 = 0.5 * (np.roll(g, -1, axis=0) - np.roll(g, 1, axis=0))
    d2 = np.roll(g, -1, axis=0) - 2.0 * g + np.roll(g, 1, axis=0)
    speed = np.maximum(np.hypot(d1[:, 0], d1[:, 1]), 1e-12)
    # samples are evenly spaced: |x' y'' - y' x''| / |x'|^3 is the curvature in 1/px
    kappa = np.abs(d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]) / speed ** 3
    w = np.clip(2.0 * kappa * keep_radius_px - 1.0, 0.0, 1.0)
    if not w.any():
        return w
    half = max(int(round(2 * sig)), 1)
    w = maximum_filter1d(w, 2 * half + 1, mode="wrap")
    return np.clip(gaussian_filter1d(w, 0.5 * sig, mode="wrap"), 0.0, 1.0)
