"""Compiled kernels of the shadow-polygon stage.

Stage: reconstruction, speed (issue 15). Each kernel is the compiled twin of a reference
computation kept beside it in numpy / shapely (the same results to float rounding, checked
by ``tests/pwb/reconstruction/test_recon_kernels.py``):

- :func:`any_point_farther` of the thin check's border distance
  (:func:`pwb.reconstruction.polygons._border_distance_exceeds`, reference
  :func:`pwb.reconstruction.polygons._border_distance_exceeds_ref`);
- :func:`normalise_into` of the lit-level division
  (:func:`pwb.reconstruction.shadow_ratio.normalise_boxed`: the fitted polynomial
  evaluated at every pixel, the division and the clip, and the shadow's box in the same
  pass; reference :func:`~pwb.reconstruction.shadow_ratio._normalise_boxed_ref`);
- :func:`outside_median` of the outside probe of a traced border
  (:func:`pwb.reconstruction.shadow_trace._outside_is_lit`, reference
  :func:`~pwb.reconstruction.trace_ref._outside_median_ref`);
- :func:`lit_fit` of the lit level's robust fit
  (:func:`pwb.reconstruction.shadow_ratio._lit_coef`, reference
  :func:`~pwb.reconstruction.shadow_ratio._lit_coef_ref`);
- :func:`upsample_cubic` of the fine trace's cubic upsampling
  (:func:`pwb.reconstruction.shadow_trace.upsample_cubic`, reference
  :func:`~pwb.reconstruction.trace_ref._upsample_cubic_ref`);
- :func:`desk_lookup` of the desk map's bilinear look-up
  (:func:`pwb.reconstruction.desk_map.pixels_to_desk`, reference
  :func:`~pwb.reconstruction.desk_map._pixels_to_desk_ref`);
- :func:`pwb.reconstruction.mass_kernels.refine_by_mass` of the partial-area border
  refinement, in its own module.

Compiled by numba on first use and cached in ``__pycache__`` beside this module
(``cache=True``); ``scripts/setup.sh`` compiles them ahead (:mod:`pwb.reconstruction.jit`).
"""

from __future__ import annotations

import math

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


@njit(cache=True, error_model="numpy")
def normalise_into(img, row_terms, Ut, min_lit, level, out):
    """``out = clip(img / max(lit, min_lit), 0, 1.5)`` with ``lit[v, u] = row_terms[v] @
    Ut[:, u]`` (the lit-level polynomial, evaluated separably, float32), and the extent of
    ``out < level``.

    Parameters
    ----------
    img : (H, W) float32
    row_terms : (H, T) float32
        Per row, the polynomial's coefficients of the column powers (``V C``).
    Ut : (T, W) float32
        Column powers.
    min_lit : float
        Floor of the lit level.
    level : float
        The shadow level (compared in float64).
    out : (H, W) float32
        Written.

    Returns
    -------
    (r0, r1, c0, c1, top) : int
        Rows ``[r0, r1)`` and columns ``[c0, c1)`` holding every pixel below ``level``
        (``r1 = r0 = 0`` where none is), and the count of them in row 0.

    Notes
    -----
    ``error_model="numpy"``: the division is IEEE (the floor keeps it finite), without
    Python's zero check, so that the row loops vectorise (~25 us at 320x240).
    """
    H, W = img.shape
    T = Ut.shape[0]
    lo = np.float32(min_lit)
    hi = np.float32(1.5)
    zero = np.float32(0.0)
    r0, r1, c0, c1, top = H, 0, W, 0, 0
    lit = np.empty(W, np.float32)
    for v in range(H):
        a = row_terms[v, 0]
        for u in range(W):
            lit[u] = a * Ut[0, u]
        for t in range(1, T):
            a = row_terms[v, t]
            for u in range(W):
                lit[u] += a * Ut[t, u]
        for u in range(W):
            den = lit[u] if lit[u] > lo else lo
            x = img[v, u] / den
            x = x if x > zero else zero
            x = x if x < hi else hi
            out[v, u] = x
        dark = 0
        for u in range(W):
            dark += np.float64(out[v, u]) < level
        if dark:
            if v == 0:
                top = dark
            if v < r0:
                r0 = v
            r1 = v + 1
            u = 0
            while not np.float64(out[v, u]) < level:
                u += 1
            c0 = min(c0, u)
            u = W - 1
            while not np.float64(out[v, u]) < level:
                u -= 1
            c1 = max(c1, u + 1)
    if r1 == 0:
        r0, c0, c1 = 0, 0, 0
    return r0, r1, c0, c1, top


