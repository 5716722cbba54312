"""The arm's axis from its two silhouette edges: a line fit along the arm.

Stage: pointing, 2D -> 3D refinement of the upper-arm point. A limb is close to a
cylinder; seen from a centre ``C`` (a camera, or the light that casts its shadow) its
two outline edges back-project to the two planes through ``C`` tangent to it, and the
plane through ``C`` and the limb's axis bisects them. So many edge points on both sides
of the limb, sampled across it along a stretch of its image, give one plane that holds
the 3D axis: far better conditioned than the middle of one crossing.

:func:`edge_points` samples the edges (sub-pixel ``level`` crossings of a change image on
profiles across the limb), :func:`plane_through` fits a plane through a centre to rays
(the outline's back-projection, lens distortion included), :func:`axis_plane` bisects the
two tangent planes. :mod:`pwb.pointing.triangulation` intersects the side camera's axis
plane with the light's ray through the shadow's origin: the upper-arm point on the axis.
"""

from __future__ import annotations

import math
from functools import lru_cache

import cv2
import numpy as np


def edge_points(change: np.ndarray, start_img: np.ndarray, dir_img: np.ndarray, level: float,
                *, t_range: tuple[float, float], step_px: float = 1.5,
                half_width_px: float = 24.0, iterations: int = 2
                ) -> tuple[np.ndarray, np.ndarray] | None:
    """Sub-pixel edges on both sides of a limb near a line ``start + t dir``.

    Profiles across the line at ``t`` in ``t_range`` (``step_px`` apart) find the run of
    ``change > level`` holding the line; its two ends are the edges. The line is then
    moved onto the fitted midline and the edges sampled again (``iterations`` passes).

    Parameters
    ----------
    change : (H, W) float32
        Normalised change image (0 unchanged, 1 the limb).
    start_img, dir_img : (2,) float
        A point on the limb and the limb's rough direction in the image ``(u, v)``.
    level : float
        Edge level of ``change``.
    t_range : (2,) float
        Stretch along ``dir`` (px) to sample.

    Returns
    -------
    (left_img, right_img, dir_img) : ((N, 2), (N, 2), (2,) float64) or None
        Edge points on the two sides (left of ``dir`` first), paired by profile, and the
        fitted midline's unit direction; None when fewer than 4 profiles found both edges.
    """
    h, w = change.shape
    p0 = np.asarray(start_img, np.float64)
    dx, dy = float(dir_img[0]), float(dir_img[1])
    n = math.sqrt(dx * dx + dy * dy)
    if n < 1e-9:
        return None
    d = np.array([dx / n, dy / n])
    ts, ss = _grid(float(t_range[0]), float(t_range[1]), float(step_px), float(half_width_px))
    nt, ns = len(ts), len(ss)
    mid = ns // 2
    img = change if change.dtype == np.float32 else change.astype(np.float32)
    for _ in range(iterations):
        perp = np.array([-d[1], d[0]])
        base = p0 + ts[:, None] * d
        # the samples' u and v, (nt, ns) each; bilinear() as cv2.remap with two maps
        X = base[:, 0, None] + ss * perp[0]
        Y = base[:, 1, None] + ss * perp[1]
        # a profile is a straight segment, its coordinates monotonic in s: it lies in the
        # image when both its ends do
        # (and, monotonic in t as well, all of them do when the grid's four corners do)
        (x00, x01), (x10, x11) = X[::nt - 1, ::ns - 1].tolist()
        (y00, y01), (y10, y11) = Y[::nt - 1, ::ns - 1].tolist()
        if (min(x00, x01, x10, x11) >= 0 and max(x00, x01, x10, x11) <= w - 1
                and min(y00, y01, y10, y11) >= 0 and max(y00, y01, y10, y11) <= h - 1):
            ok = np.ones(nt, bool)
        else:
            Xe, Ye = X[:, ::ns - 1], Y[:, ::ns - 1]
            ok = ((Xe >= 0) & (Xe <= w - 1) & (Ye >= 0) & (Ye <= h - 1)).all(axis=1)
        prof = cv2.remap(img, X.astype(np.float32), Y.astype(np.float32), cv2.INTER_LINEAR,
                         borderMode=cv2.BORDER_REPLICATE).astype(np.float64)
        below = prof <= level
        ok &= ~below[:, mid]
        # first sample below level going out from the middle, each side
        left = np.argmax(below[:, mid::-1], axis=1)  # steps from mid toward -s
        right = np.argmax(below[:, mid:], axis=1)
        ok &= (left > 0) & (right > 0)
        r = np.flatnonzero(ok)
        if len(r) < 4:
            return None
        k = len(r)
        # both sides at once: the sample pair (j, j + 1) straddling each edge, j the first
        # outside sample on the left and the last inside one on the right
        # (il = mid - left, ir = mid + right: j = il, resp. ir - 1)
        j = np.concatenate((mid - left[r], mid + right[r] - 1))
        flat = np.concatenate((r, r)) * ns + j
        pf = prof.ravel()
        a, b = pf[flat], pf[flat + 1]
        sg = _signs(k)
        # left: (level - a) / max(b - a); right: (a - level) / max(a - b), the same
        # values (IEEE negation is exact)
        s_lr = ss[j] + 0.5 * ((level - a) * sg) / np.maximum((b - a) * sg, 1e-9)
        e = base[np.concatenate((r, r))] + s_lr[:, None] * perp
        el, er = e[:k], e[k:]
        # recentre on the midline: its fitted direction and offset
        m = 0.5 * (el + er)
        mc = m.sum(axis=0) / len(m)
        q = m - mc
        qx, qy = q[:, 0], q[:, 1]
        sxx, syy, sxy = float(qx @ qx), float(qy @ qy), float(qx @ qy)
        th = 0.5 * math.atan2(2 * sxy, sxx - syy)  # principal direction of the midpoints
        cx, cy = math.cos(th), math.sin(th)
        if cx * float(d[0]) + cy * float(d[1]) < 0:
            cx, cy = -cx, -cy
        mcx, mcy = float(mc[0]), float(mc[1])
        proj = (float(p0[0]) - mcx) * cx + (float(p0[1]) - mcy) * cy
        p0 = np.array([mcx + proj * cx, mcy + proj * cy])
        d = np.array([cx, cy])
    return el, er, d


