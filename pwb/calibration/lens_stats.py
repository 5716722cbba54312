"""Joint uncertainties of a lens fit: the covariance of its intrinsic parameters.

Stage: calibration, intrinsics (model choice, :mod:`pwb.calibration.lens`).
``cv2.calibrateCameraExtended`` returns each parameter's standard deviation but not their
covariance, which a test of several terms at once needs: the tangential pair ``p1, p2``
is one physical effect (a decentred lens element) whose direction in the image is
arbitrary, so whether it is determined must not depend on how that direction falls on the
image axes (testing each component alone does: a decentring along x shows as a large
``p1`` and a ``p2`` at 0, and the pair would be refused). The covariance is the usual
Gauss-Newton one at the solution, ``s^2 (J^T J)^-1`` with ``s^2`` the residuals' variance
per degree of freedom, over the free intrinsics and every view's pose, as OpenCV computes
its standard deviations; :func:`jackknife_covariance` is the one over views.
"""

from __future__ import annotations

from statistics import NormalDist

import cv2
import numpy as np

#: The parameters of :meth:`pwb.calibration.lens_model.Fit.params`, in order.
PARAMETERS = ("fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2", "k3")
#: ``cv2.projectPoints`` Jacobian columns after the pose (rvec 0..2, tvec 3..5).
_COLUMNS = {"fx": 6, "fy": 7, "cx": 8, "cy": 9, "k1": 10, "k2": 11, "p1": 12, "p2": 13,
            "k3": 14}


def free_intrinsics(flags: int) -> list[str]:
    """The intrinsic parameters ``cv2.calibrateCamera`` fits under ``flags``, in order
    (``"f"`` for the one focal length of a fixed aspect ratio)."""
    names = ["f"] if flags & cv2.CALIB_FIX_ASPECT_RATIO else ["fx", "fy"]
    if not flags & cv2.CALIB_FIX_PRINCIPAL_POINT:
        names += ["cx", "cy"]
    names += ["k1", "k2"]
    if not flags & cv2.CALIB_ZERO_TANGENT_DIST:
        names += ["p1", "p2"]
    if not flags & cv2.CALIB_FIX_K3:
        names.append("k3")
    return names


def intrinsic_covariance(obj: np.ndarray, pts: list[np.ndarray], K: np.ndarray,
                         dist: np.ndarray, rvecs, tvecs, flags: int
                         ) -> tuple[list[str], np.ndarray]:
    """Covariance of the free intrinsics of a fit, the poses marginalised.

    Parameters
    ----------
    obj : (N, 3) float32
        Board corners (m).
    pts : list of (N, 2) float
        Each view's image corners (px).
    K : (3, 3) float64
    dist : (5,) float64
        ``k1 k2 p1 p2 k3``.
    rvecs, tvecs : sequences of (3,) or (3, 1)
        Each view's pose, as ``cv2.calibrateCamera`` returns them.
    flags : int
        The fit's OpenCV flags (which parameters were free).

    Returns
    -------
    names : list of str
        :func:`free_intrinsics`.
    cov : (P, P) float64
        In the order of ``names`` (px^2 for focal lengths and the principal point).
    """
    names = free_intrinsics(flags)
    aspect = K[1, 1] / K[0, 0]
    n_int, n_views = len(names), len(pts)
    rows = 2 * len(obj)
    J = np.zeros((rows * n_views, n_int + 6 * n_views))
    res = []
    d = np.zeros(5)
    d[:min(5, len(dist))] = np.ravel(dist)[:5]
    for v in range(n_views):
        proj, jac = cv2.projectPoints(obj, np.ravel(rvecs[v]), np.ravel(tvecs[v]), K, d)
        res.append((proj.reshape(-1, 2) - np.asarray(pts[v], float)).ravel())
        r = slice(rows * v, rows * (v + 1))
        for j, name in enumerate(names):
            J[r, j] = (jac[:, 6] + aspect * jac[:, 7] if name == "f"
                       else jac[:, _COLUMNS[name]])
        J[r, n_int + 6 * v:n_int + 6 * (v + 1)] = jac[:, :6]
    e = np.concatenate(res)
    s2 = float(e @ e) / max(len(e) - J.shape[1], 1)
    cov = np.linalg.pinv(J.T @ J)[:n_int, :n_int] * s2
    return names, cov


def joint_sigmas(values: np.ndarray, cov: np.ndarray) -> float:
    """How far a group of terms is from all-zero, in one-parameter standard deviations.

    The Mahalanobis distance squared ``m = v^T C^-1 v`` is chi-square with ``len(v)``
    degrees of freedom under "all zero"; it is returned as the number of sigmas a single
    Gaussian term would need for the same tail probability, so one threshold
    (:data:`pwb.calibration.lens_model.DETERMINED_SIGMAS`) serves single terms and groups. For
    one term this is ``|v| / sd``.
    """
    v = np.atleast_1d(np.asarray(values, float))
    C = np.atleast_2d(np.asarray(cov, float))
    m = max(float(v @ np.linalg.solve(C, v)), 0.0)
    if len(v) == 1:
        return float(np.sqrt(m))
    if len(v) != 2:
        raise ValueError(f"joint_sigmas tests one or two terms, not {len(v)}")
    tail = float(np.exp(-m / 2))  # chi-square, 2 degrees of freedom
    if tail <= 0.0:
        return float("inf")
    return float(-NormalDist().inv_cdf(tail / 2))


def jackknife_covariance(runs: np.ndarray) -> np.ndarray:
    """Jackknife covariance ``(n - 1) / n sum (t_k - mean)(t_k - mean)^T`` of ``n``
    leave-one-out estimates ``runs`` (n, P)."""
    runs = np.asarray(runs, float)
    n = len(runs)
    d = runs - runs.mean(axis=0)
    return (n - 1) / n * (d.T @ d)