@njit(cache=True)
def outside_median(img, ring, signed_probe_px, n_probes):
    """The median of ``img`` (bilinear, clamped) at up to ``n_probes`` points spread evenly
    along a closed ring, each moved ``signed_probe_px`` to the right of travel: the
    outside of a counter-clockwise ring for a positive distance
    (:func:`pwb.reconstruction.shadow_trace._outside_is_lit`, whose numpy steps it takes
    one for one: ``np.linspace``'s samples, the tangent between the neighbours,
    :func:`~pwb.reconstruction.trace_ref._bilinear`, ``np.median``).

    Parameters
    ----------
    img : (H, W) float64
    ring : (N, 2) float64
        ``(u, v)`` pixels of ``img``, unclosed.
    signed_probe_px : float
    n_probes : int

    Returns
    -------
    float
    """
    H, W = img.shape
    n = len(ring)
    m = n if n <= n_probes else n_probes
    vals = np.empty(m)
    step = (n - 1) / (n_probes - 1) if n > n_probes else 1.0
    for k in range(m):
        if n > n_probes:
            i = int(float(k) * step + 0.0) if k < m - 1 else n - 1
        else:
            i = k
        a = (i + 1) % n
        b = i - 1 if i > 0 else n - 1
        tu = ring[a, 0] - ring[b, 0]
        tv = ring[a, 1] - ring[b, 1]
        scale = signed_probe_px / max(math.hypot(tu, tv), 1e-12)
        u = ring[i, 0] + tv * scale
        v = ring[i, 1] + (-tu) * scale
        u = min(max(u, 0.0), W - 1.001)
        v = min(max(v, 0.0), H - 1.001)
        u0 = int(math.floor(u))
        v0 = int(math.floor(v))
        fu = u - u0
        fv = v - v0
        vals[k] = ((1 - fu) * (1 - fv) * img[v0, u0] + fu * (1 - fv) * img[v0, u0 + 1]
                   + (1 - fu) * fv * img[v0 + 1, u0] + fu * fv * img[v0 + 1, u0 + 1])
    vals.sort()
    h = m // 2
    if m % 2:
        return vals[h]
    return 0.5 * (vals[h - 1] + vals[h])


@njit(cache=True)
def desk_lookup(m, pts, pad, out):
    """Bilinear look-up of pixels in the desk map (the numpy steps of
    :func:`pwb.reconstruction.desk_map.pixels_to_desk`, one for one).

    Parameters
    ----------
    m : (Hm, Wm, 2) float64
        ``m[v + pad, u + pad]`` is the desk point of pixel ``(u, v)``.
    pts : (N, 2) float64
        ``(u, v)`` pixels.
    pad : int
    out : (N, 2) float64
        Written where every point lies on the map.

    Returns
    -------
    bool
        False (``out`` unfinished) where some point lies beyond the map.
    """
    Hm, Wm = m.shape[0], m.shape[1]
    for k in range(len(pts)):
        gu = pts[k, 0] + pad
        gv = pts[k, 1] + pad
        if not (gu >= 0 and gu <= Wm - 1 and gv >= 0 and gv <= Hm - 1):
            return False
        c0 = min(int(gu), Wm - 2)
        r0 = min(int(gv), Hm - 2)
        fu = gu - c0
        fv = gv - r0
        for j in range(2):
            top = m[r0, c0, j] + fu * (m[r0, c0 + 1, j] - m[r0, c0, j])
            bot = m[r0 + 1, c0, j] + fu * (m[r0 + 1, c0 + 1, j] - m[r0 + 1, c0, j])
            out[k, j] = top + fv * (bot - top)
    return True


