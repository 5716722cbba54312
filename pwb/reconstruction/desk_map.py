"""Pixels of the under-desk camera -> points on the desk plane, through a cached map.

Stage: reconstruction, between the traced borders (:mod:`pwb.reconstruction.shadow_trace`)
and the polygons on the desk. The exact unprojection (undistortion, ray, plane) of every
pixel of a camera model is computed once into a map; points are then looked up bilinearly
in it (:func:`pixels_to_desk`), which reproduces the exact path to well under a micrometre
on the desk for the reference lens.

Conventions (``pwb.types``): pixels ``(u, v)`` with pixel centres at integers; desk points
``(x, y)`` in world metres on the plane ``z = desk_z``.
"""

from __future__ import annotations

import numpy as np

from pwb.types import CameraModel, distort_normalized


def _undistort(xd: np.ndarray, yd: np.ndarray, dist: np.ndarray, *, iters: int = 20,
               tol: float = 1e-14) -> tuple[np.ndarray, np.ndarray]:
    """:func:`pwb.types.undistort_normalized`'s fixed-point iteration, stopped once converged.

    The step shrinks geometrically (by ~3 k1 r^2 per iteration, a few per cent for a real
    lens), so it stops after a handful of the 20 iterations with the same result to
    ``tol`` (normalised units: ~1e-12 px).
    """
    x, y = xd.copy(), yd.copy()
    for _ in range(iters):
        xx, yy = distort_normalized(x, y, dist)
        ex, ey = xx - xd, yy - yd
        x -= ex
        y -= ey
        if max(np.abs(ex).max(), np.abs(ey).max()) < tol:
            break
    return x, y


def _pixels_to_desk_exact(pts_img: np.ndarray, model: CameraModel, desk_z: float
                          ) -> np.ndarray:
    """(N, 2) pixels -> (N, 2) desk ``(x, y)``: :meth:`CameraModel.unproject_to_plane`,
    batched, with the early-stopping undistortion."""
    K = model.K
    y = (pts_img[:, 1] - K[1, 2]) / K[1, 1]
    x = (pts_img[:, 0] - K[0, 2] - K[0, 1] * y) / K[0, 0]
    if np.any(model.dist):
        x, y = _undistort(x, y, model.dist)
    R = model.T_world_cam[:3, :3]
    c = model.T_world_cam[:3, 3]
    d = np.outer(x, R[:, 0]) + np.outer(y, R[:, 1]) + R[:, 2]  # rays (unnormalised)
    s = (desk_z - c[2]) / d[:, 2]
    return c[:2] + d[:, :2] * s[:, None]


_DESK_MAP_PAD_PX = 2
_DESK_MAPS: dict = {}


def _desk_map(model: CameraModel, desk_z: float) -> np.ndarray:
    """The desk point of every pixel (and of a 2-pixel rim around the image), cached.

    Built on the first call for a camera model and plane (about 30 ms at 320x240: the
    exact unprojection of every pixel); later calls return it (8 are kept).

    Returns
    -------
    map_desk : (H + 4, W + 4, 2) float64
        ``map_desk[v + 2, u + 2]`` is the desk ``(x, y)`` (m) of pixel ``(u, v)``.

    The map is smooth (a homography bent by the lens's few per cent of distortion), so
    bilinear interpolation between pixel centres reproduces the exact unprojection to
    0.7 um on the desk for the reference lens (k1 = -0.05), 5 um for a strong one
    (k1 = -0.2): a thousandth of a pixel's footprint (~3 mm), far below the polygon
    simplification tolerance. The tests hold it to that.
    """
    key = (model.K.tobytes(), np.asarray(model.dist, float).tobytes(),
           model.T_world_cam.tobytes(), model.width, model.height, float(desk_z))
    m = _DESK_MAPS.get(key)
    if m is None:
        p = _DESK_MAP_PAD_PX
        vv, uu = np.mgrid[-p:model.height + p, -p:model.width + p].astype(np.float64)
        pts = np.stack([uu.ravel(), vv.ravel()], axis=1)
        m = _pixels_to_desk_exact(pts, model, desk_z).reshape(*uu.shape, 2)
        m.flags.writeable = False
        if len(_DESK_MAPS) >= 8:
            _DESK_MAPS.pop(next(iter(_DESK_MAPS)))
        _DESK_MAPS[key] = m
    return m


def pixels_to_desk(pts_img: np.ndarray, model: CameraModel, desk_z: float = 0.0
                   ) -> np.ndarray:
    """Pixels of the under-desk camera -> points on the desk plane ``z = desk_z``.

    Bilinear look-up in :func:`_desk_map` (built once per camera model and plane;
    compiled: :func:`pwb.reconstruction.kernels.desk_lookup`); points beyond the map's rim
    take the exact path.

    Parameters
    ----------
    pts_img : (N, 2) float
        ``(u, v)`` pixels.

    Returns
    -------
    pts_desk : (N, 2) float64
        World ``(x, y)`` in metres.
    """
    from pwb.reconstruction.kernels import desk_lookup

    pts = np.ascontiguousarray(pts_img, np.float64).reshape(-1, 2)
    m = _desk_map(model, desk_z)
    out = np.empty_like(pts)
    if desk_lookup(m, pts, _DESK_MAP_PAD_PX, out):
        return out
    return _pixels_to_desk_ref(pts, model, desk_z)


def _pixels_to_desk_ref(pts_img: np.ndarray, model: CameraModel, desk_z: float = 0.0
                        ) -> np.ndarray:
    """Reference of :func:`pixels_to_desk` (numpy), and its path where some point lies
    beyond the map."""
    pts = np.asarray(pts_img, np.float64).reshape(-1, 2)
    m = _desk_map(model, desk_z)
    p = _DESK_MAP_PAD_PX
    g = pts + p  # map indices (col, row)
    Hm, Wm = m.shape[:2]
    inside = ((g[:, 0] >= 0) & (g[:, 0] <= Wm - 1) & (g[:, 1] >= 0) & (g[:, 1] <= Hm - 1))
    if not inside.all():
        out = np.empty_like(pts)
        out[inside] = _pixels_to_desk_ref(pts[inside], model, desk_z)
        out[~inside] = _pixels_to_desk_exact(pts[~inside], model, desk_z)
        return out
    c0 = np.minimum(g[:, 0].astype(np.intp), Wm - 2)
    r0 = np.minimum(g[:, 1].astype(np.intp), Hm - 2)
    fu = (g[:, 0] - c0)[:, None]
    fv = (g[:, 1] - r0)[:, None]
    top = m[r0, c0] + fu * (m[r0, c0 + 1] - m[r0, c0])
    bot = m[r0 + 1, c0] + fu * (m[r0 + 1, c0 + 1] - m[r0 + 1, c0])
    return top + fv * (bot - top)


def _img_to_desk(rings_img: list[np.ndarray], model: CameraModel, desk_z: float
                 ) -> list[np.ndarray]:
    """Pixel rings -> desk rings ``(x, y)`` through :func:`pixels_to_desk`, in one batch."""
    if not rings_img:
        return []
    pts = np.concatenate([np.asarray(r, np.float64).reshape(-1, 2) for r in rings_img])
    desk = pixels_to_desk(pts, model, desk_z)
    return np.split(desk, np.cumsum([len(r) for r in rings_img])[:-1])
