"""Which lens model, and which of the principal point and aspect ratio, the views determine.

Stage: calibration, intrinsics (step 2 of :func:`pwb.calibration.lens.fit_lens`).

Every lens model of :data:`LENS_MODELS` is fitted (``cv2.calibrateCameraExtended``); a
model is admissible when every term it adds is **determined** by the views: more than
:data:`DETERMINED_SIGMAS` standard deviations from 0, ``k3`` alone and the tangential
pair ``p1 p2`` jointly (one decentring, whose direction in the image is arbitrary: a
decentring along an image axis leaves one component at 0 and is still determined;
:func:`pwb.calibration.lens_stats.joint_sigmas`). Of the admissible models the one with
the lowest BIC is kept, and a model with more terms only where it lowers the rms by
:data:`MODEL_MIN_GAIN`. The same test holds the principal point at the image centre and
the pixels square (``fx - fy`` against its own standard deviation) where the views do not
find them otherwise.

**Which standard deviation.** Two are computed and the larger is used, so a term is kept
only where both find it: the Gauss-Newton one at the solution
(:func:`pwb.calibration.lens_stats.intrinsic_covariance`, which treats every corner's
error as independent) and the jackknife over views (:func:`jackknife`: the spread of the
fit with each view left out in turn, the view being the unit whose errors are
independent). Corner errors within a view are not independent (one blur, one lighting,
one board flatness), and on OpenCV's real sample series the jackknife's deviations are
2-4 times the Gauss-Newton ones: on its right-camera series ``fx - fy = +0.36 px`` is
3.7 Gauss-Newton sigmas from 0 and 1.1 jackknife sigmas.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np

from pwb.calibration.lens_stats import (
    PARAMETERS,
    intrinsic_covariance,
    jackknife_covariance,
    joint_sigmas,
)
from pwb.errors import PwbError

#: A term is determined when |value| > this many standard deviations.
DETERMINED_SIGMAS = 3.0
#: A principal point less certain than this (px, one sigma) is held at the image centre.
PRINCIPAL_MAX_SD_PX = 5.0
#: A lens model with more terms is taken only where it lowers the rms by this fraction:
#: higher-order terms fitted to a small sharp improvement extrapolate wildly outside the
#: corners seen (k3 against k2 on a dozen views).
MODEL_MIN_GAIN = 0.03
#: The jackknife leaves one view out: it needs at least this many views left.
JACKKNIFE_MIN_VIEWS = 4

#: The lens models tried: name, OpenCV flags, the distortion terms they free.
_BASE = cv2.CALIB_FIX_K4 | cv2.CALIB_FIX_K5 | cv2.CALIB_FIX_K6
LENS_MODELS = (
    ("k1 k2", _BASE | cv2.CALIB_FIX_K3 | cv2.CALIB_ZERO_TANGENT_DIST, ()),
    ("k1 k2 p1 p2", _BASE | cv2.CALIB_FIX_K3, (2, 3)),
    ("k1 k2 k3", _BASE | cv2.CALIB_ZERO_TANGENT_DIST, (4,)),
    ("k1 k2 k3 p1 p2", _BASE, (2, 3, 4)),
)


@dataclass
class Fit:
    """One ``cv2.calibrateCameraExtended`` result (``std`` in OpenCV's order
    ``fx fy cx cy k1 k2 p1 p2 k3 ...``, ``per_view`` each view's rms)."""

    rms: float
    K: np.ndarray
    dist: np.ndarray
    std: np.ndarray
    per_view: np.ndarray
    model: str
    flags: int
    rvecs: tuple = ()
    tvecs: tuple = ()
    #: :func:`jackknife` over the views this fit was made from, once computed
    #: (``(result,)``; empty until then).
    jackknife_memo: tuple = field(default=(), repr=False, compare=False)
    #: :func:`covariance` of this fit, once computed (``((names, cov),)``; empty until then).
    covariance_memo: tuple = field(default=(), repr=False, compare=False)

    def params(self) -> np.ndarray:
        """(9,) ``fx fy cx cy k1 k2 p1 p2 k3`` (:data:`pwb.calibration.lens_stats.PARAMETERS`)."""
        K, d = self.K, self.dist
        return np.array([K[0, 0], K[1, 1], K[0, 2], K[1, 2], d[0], d[1], d[2], d[3], d[4]])


def calibrate(obj, pts, size, flags, start: Fit | None = None) -> Fit:
    """``cv2.calibrateCameraExtended`` of the views ``pts`` (list of (N, 2)) at ``size``,
    from ``start``'s intrinsics where given (a nearby fit: fewer iterations)."""
    n = len(pts)
    K0 = np.array([[size[0], 0, (size[0] - 1) / 2], [0, size[0], (size[1] - 1) / 2],
                   [0, 0, 1.0]])
    d0 = np.zeros(5)
    if start is not None:
        K0, d0 = start.K.copy(), start.dist.copy()
        flags |= cv2.CALIB_USE_INTRINSIC_GUESS
    rms, K, dist, rvecs, tvecs, sd, _se, pve = cv2.calibrateCameraExtended(
        [obj] * n, [np.asarray(p).astype(np.float32).reshape(-1, 1, 2) for p in pts], size,
        K0, d0, flags=flags,
        criteria=(cv2.TERM_CRITERIA_COUNT + cv2.TERM_CRITERIA_EPS, 100, 1e-12))
    return Fit(float(rms), K, dist.ravel()[:5].astype(np.float64), sd.ravel().astype(float),
               pve.ravel().astype(float), "", flags, tuple(rvecs), tuple(tvecs))


def jackknife(obj, pts, size, fit: Fit) -> np.ndarray | None:
    """(9, 9) jackknife covariance of :meth:`Fit.params` over views, or None where fewer
    than :data:`JACKKNIFE_MIN_VIEWS` would be left or a leave-one-out fit fails.

    ``pts`` are the views ``fit`` was made from; the result is kept on the fit
    (``Fit.jackknife_memo``), so the model's term test and the principal point and aspect
    tests share one set of leave-one-out refits.
    """
    if not fit.jackknife_memo:
        fit.jackknife_memo = (_jackknife(obj, pts, size, fit),)
    return fit.jackknife_memo[0]


def covariance(obj, pts, fit: Fit) -> tuple[list[str], np.ndarray]:
    """The fit's free intrinsics and their Gauss-Newton covariance
    (:func:`~pwb.calibration.lens_stats.intrinsic_covariance`), kept on the fit
    (``Fit.covariance_memo``) so the term test and the principal point and aspect tests
    of the chosen model share one computation."""
    if not fit.covariance_memo:
        fit.covariance_memo = (intrinsic_covariance(obj, pts, fit.K, fit.dist, fit.rvecs,
                                                    fit.tvecs, fit.flags),)
    return fit.covariance_memo[0]


def _jackknife(obj, pts, size, fit: Fit) -> np.ndarray | None:
    if len(pts) - 1 < JACKKNIFE_MIN_VIEWS:
        return None
    try:
        runs = [calibrate(obj, pts[:k] + pts[k + 1:], size, fit.flags, fit).params()
                for k in range(len(pts))]
    except cv2.error:
        return None
    return jackknife_covariance(np.array(runs))


def weak_terms(obj, pts, size, fit: Fit, terms: tuple[int, ...]) -> list[str]:
    """The distortion terms a model adds that the views do not determine (module header)."""
    if not terms:
        return []
    names, cov = covariance(obj, pts, fit)
    groups = []
    if 4 in terms:
        groups.append(("k3", [names.index("k3")], [8], fit.dist[4:5]))
    if 2 in terms:
        groups.append(("p1 p2", [names.index("p1"), names.index("p2")], [6, 7], fit.dist[2:4]))
    weak = {g[0] for g in groups if joint_sigmas(g[3], cov[np.ix_(g[1], g[1])])
            <= DETERMINED_SIGMAS}
    if groups and not weak:  # determined by Gauss-Newton: by the views too?
        jk = jackknife(obj, pts, size, fit)
        if jk is not None:
            weak = {g[0] for g in groups
                    if joint_sigmas(g[3], jk[np.ix_(g[2], g[2])]) <= DETERMINED_SIGMAS}
    return [g[0] for g in groups if g[0] in weak]


def choose_model(obj, pts, size, extra_flags: int, notes: list[str]) -> Fit:
    """Fit every lens model, keep the admissible one with the lowest BIC."""
    n_obs = 2 * len(obj) * len(pts)
    best, best_bic = None, np.inf
    for name, flags, terms in LENS_MODELS:
        try:
            fit = calibrate(obj, pts, size, flags | extra_flags)
        except cv2.error as e:  # a degenerate set of views
            notes.append(f"{name}: OpenCV could not fit it ({e.err})")
            continue
        fit.model = name
        if best is not None and fit.rms > (1 - MODEL_MIN_GAIN) * best.rms:
            notes.append(f"model {name!r} not taken: rms {fit.rms:.3f} px against "
                         f"{best.rms:.3f} px with {best.model!r}, under "
                         f"{MODEL_MIN_GAIN * 100:.0f} % better")
            continue
        weak = weak_terms(obj, pts, size, fit, terms)
        if weak:
            notes.append(f"model {name!r} refused: {', '.join(weak)} not determined by these "
                         "views")
            continue
        n_par = 4 + 2 + len(terms)
        bic = n_obs * np.log(max(fit.rms, 1e-9) ** 2) + n_par * np.log(n_obs)
        if bic < best_bic:
            best, best_bic = fit, bic
    if best is None:
        raise PwbError("no lens model could be fitted to these views; offer more views of the "
                       "board, tilted and spread over the image")
    return best


def hold_what_views_do_not_fix(obj, pts, size: tuple[int, int], fit: Fit,
                               notes: list[str]) -> int:
    """OpenCV flags holding the principal point at the centre and the pixels square where
    the views do not find them significantly otherwise (the module header)."""
    names, cov = covariance(obj, pts, fit)
    jk = jackknife(obj, pts, size, fit)
    jk_var = np.diag(jk) if jk is not None else np.zeros(len(PARAMETERS))
    extra = 0
    centre = ((size[0] - 1) / 2, (size[1] - 1) / 2)
    off = (fit.K[0, 2] - centre[0], fit.K[1, 2] - centre[1])
    sd = (max(fit.std[2], np.sqrt(jk_var[2])), max(fit.std[3], np.sqrt(jk_var[3])))
    if max(sd) > PRINCIPAL_MAX_SD_PX or all(
            abs(o) <= DETERMINED_SIGMAS * s for o, s in zip(off, sd, strict=True)):
        notes.append(f"principal point held at the image centre: the views place it "
                     f"({off[0]:+.1f}, {off[1]:+.1f}) +- ({sd[0]:.1f}, {sd[1]:.1f}) px from it, "
                     "not significantly off (tilt the board more to free it)")
        extra |= cv2.CALIB_FIX_PRINCIPAL_POINT
    i, j = names.index("fx"), names.index("fy")
    diff = fit.K[0, 0] - fit.K[1, 1]
    var = cov[i, i] + cov[j, j] - 2 * cov[i, j]
    if jk is not None:
        var = max(var, jk[0, 0] + jk[1, 1] - 2 * jk[0, 1])
    sd_diff = float(np.sqrt(max(var, 0.0)))
    if abs(diff) <= DETERMINED_SIGMAS * sd_diff:
        notes.append(f"square pixels: fx - fy = {diff:+.2f} +- {sd_diff:.2f} px, within "
                     f"{DETERMINED_SIGMAS:.0f} sigma of 0")
        extra |= cv2.CALIB_FIX_ASPECT_RATIO
    else:
        notes.append(f"aspect ratio fitted: fx - fy = {diff:+.2f} +- {sd_diff:.2f} px, over "
                     f"{DETERMINED_SIGMAS:.0f} sigma from square pixels")
    return extra