@njit(cache=True, fastmath={"reassoc", "contract"})
def lit_fit(flat, hb, wb, At, G_all, p90, reject, max_iter):
    """The robust lit-level fit of :func:`pwb.reconstruction.shadow_ratio._lit_coef` on its
    block means (the numpy steps one for one: the blocks above half the 90th percentile
    as the first guess, the normal equations from the full sums less the rejected
    blocks', or from the kept ones where fewer than half are kept, the rejection of
    blocks darker than ``reject`` times the fit and their 3 x 3 neighbours, until the kept
    set stops changing).

    Parameters
    ----------
    flat : (hb * wb,) float64
        Block means, row-major.
    hb, wb : int
        Block grid.
    At : (T, hb * wb) float64
        The design matrix at the block centres, transposed.
    G_all : (T, T) float64
        ``A^T A`` plus the fit's ridge.
    p90 : float
        The 90th percentile of ``flat`` (numpy's, linear).
    reject : float
    max_iter : int

    Returns
    -------
    coef : (T,) float64
    ok : bool
        False where too few blocks were kept for a fit (``coef`` then unset).

    Notes
    -----
    The sums may be reassociated (``fastmath`` reassoc, contract: vectorised dot
    products); the coefficients agree with numpy's to ~1e-12 relative.
    """
    T, n = At.shape
    rhs_all = np.zeros(T)
    for a in range(T):
        acc = 0.0
        for i in range(n):
            acc += At[a, i] * flat[i]
        rhs_all[a] = acc
    keep = np.empty(n, np.bool_)
    for i in range(n):
        keep[i] = flat[i] > 0.5 * p90
    coef = np.zeros(T)
    ok = False
    G = np.empty((T, T))
    rhs = np.empty(T)
    fit = np.empty(n)
    dark = np.zeros((hb + 2, wb + 2), np.uint8)  # padded: the dilation's border
    wide = np.zeros((hb + 2, wb), np.uint8)
    sel = np.empty(n, np.int64)
    for _ in range(max_iter):
        n_keep = 0
        for i in range(n):
            n_keep += keep[i]
        if n_keep < T * 2:
            break
        subtract = 2 * n_keep >= n  # sum the rejected blocks, else the kept ones
        m = 0
        for i in range(n):
            if keep[i] != subtract:
                sel[m] = i
                m += 1
        for a in range(T):
            acc = 0.0
            for k in range(m):
                acc += At[a, sel[k]] * flat[sel[k]]
            rhs[a] = acc
            for c in range(a, T):
                acc = 0.0
                for k in range(m):
                    acc += At[a, sel[k]] * At[c, sel[k]]
                G[a, c] = acc
        for a in range(T):
            for c in range(a, T):
                if subtract:
                    G[a, c] = G_all[a, c] - G[a, c]
                elif a == c:
                    G[a, c] += 1e-9
                G[c, a] = G[a, c]
            if subtract:
                rhs[a] = rhs_all[a] - rhs[a]
        coef = np.linalg.solve(G, rhs)
        ok = True
        fit[:] = 0.0
        for a in range(T):
            ca = coef[a]
            for i in range(n):
                fit[i] += At[a, i] * ca
        for r in range(hb):
            for c in range(wb):
                i = r * wb + c
                dark[r + 1, c + 1] = flat[i] <= reject * fit[i]
        # 3 x 3 dilation (cv2.dilate's: nothing beyond the border), rows then columns
        for r in range(hb):
            for c in range(wb):
                wide[r + 1, c] = dark[r + 1, c] | dark[r + 1, c + 1] | dark[r + 1, c + 2]
        same = True
        for r in range(hb):
            for c in range(wb):
                i = r * wb + c
                k = (wide[r, c] | wide[r + 1, c] | wide[r + 2, c]) == 0
                same = same and k == keep[i]
                keep[i] = k
        if same:
            break
    return coef, ok


@njit(cache=True)
def upsample_cubic(z, w):
    """Cubic (Catmull-Rom) interpolation of an image at steps of ``1 / s`` pixel along
    both axes (:func:`pwb.reconstruction.shadow_trace.upsample_cubic`: the same samples,
    edges held, and the same operations in the same order per sample: bit for bit its
    result; reference :func:`~pwb.reconstruction.trace_ref._upsample_cubic_ref`).

    Parameters
    ----------
    z : (n, k) float64
    w : (s, 4) float64
        The phases' weights (``_keys_weights``).

    Returns
    -------
    ((n - 1) s + 1, (k - 1) s + 1) float64
    """
    s = w.shape[0]
    n, k = z.shape
    out = np.empty(((n - 1) * s + 1, (k - 1) * s + 1))
    _upsample_into(z, w, out, 0)
    return out


@njit(cache=True)
def upsample_cubic_padded(z, w):
    """:func:`upsample_cubic` framed by one sample of 1.0 on every side (what
    :func:`pwb.reconstruction.shadow_trace.shadow_contours` traces): the same samples
    inside, written in place.

    Returns
    -------
    ((n - 1) s + 3, (k - 1) s + 3) float64
    """
    s = w.shape[0]
    n, k = z.shape
    out = np.ones(((n - 1) * s + 3, (k - 1) * s + 3))
    _upsample_into(z, w, out, 1)
    return out


@njit(cache=True)
def _upsample_into(z, w, out, off):
    """The samples of :func:`upsample_cubic` into ``out[off:, off:]``."""
    s = w.shape[0]
    n, k = z.shape
    rows = (n - 1) * s + 1
    mid = np.empty((rows, k))
    for ph in range(s):
        m = n if ph == 0 else n - 1
        w0, w1, w2, w3 = w[ph, 0], w[ph, 1], w[ph, 2], w[ph, 3]
        for q in range(m):
            a, b, c, d = (min(max(q - 1, 0), n - 1), min(q, n - 1),
                          min(q + 1, n - 1), min(q + 2, n - 1))
            r = ph + s * q
            for j in range(k):
                x = z[a, j] * w0
                x += w1 * z[b, j]
                x += w2 * z[c, j]
                x += w3 * z[d, j]
                mid[r, j] = x
    for r in range(rows):
        for ph in range(s):
            m = k if ph == 0 else k - 1
            w0, w1, w2, w3 = w[ph, 0], w[ph, 1], w[ph, 2], w[ph, 3]
            for q in range(m):
                a, b, c, d = (min(max(q - 1, 0), k - 1), min(q, k - 1),
                              min(q + 1, k - 1), min(q + 2, k - 1))
                x = mid[r, a] * w0
                x += w1 * mid[r, b]
                x += w2 * mid[r, c]
                x += w3 * mid[r, d]
                out[off + r, off + ph + s * q] = x