@lru_cache(maxsize=64)
def _signs(k: int) -> np.ndarray:
    """(2k,) +1 then -1 (read-only)."""
    a = np.concatenate((np.ones(k), -np.ones(k)))
    a.flags.writeable = False
    return a


@lru_cache(maxsize=16)
def _grid(t0: float, t1: float, step: float, half_width: float) -> tuple[np.ndarray, np.ndarray]:
    """The profiles' positions along the line and the samples' across it (read-only)."""
    ts = np.arange(t0, t1 + 1e-9, step)
    ss = np.arange(-half_width, half_width + 1e-9, 0.5)
    ts.flags.writeable = False
    ss.flags.writeable = False
    return ts, ss


def plane_through(center: np.ndarray, dirs: np.ndarray, *, robust: bool = True) -> np.ndarray:
    """(3,) unit normal of the plane through ``center`` that best holds the rays ``dirs``.

    Total least squares: the eigenvector of ``R^T R`` ((N, 3) unit rays ``R``) with the
    smallest eigenvalue; with ``robust`` two passes, the second without rays more than
    three median deviations off the first plane (a stray edge point).
    """
    r = np.asarray(dirs, np.float64)
    r = r / np.sqrt(np.einsum("ij,ij->i", r, r))[:, None]
    n = _smallest_eigenvector(r.T @ r)
    if robust:
        res = np.abs(r @ n)
        srt = np.sort(res)
        k = len(srt)
        med = srt[k // 2] if k % 2 else 0.5 * (srt[k // 2 - 1] + srt[k // 2])  # np.median
        keep = res <= 3.0 * med + 1e-6
        if 3 <= np.count_nonzero(keep) < len(r):
            r = r[keep]
            n = _smallest_eigenvector(r.T @ r)
    return n


def _smallest_eigenvector(M: np.ndarray) -> np.ndarray:
    """(3,) unit eigenvector of a symmetric (3, 3) ``M`` with the smallest eigenvalue.

    Closed form (the trigonometric eigenvalues, then the largest cross product of two
    rows of ``M - lambda I``): what ``np.linalg.eigh(M)[1][:, 0]`` gives, up to sign and
    float noise, without LAPACK's overhead on a 3x3. Falls back to ``eigh`` when the
    smallest eigenvalue is (nearly) repeated.
    """
    (a, b, c), (_, d, e), (_, _, f) = M.tolist()
    q = (a + d + f) / 3.0
    p1 = b * b + c * c + e * e
    p2 = (a - q) ** 2 + (d - q) ** 2 + (f - q) ** 2 + 2.0 * p1
    p = math.sqrt(p2 / 6.0)
    if p > 0.0:
        b00, b11, b22, b01, b02, b12 = (a - q) / p, (d - q) / p, (f - q) / p, b / p, c / p, e / p
        det = (b00 * (b11 * b22 - b12 * b12) - b01 * (b01 * b22 - b12 * b02)
               + b02 * (b01 * b12 - b11 * b02))
        phi = math.acos(min(max(0.5 * det, -1.0), 1.0)) / 3.0
        lam = q + 2.0 * p * math.cos(phi + 2.0 * math.pi / 3.0)
        r0, r1, r2 = (a - lam, b, c), (b, d - lam, e), (c, e, f - lam)
        best, bn = None, 0.0
        for u, v in ((r0, r1), (r0, r2), (r1, r2)):
            x = (u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0])
            nx = x[0] * x[0] + x[1] * x[1] + x[2] * x[2]
            if nx > bn:
                best, bn = x, nx
        # the rows of M - lambda I span a plane when lambda is a simple eigenvalue
        if best is not None and bn > 1e-20 * (p2 * p2 + 1e-300):
            s = 1.0 / math.sqrt(bn)
            return np.array([best[0] * s, best[1] * s, best[2] * s])
    return np.linalg.eigh(M)[1][:, 0]


def axis_plane(center: np.ndarray, dirs_left: np.ndarray, dirs_right: np.ndarray,
               dir_inside: np.ndarray) -> np.ndarray:
    """(3,) unit normal of the plane through ``center`` and the limb's axis.

    Parameters
    ----------
    center : (3,) float
        The camera centre (or the light), world metres.
    dirs_left, dirs_right : (N, 3) float
        World rays through the two outline edges.
    dir_inside : (3,) float
        A ray through the limb (between the edges): orients the tangent planes.

    Returns
    -------
    normal : (3,) float64
        ``n . (x - center) = 0`` on the axis plane; it bisects the tangent planes.
    """
    n1 = plane_through(center, dirs_left, robust=True)
    n2 = plane_through(center, dirs_right, robust=True)
    if n1 @ dir_inside < 0:
        n1 = -n1
    if n2 @ dir_inside < 0:
        n2 = -n2
    n = n1 - n2
    return n / max(np.linalg.norm(n), 1e-12)
