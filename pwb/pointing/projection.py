"""Fast camera maths for the few points a frame needs: pixels <-> world rays and points.

Stage: pointing, camera geometry (no images). :meth:`pwb.types.CameraModel.rays` and
``project`` done by OpenCV with per-model constants kept for the model's life: the same
maths, many times faster for a handful of points. Used by both views (the shadow's points
on the glass, the side view's crossing point) and by :mod:`pwb.pointing.triangulation`;
it imports nothing else of :mod:`pwb.pointing` but its compiled twins
(:mod:`pwb.pointing.camera_kernels`), used for the pinhole model with up to five
distortion coefficients and no skew (OpenCV otherwise).
"""

from __future__ import annotations

import cv2
import numpy as np

from pwb.pointing.camera_kernels import desk_points as _desk_kernel
from pwb.pointing.camera_kernels import project as _project_kernel
from pwb.pointing.camera_kernels import rays as _rays_kernel
from pwb.types import CameraModel

_UNDISTORT_CRITERIA = (3, 20, 1e-12)  # cv2.TERM_CRITERIA_COUNT | EPS: as CameraModel.rays


def model_consts(model: CameraModel) -> tuple:
    """Per-model constants for OpenCV (kept per model: its arrays are fixed for its life).

    ``(model, rvec, tvec, K, dist, has_dist, R_world_cam^T, center_world, fast)``;
    ``fast`` is ``(fx, fy, cx, cy, k (5,), R_cam_world, t_cam_world)`` for
    :mod:`pwb.pointing.camera_kernels`, or None where they do not apply.
    """
    key = id(model)
    entry = _PROJ.get(key)
    if entry is None or entry[0] is not model:
        T = model.T_cam_world
        rvec, _ = cv2.Rodrigues(T[:3, :3])
        entry = _PROJ[key] = (model, rvec, T[:3, 3].copy(), np.asarray(model.K, np.float64),
                              np.asarray(model.dist, np.float64), bool(np.any(model.dist)),
                              np.ascontiguousarray(model.T_world_cam[:3, :3].T),
                              model.center_world, _fast_consts(model))
        if len(_PROJ) > 8:
            _PROJ.pop(next(iter(_PROJ)))
    return entry


def _fast_consts(model: CameraModel) -> tuple | None:
    K = np.asarray(model.K, np.float64)
    dist = np.asarray(model.dist, np.float64).ravel()
    if (K.shape != (3, 3) or K[0, 1] != 0 or K[1, 0] != 0 or tuple(K[2]) != (0, 0, 1)
            or len(dist) > 5 or not np.all(np.isfinite(K))):
        return None
    k = np.zeros(5)
    k[:len(dist)] = dist
    T = np.asarray(model.T_cam_world, np.float64)
    return (float(K[0, 0]), float(K[1, 1]), float(K[0, 2]), float(K[1, 2]), k,
            np.ascontiguousarray(T[:3, :3]), np.ascontiguousarray(T[:3, 3]))


def camera_center(model: CameraModel) -> np.ndarray:
    """(3,) the camera centre in world metres (kept per model)."""
    return model_consts(model)[7]


def camera_rays(model: CameraModel, pts_img: np.ndarray) -> np.ndarray:
    """(N, 3) unit world rays through pixels; :meth:`CameraModel.rays` done by OpenCV's
    maths (compiled: :mod:`pwb.pointing.camera_kernels`).

    The same maths (iterative undistortion, then ``R @ (x, y, 1)``), ~20x faster for the
    few points a frame needs.
    """
    _, _, _, K, dist, has_dist, Rt, _, fast = model_consts(model)
    if fast is not None:
        fx, fy, cx, cy, k = fast[:5]
        return _rays_kernel(np.ascontiguousarray(pts_img, np.float64).reshape(-1, 2),
                            fx, fy, cx, cy, k, Rt, _UNDISTORT_CRITERIA[1],
                            _UNDISTORT_CRITERIA[2])
    pts = np.asarray(pts_img, np.float64).reshape(-1, 1, 2)
    if has_dist:
        xy = cv2.undistortPoints(pts, K, dist, None, None, None,
                                 _UNDISTORT_CRITERIA).reshape(-1, 2)
    else:
        xy = cv2.undistortPoints(pts, K, None).reshape(-1, 2)
    d = xy @ Rt[:2] + Rt[2]
    return d / np.sqrt(np.einsum("ij,ij->i", d, d))[:, None]


def project_points(model: CameraModel, pts_world: np.ndarray) -> np.ndarray:
    """(N, 2) pixels of world points; :meth:`CameraModel.project` done by OpenCV's maths
    (compiled: :mod:`pwb.pointing.camera_kernels`).

    The same maths (``cv2.projectPoints`` with the model's K and distortion), several
    times faster for the line samples a frame projects. The model's ``rvec, tvec`` are
    kept per model (its ``T_world_cam`` is fixed for the model's life).
    """
    consts = model_consts(model)
    fast = consts[8]
    if fast is not None:
        fx, fy, cx, cy, k, R, t = fast
        return _project_kernel(np.ascontiguousarray(pts_world, np.float64).reshape(-1, 3),
                               R, t, fx, fy, cx, cy, k)
    _, rvec, tvec, K, dist = consts[:5]
    pts = np.asarray(pts_world, np.float64).reshape(-1, 1, 3)
    uv, _ = cv2.projectPoints(pts, rvec, tvec, K, dist)
    return uv.reshape(-1, 2)


_PROJ: dict = {}


def unproject_desk(model: CameraModel, pts_img: np.ndarray, desk_z: float = 0.0) -> np.ndarray:
    """(N, 3) pixels carried to the plane ``z = desk_z`` (as ``unproject_to_plane``;
    compiled with the rays where :func:`camera_rays` is)."""
    consts = model_consts(model)
    c, fast = consts[7], consts[8]
    if fast is not None:
        fx, fy, cx, cy, k = fast[:5]
        return _desk_kernel(np.ascontiguousarray(pts_img, np.float64).reshape(-1, 2),
                            fx, fy, cx, cy, k, consts[6], _UNDISTORT_CRITERIA[1],
                            _UNDISTORT_CRITERIA[2], c, float(desk_z))
    d = camera_rays(model, pts_img)
    return c + d * ((desk_z - c[2]) / d[:, 2])[:, None]
