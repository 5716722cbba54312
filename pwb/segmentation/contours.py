"""Sub-pixel contours: boundary pixels moved to where the image crosses an intensity level.

Stage: segmentation, last step. ``cv2.findContours`` gives the boundary pixels of a binary
blob, quantised to the pixel grid (5 mm on the desk at 320x240). Each boundary pixel is
moved along the contour's normal to where the (bilinearly interpolated) normalised image
crosses ``level``, half-way up the edge: an object resting on the glass has a sharp edge
that pixel integration blurs symmetrically, so the half-level crossing is the edge itself.
Averaged over a contour this puts centroids to a few hundredths of a pixel.
"""

from __future__ import annotations

import numpy as np


def roll_rows(a: np.ndarray, shift: int) -> np.ndarray:
    """``np.roll(a, shift)`` without its overhead (on the per-frame path)."""
    k = -shift % len(a)
    return np.concatenate((a[k:], a[:k])) if k else a


#: Offsets along the normal sampled for the crossing (pixels, inward negative).
_STEPS = np.arange(-1.5, 1.51, 0.5)
_STEPS32 = _STEPS.astype(np.float32)
#: Half-width in contour points of the chord that gives the local tangent.
_TANGENT_SPAN = 2


def bilinear(image: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """Sample ``image`` at ``(..., 2)`` points ``(x, y)`` = (col, row), clamped at the border.

    Returns
    -------
    values : (...) float32
    """
    h, w = image.shape
    x = np.clip(pts[..., 0], 0.0, w - 1.001)
    y = np.clip(pts[..., 1], 0.0, h - 1.001)
    x0 = x.astype(np.intp)
    y0 = y.astype(np.intp)
    fx = (x - x0).astype(np.float32)
    fy = (y - y0).astype(np.float32)
    flat = image.ravel()
    i = y0 * w + x0
    a, b, c, d = flat[i], flat[i + 1], flat[i + w], flat[i + w + 1]
    top = a + (b - a) * fx
    return top + ((c + (d - c) * fx) - top) * fy


def refine_contour(image: np.ndarray, pts: np.ndarray, level: float, *,
                   hole: bool = False) -> np.ndarray:
    """Move boundary pixels to the sub-pixel crossing of ``level`` along the normal.

    Parameters
    ----------
    image : (H, W) float32
        Normalised image (or a crop of it; ``pts`` in the same coordinates).
    pts : (N, 2) int or float
        Closed contour ``(x, y)`` of boundary pixels, in order (``cv2.findContours`` with
        ``CHAIN_APPROX_NONE``), N >= 3.
    level : float
        Intensity of the edge (half the blob's plateau).
    hole : bool
        ``pts`` borders a hole (the dark side is inside it).

    Returns
    -------
    pts_sub : (N, 2) float64
        Sub-pixel contour, same order. Points whose profile never crosses ``level``
        (a touching neighbour, a saturated corner) stay half a pixel outside.
    """
    return refine_contours(image, [pts], [level], [hole])[0]


def refine_contours(image: np.ndarray, contours: list[np.ndarray], levels, holes
                    ) -> list[np.ndarray]:
    """:func:`refine_contour` of several contours of one image in one pass.

    Every contour's profiles are sampled by one ``cv2.remap`` call and crossed in one set
    of array operations (the per-call overhead, not the points, dominates a frame's few
    blobs); each contour gets the same result as on its own.

    Parameters
    ----------
    image : (H, W) float32
    contours : list of (N_i, 2) int or float
        Closed contours ``(x, y)``, N_i >= 3.
    levels : sequence of float
        Edge intensity per contour.
    holes : sequence of bool
        Whether each contour borders a hole.

    Returns
    -------
    pts_sub : list of (N_i, 2) float64
    """
    import cv2

    if not contours:
        return []
    parts = [np.asarray(c).reshape(-1, 2) for c in contours]
    lens = np.array([len(c) for c in parts], np.intp)
    p = (np.concatenate(parts) if len(parts) > 1 else parts[0]).astype(np.float32)
    n_all = len(p)
    starts = lens.cumsum() - lens
    k = _TANGENT_SPAN
    idx = np.arange(n_all)
    if lens.min() > k:
        # the points k ahead / behind and the next one, cyclic within each contour
        ends = starts + lens
        ahead, behind, nxt = idx + k, idx - k, idx + 1
        for d in range(1, k + 1):
            ahead[ends - d] -= lens
            behind[starts + d - 1] += lens
        nxt[ends - 1] = starts
    else:  # tiny contours: modular indices
        base = starts.repeat(lens)
        size = lens.repeat(lens)
        local = idx - base
        ahead, behind = base + (local + k) % size, base + (local - k) % size
        nxt = base + (local + 1) % size
    t = p.take(ahead, axis=0) - p.take(behind, axis=0)
    x, y = p[:, 0], p[:, 1]
    # shoelace sign per contour (float32 products summed as the single-contour code did)
    xn, yn = x.take(nxt), y.take(nxt)
    area2 = np.add.reduceat((x * yn - y * xn).astype(np.float64), starts) \
        if len(parts) > 1 else np.array([float(x @ yn - y @ xn)])
    # (t_y, -t_x) points out of a polygon of positive shoelace area; we want the dark side:
    # out of an outer border, into a hole (the caller says which)
    sign_c = np.where(area2 > 0, 1.0, -1.0) * np.where(np.asarray(holes, bool), -1.0, 1.0)
    sign = sign_c.astype(np.float32).repeat(lens)
    norm = np.hypot(t[:, 0], t[:, 1])
    np.maximum(norm, 1e-6, out=norm)
    nx = t[:, 1] * (sign / norm)
    ny = t[:, 0] * (-sign / norm)
    # one C call samples every profile (bilinear, 1/32 px weights: < 0.02 px here); the
    # profiles run down the columns of (steps, points) maps, each row one offset
    mx = x + _STEPS32[:, None] * nx
    my = y + _STEPS32[:, None] * ny
    v = cv2.remap(image, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    # float32 like the samples (a Python float level compares as float32 too)
    lev = np.asarray(levels, np.float32).repeat(lens)
    above = v >= lev
    cross = above[:-1] & ~above[1:]
    has = cross.any(axis=0)
    j = cross.argmax(axis=0)
    flat = j * n_all + idx
    vf = v.ravel()
    v0, v1 = vf.take(flat), vf.take(flat + n_all)
    dv = v0 - v1
    frac = np.minimum(np.maximum((v0 - lev) / np.where(dv != 0, dv, 1.0), 0.0), 1.0)
    step = _STEPS[1] - _STEPS[0]
    s = np.where(has, _STEPS.take(j) + frac * step, 0.5)
    out = np.empty((n_all, 2))
    out[:, 0] = x + s * nx
    out[:, 1] = y + s * ny
    return [out[s0:s0 + n] for s0, n in zip(starts.tolist(), lens.tolist(), strict=True)]


def polygon_area_centroid(pts: np.ndarray) -> tuple[float, np.ndarray]:
    """Signed area (counter-clockwise positive) and centroid of a closed polygon.

    Parameters
    ----------
    pts : (N, 2) float

    Returns
    -------
    area : float
    centroid : (2,) float64
    """
    x, y = pts[:, 0], pts[:, 1]
    xn, yn = roll_rows(x, -1), roll_rows(y, -1)
    c = x * yn - xn * y
    a = 0.5 * float(c.sum())
    if abs(a) < 1e-30:
        return 0.0, pts.mean(axis=0)
    cx = float(((x + xn) * c).sum()) / (6 * a)
    cy = float(((y + yn) * c).sum()) / (6 * a)
    return a, np.array([cx, cy])


# Dunavant's degree-4 rule on a triangle: 6 points (barycentric), weights sum to 1.
_A, _B = 0.445948490915965, 0.091576213509771
_BARY = np.array([[1 - 2 * _A, _A, _A], [_A, 1 - 2 * _A, _A], [_A, _A, 1 - 2 * _A],
                  [1 - 2 * _B, _B, _B], [_B, 1 - 2 * _B, _B], [_B, _B, 1 - 2 * _B]])
_W = np.array([0.223381589678011] * 3 + [0.109951743655322] * 3)


def complex_moments(rings: list[np.ndarray], centre: np.ndarray,
                    orders: tuple[tuple[int, int], ...]) -> np.ndarray:
    """Complex moments ``c_pq = integral of z^p conj(z)^q dA`` of a region about ``centre``.

    ``z = (x - cx) + i (y - cy)``. Exact for ``p + q <= 4`` (triangle fans from the centre,
    integrated with a degree-4 rule). Rotating the region by ``theta`` multiplies ``c_pq``
    by ``exp(i (p - q) theta)``: the phase gives the orientation modulo ``2 pi / (p - q)``.

    Parameters
    ----------
    rings : list of (N, 2) float
        The outer border first, then holes; any orientation (outer counted positive,
        holes negative).
    centre : (2,) float
    orders : tuple of (p, q)

    Returns
    -------
    c : (len(orders),) complex128
    """
    out = np.zeros(len(orders), np.complex128)
    cz = complex(centre[0], centre[1])
    for i, r in enumerate(rings):
        z = np.empty(len(r), np.complex128)
        z.real, z.imag = r[:, 0], r[:, 1]
        z -= cz
        zn = roll_rows(z, -1)
        area = 0.5 * (z.conj() * zn).imag  # signed triangle areas, fan from the centre
        if (area.sum() > 0) != (i == 0):
            area = -area
        q = z[:, None] * _BARY[:, 1] + zn[:, None] * _BARY[:, 2]
        qc = q.conj()
        for k, (pp, qq) in enumerate(orders):
            # sum over triangles of area * sum over the rule's points of w * q^p conj(q)^q
            out[k] += area @ (_cpow(q, pp) * _cpow(qc, qq) @ _W)
    return out


def _cpow(z: np.ndarray, n: int) -> np.ndarray | float:
    """``z ** n`` for a small integer ``n >= 0`` by multiplication."""
    if n == 0:
        return 1.0
    out = z
    for _ in range(n - 1):
        out = out * z
    return out
