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

import numpy as np

from pwb.pointing.border import bilinear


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
    d = np.asarray(dir_img, np.float64)
    n = np.linalg.norm(d)
    if n < 1e-9:
        return None
    d = d / n
    ts = np.arange(t_range[0], t_range[1] + 1e-9, step_px)
    ss = np.arange(-half_width_px, half_width_px + 1e-9, 0.5)
    mid = len(ss) // 2
    for _ in range(iterations):
        perp = np.array([-d[1], d[0]])
        base = p0 + ts[:, None] * d
        pts = base[:, None, :] + ss[None, :, None] * perp
        ok_rows = np.all((pts[..., 0] >= 0) & (pts[..., 0] <= w - 1)
                         & (pts[..., 1] >= 0) & (pts[..., 1] <= h - 1), axis=1)
        prof = bilinear(change, pts.reshape(-1, 2)).reshape(len(ts), len(ss))
        above = prof > level
        ok = ok_rows & above[:, mid]
        # first sample below level going out from the middle, each side
        left = np.argmax(~above[:, mid::-1], axis=1)  # steps from mid toward -s
        right = np.argmax(~above[:, mid:], axis=1)
        ok &= (left > 0) & (right > 0)
        if ok.sum() < 4:
            return None
        r = np.flatnonzero(ok)
        il, ir = mid - left[r], mid + right[r]  # first outside sample on each side
        a, b = prof[r, il], prof[r, il + 1]
        s_l = ss[il] + 0.5 * (level - a) / np.maximum(b - a, 1e-9)
        a, b = prof[r, ir - 1], prof[r, ir]
        s_r = ss[ir - 1] + 0.5 * (a - level) / np.maximum(a - b, 1e-9)
        el = base[r] + s_l[:, None] * perp
        er = base[r] + s_r[:, None] * perp
        # recentre on the midline: its fitted direction and offset
        m = 0.5 * (el + er)
        mc = m.mean(axis=0)
        q = m - mc
        sxx, syy, sxy = q[:, 0] @ q[:, 0], q[:, 1] @ q[:, 1], q[:, 0] @ q[:, 1]
        th = 0.5 * np.arctan2(2 * sxy, sxx - syy)  # principal direction of the midpoints
        d_new = np.array([np.cos(th), np.sin(th)])
        if d_new @ d < 0:
            d_new = -d_new
        p0 = mc + ((p0 - mc) @ d_new) * d_new
        d = d_new
    return el, er, d


def plane_through(center: np.ndarray, dirs: np.ndarray, *, robust: bool = True) -> np.ndarray:
    """(3,) unit normal of the plane through ``center`` that best holds the rays ``dirs``.

    Total least squares: the eigenvector of ``R^T R`` ((N, 3) unit rays ``R``) with the
    smallest eigenvalue; with ``robust`` two passes, the second without rays more than
    three median deviations off the first plane (a stray edge point).
    """
    r = np.asarray(dirs, np.float64)
    r = r / np.sqrt(np.einsum("ij,ij->i", r, r))[:, None]
    n = np.linalg.eigh(r.T @ r)[1][:, 0]  # smallest eigenvalue first
    if robust:
        res = np.abs(r @ n)
        keep = res <= 3.0 * np.median(res) + 1e-6
        if 3 <= keep.sum() < len(r):
            r = r[keep]
            n = np.linalg.eigh(r.T @ r)[1][:, 0]
    return n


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
