"""Lens distortion and the desk plane from chessboards lying on the glass.

Stage: calibration (the ``under`` section; see :mod:`pwb.calibration.under` for what is
observable and how the desk frame is anchored). The one corner finder
(:mod:`pwb.calibration.corners`) finds the inner corners of each view; the nominal camera
model maps them roughly onto the desk, which only decides the corner order (a proper
rotation of the board's corner grid, never a mirror); one joint fit with the focal length
and principal point fixed solves ``k1, k2`` and every board's pose (with a calibrated lens,
``pwb calibrate-lens``, the whole lens is held and only the poses are fitted); the first
view's board (the calibration origin) sets the desk frame.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import cv2
import numpy as np

from pwb.types import CameraModel

log = logging.getLogger(__name__)

@dataclass(frozen=True)
class BoardFit:
    """Result of :func:`fit_desk_camera`.

    Attributes
    ----------
    ok : bool
    reason : str
        Why not ok ("" when ok).
    model : CameraModel or None
        Camera in the desk frame (z = 0 the glass).
    rms_px : float
        Reprojection rms over all views.
    views : int
        Boards found and used.
    """

    ok: bool
    reason: str = ""
    model: CameraModel | None = None
    rms_px: float = 0.0
    views: int = 0


def board_points(corners: tuple[int, int], square: float) -> np.ndarray:
    """(C*R, 2) inner corners in the board frame, row by row (x along the columns)."""
    cols, rows = corners
    i, j = np.meshgrid(np.arange(cols), np.arange(rows))
    return np.stack([(i.ravel() - (cols - 1) / 2) * square,
                     (j.ravel() - (rows - 1) / 2) * square], axis=1)


def find_corners(image: np.ndarray, corners: tuple[int, int], *,
                 fast: bool = False) -> np.ndarray | None:
    """(N, 2) sub-pixel inner corners of a chessboard in a frame, or None.

    The one finder of every calibration (:func:`pwb.calibration.corners.find_chessboard`);
    ``corners`` are inner corners as OpenCV counts them; ``fast`` rejects frames without a
    board quickly.
    """
    from pwb.calibration.corners import find_chessboard

    return find_chessboard(image, corners, fast=fast)


def _order_by_nominal(pts_img: np.ndarray, grid: np.ndarray, nominal: CameraModel,
                      z: float, *, anchor: bool) -> tuple[np.ndarray, float]:
    """Board points matching OpenCV's corner order, fitted with a proper rotation.

    The nominal model maps the corners roughly onto the desk; of the grid's four orderings
    (as found, reversed in x, in y, in both) the one a rotation (no mirror) fits best is
    kept. With ``anchor`` (the origin board, laid at yaw 0) the board frame must also be
    unrotated: of the two proper orderings left (180 degrees apart) the one with rotation
    near 0.

    Returns
    -------
    obj : (N, 2) board points in OpenCV's order
    residual : float
        rms of the rigid fit (m).
    pose : (3,) float
        ``(x, y, yaw)`` of the board on the desk by the nominal model (first guess).
    """
    desk = nominal.unproject_to_plane(pts_img, z)[:, :2]
    best = None
    for sx, sy in ((1, 1), (-1, 1), (1, -1), (-1, -1)):
        g = grid * np.array([sx, sy])
        gc, dc = g - g.mean(0), desk - desk.mean(0)
        U, _, Vt = np.linalg.svd(gc.T @ dc)
        R = (U @ Vt).T
        if np.linalg.det(R) < 0:
            continue
        res = float(np.sqrt(np.mean(np.sum((gc @ R.T - dc) ** 2, axis=1))))
        angle = abs(np.arctan2(R[1, 0], R[0, 0]))
        key = (angle if anchor else 0.0) + res
        if best is None or key < best[0]:
            t = desk.mean(0) - g.mean(0) @ R.T
            best = (key, g, res, np.array([t[0], t[1], np.arctan2(R[1, 0], R[0, 0])]))
    return best[1], best[2], best[3]


def fit_desk_camera(images: list[np.ndarray], nominal: CameraModel, *,
                    corners: tuple[int, int] = (8, 5), square: float = 0.05,
                    face_height: float = 1e-3, lens=None) -> BoardFit:
    """Distortion and desk pose from chessboards lying on the glass.

    Parameters
    ----------
    images : list of (H, W) float
        Frames each showing one board lying on the glass; ``images[0]`` shows the
        calibration origin (centred on the desk, columns along +x).
    nominal : CameraModel
        The rig's nominal model: fixed focal length and principal point, first guess.
    corners : (cols, rows)
        Inner corners of the board.
    square : float
        Square side (m).
    face_height : float
        Height of the printed face above the glass (m).
    lens : pwb.calibration.lens.LensCalibration, optional
        The camera's lens (``pwb calibrate-lens --camera under``, at the frames' size): its
        K and distortion are used and held; only the desk pose and the boards' poses are
        fitted (what boards lying on the glass constrain).

    Returns
    -------
    BoardFit
        Not ok (with the reason) when the origin board is not found or fewer than 3 boards
        are.
    """
    if lens is not None:
        nominal = CameraModel(lens.K.copy(), np.asarray(lens.dist, float).copy(),
                              nominal.T_world_cam, nominal.width, nominal.height, nominal.name)
    grid = board_points(corners, square)
    obj_pts, img_pts, poses = [], [], []
    for k, img in enumerate(images):
        c = find_corners(img, corners)
        if c is None:
            if k == 0:
                return BoardFit(False, "the calibration origin board (first view) was not "
                                "found: is it on the glass, under-desk lights on?")
            log.info("chessboard view %d: not found, skipped", k)
            continue
        g, res, pose = _order_by_nominal(c, grid, nominal, face_height, anchor=(k == 0))
        if res > 0.02:
            log.info("chessboard view %d: corners do not fit a board (%.1f mm), skipped", k,
                     res * 1e3)
            if k == 0:
                return BoardFit(False, "the origin board's corners do not fit a board")
            continue
        obj_pts.append(g)
        img_pts.append(c)
        poses.append(pose)
    if len(obj_pts) < 3:
        return BoardFit(False, f"only {len(obj_pts)} boards found; lay the board at 3 or "
                        "more positions across the image", views=len(obj_pts))
    model, rms = _fit_plane(obj_pts, img_pts, poses, nominal, face_height,
                            hold_lens=lens is not None)
    return BoardFit(True, "", model, float(rms), len(obj_pts))


def _fit_plane(obj_pts: list[np.ndarray], img_pts: list[np.ndarray], poses: list[np.ndarray],
               nominal: CameraModel, face_height: float, *,
               hold_lens: bool = False) -> tuple[CameraModel, float]:
    """Joint fit: ``k1, k2``, the desk's pose in the camera and every board's ``(x, y, yaw)``
    on it (the origin board fixed at 0), all boards in the one plane ``z = face_height``.

    Per-board 3D poses (``cv2.calibrateCamera``) would let each board's depth absorb the
    radial distortion at its place (a fronto-parallel view cannot tell them apart); one
    shared plane removes that freedom. Focal length and principal point stay nominal.
    With ``hold_lens`` the nominal's whole distortion (a calibrated lens) is held too and
    only the poses are fitted.
    """
    from scipy.optimize import least_squares

    from pwb.types import distort_normalized

    K = nominal.K
    T0 = nominal.T_cam_world
    rvec0, _ = cv2.Rodrigues(T0[:3, :3])
    n = len(obj_pts)
    x0 = np.concatenate([[0.0, 0.0], rvec0.ravel(), T0[:3, 3],
                         np.concatenate([p for p in poses[1:]]) if n > 1 else []])
    counts = [len(o) for o in obj_pts]
    board = np.repeat(np.arange(n), counts)
    obj = np.vstack(obj_pts)
    meas = np.vstack(img_pts)

    held = np.asarray(nominal.dist, float)

    def project(x):
        if hold_lens:
            x = np.concatenate([[0.0, 0.0], x])
        k1, k2 = x[0], x[1]
        R, _ = cv2.Rodrigues(x[2:5])
        t = x[5:8]
        bp = np.vstack([[0.0, 0.0, 0.0], x[8:].reshape(-1, 3)])[board]
        c, s_ = np.cos(bp[:, 2]), np.sin(bp[:, 2])
        px = obj[:, 0] * c - obj[:, 1] * s_ + bp[:, 0]
        py = obj[:, 0] * s_ + obj[:, 1] * c + bp[:, 1]
        P = np.stack([px, py, np.full_like(px, face_height)], axis=1) @ R.T + t
        xn, yn = P[:, 0] / P[:, 2], P[:, 1] / P[:, 2]
        if hold_lens:
            xd, yd = distort_normalized(xn, yn, held)
            return np.stack([K[0, 0] * xd + K[0, 2], K[1, 1] * yd + K[1, 2]], axis=1)
        r2 = xn * xn + yn * yn
        f = 1 + k1 * r2 + k2 * r2 * r2
        return np.stack([K[0, 0] * xn * f + K[0, 2], K[1, 1] * yn * f + K[1, 2]], axis=1)

    x0 = x0[2:] if hold_lens else x0
    sol = least_squares(lambda x: (project(x) - meas).ravel(), x0, method="lm", x_scale="jac")
    x = np.concatenate([[0.0, 0.0], sol.x]) if hold_lens else sol.x
    R, _ = cv2.Rodrigues(x[2:5])
    T_cam_desk = np.eye(4)
    T_cam_desk[:3, :3] = R
    T_cam_desk[:3, 3] = x[5:8]
    rms = float(np.sqrt(np.mean(np.sum((project(sol.x) - meas) ** 2, axis=1))))
    dist = held[:5].copy() if hold_lens else np.array([x[0], x[1], 0.0, 0.0, 0.0])
    model = CameraModel(K.copy(), dist, np.linalg.inv(T_cam_desk), nominal.width,
                        nominal.height, nominal.name)
    return model, rms
