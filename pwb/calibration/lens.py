"""A camera's lens from chessboard views: intrinsics with a data-chosen distortion model.

Stage: calibration, intrinsics (``pwb calibrate-lens``; reused by ``pwb calibrate-side``
and ``pwb calibrate``, which then fit only the pose the desk boards constrain).

Procedure (:func:`calibrate_lens`):

1. **Views.** Each image is searched for the board (:func:`pwb.calibration.corners.
   find_chessboard`, inner corners as OpenCV counts them). A found board whose edges are
   much wider than the series' (``cv2.estimateChessboardSharpness``: motion blur, defocus)
   is rejected as blurred.
2. **Fit** (:mod:`pwb.calibration.lens_model`). ``cv2.calibrateCameraExtended`` with a
   free principal point and free ``fx, fy``, for each lens model ``k1 k2``,
   ``k1 k2 p1 p2``, ``k1 k2 k3``, ``k1 k2 k3 p1 p2``. A model is admissible when every term
   it adds is determined by the views (more than :data:`DETERMINED_SIGMAS` standard
   deviations from 0; ``k3`` alone, ``p1 p2`` jointly; the larger of the Gauss-Newton and
   the jackknife-over-views deviations); of the admissible models the one with the lowest
   Bayesian information criterion ``2N ln(rms^2) + p ln(2N)`` (N corners, p parameters) is
   kept, and a model with more terms only where it lowers the rms by
   :data:`MODEL_MIN_GAIN`: a term stays only where it pays for itself. The same test holds
   the principal point at the image centre where the views do not place it significantly
   off it (or not to within :data:`PRINCIPAL_MAX_SD_PX`), and the pixels square where
   ``fx - fy`` is within its own uncertainty; the result says so. Where the views cannot
   fix the focal length
   (boards all square-on to the camera, :func:`perspective`, or a focal length known to
   worse than :data:`FOCAL_MAX_REL_SD`) the fit is refused with what to do.
3. **Outliers.** A view whose reprojection rms exceeds :data:`OUTLIER_FACTOR` times the
   median (and :data:`OUTLIER_MIN_PX`) is dropped and the fit repeated, one view at a time.

The result records per-view errors, what was rejected and why, and the corners seen, from
which :mod:`pwb.calibration.lens_coverage` draws a **coverage picture** of where in the
image the corners fell: distortion is only known where corners were seen.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field

import cv2
import numpy as np

from pwb.calibration.corners import find_chessboard, sharpness_px
from pwb.calibration.lens_model import (  # noqa: F401  (re-exported: the fit's settings)
    DETERMINED_SIGMAS,
    LENS_MODELS,
    MODEL_MIN_GAIN,
    PRINCIPAL_MAX_SD_PX,
    choose_model,
    hold_what_views_do_not_fix,
)
from pwb.calibration.lens_stats import PARAMETERS
from pwb.errors import PwbError

log = logging.getLogger(__name__)

#: Fewer views than this cannot fix the focal length, principal point and distortion.
MIN_VIEWS = 4
#: Views whose boards are all this near square-on (:func:`perspective`) are refused: the
#: focal length trades against the distance.
MIN_PERSPECTIVE = 0.03
#: A focal length less certain than this (fraction, one sigma) is refused.
FOCAL_MAX_REL_SD = 0.05
#: A view is blurred when its edges are this much wider than the series' median and wider
#: than :data:`BLUR_MIN_PX`.
BLUR_FACTOR, BLUR_MIN_PX = 1.6, 5.0
#: A view is an outlier above this factor of the median per-view rms, and this many px.
OUTLIER_FACTOR, OUTLIER_MIN_PX = 4.0, 1.0
#: Coverage grid: cells across and down.
COVERAGE_CELLS = (8, 6)

def board_object_points(inner: tuple[int, int], square: float) -> np.ndarray:
    """(cols * rows, 3) float32 inner corners in the board frame (m), row by row from the
    first corner, ``z = 0`` (OpenCV's convention)."""
    cols, rows = inner
    g = np.zeros((cols * rows, 3), np.float32)
    g[:, :2] = np.mgrid[0:cols, 0:rows].T.reshape(-1, 2) * square
    return g


@dataclass
class LensView:
    """One offered view.

    Attributes
    ----------
    label : str
        Where it came from (file name, frame number).
    corners_img : (N, 2) float64 or None
        Found inner corners (px); None when the board was not found.
    sharpness_px : float
        Mean edge width (px), NaN when not found.
    used : bool
    reason : str
        Why not used ("" when used).
    rms_px : float
        Reprojection rms of this view in the final fit (NaN when not used).
    """

    label: str
    corners_img: np.ndarray | None
    sharpness_px: float = float("nan")
    used: bool = False
    reason: str = ""
    rms_px: float = float("nan")


@dataclass
class LensCalibration:
    """A lens: pinhole intrinsics and distortion at one image size.

    Attributes
    ----------
    K : (3, 3) float64
        ``[[fx, 0, cx], [0, fy, cy], [0, 0, 1]]`` (px, pixel-centre convention).
    dist : (5,) float64
        OpenCV order ``k1 k2 p1 p2 k3`` (terms not in the model are 0).
    width, height : int
        Image size the lens was calibrated at (px).
    rms_px : float
        Reprojection rms over the views used.
    model : str
        The lens model chosen (e.g. ``"k1 k2 p1 p2"``).
    principal_point_free : bool
        False where the views could not place it and it was held at the image centre.
    std : dict
        One-sigma uncertainties (``fx fy cx cy`` px, distortion terms).
    views : list of LensView
    inner : (int, int)
        The board's inner corners (cols, rows); ``square`` its square side (m).
    notes : list of str
        What the fit decided and why (models refused, principal point held).
    """

    K: np.ndarray
    dist: np.ndarray
    width: int
    height: int
    rms_px: float
    model: str
    principal_point_free: bool
    std: dict
    views: list[LensView] = field(default_factory=list)
    inner: tuple[int, int] = (0, 0)
    square: float = 0.0
    notes: list[str] = field(default_factory=list)

    @property
    def views_used(self) -> int:
        return sum(v.used for v in self.views)

    @property
    def views_offered(self) -> int:
        return len(self.views)

    def summary(self) -> dict:
        """The JSON result of ``pwb calibrate-lens --json`` (see the issue's format)."""
        return {"fx": float(self.K[0, 0]), "fy": float(self.K[1, 1]),
                "cx": float(self.K[0, 2]), "cy": float(self.K[1, 2]),
                "dist": [float(v) for v in self.dist], "rms_px": float(self.rms_px),
                "views_used": self.views_used, "views_offered": self.views_offered,
                "width": self.width, "height": self.height, "model": self.model,
                "principal_point_free": self.principal_point_free,
                "std": {k: float(v) for k, v in self.std.items()},
                "board_inner_corners": list(self.inner), "square_m": self.square,
                "per_view": [{"view": v.label, "used": v.used, "reason": v.reason,
                              "rms_px": None if np.isnan(v.rms_px) else float(v.rms_px),
                              "sharpness_px": None if np.isnan(v.sharpness_px)
                              else float(v.sharpness_px)} for v in self.views],
                "notes": list(self.notes)}

    def to_dict(self) -> dict:
        """For the calibration folder (:func:`lens_section`)."""
        d = self.summary()
        d["K"] = self.K.tolist()
        return d

    @classmethod
    def from_dict(cls, d: dict) -> LensCalibration:
        views = [LensView(v["view"], None, v.get("sharpness_px") or float("nan"), v["used"],
                          v["reason"], v["rms_px"] if v["rms_px"] is not None else float("nan"))
                 for v in d.get("per_view", [])]
        return cls(np.asarray(d["K"], float), np.asarray(d["dist"], float), int(d["width"]),
                   int(d["height"]), float(d["rms_px"]), d["model"],
                   bool(d["principal_point_free"]), dict(d.get("std", {})), views,
                   tuple(d.get("board_inner_corners", (0, 0))), float(d.get("square_m", 0.0)),
                   list(d.get("notes", [])))

    def scaled_to(self, width: int, height: int) -> LensCalibration:
        """The same lens for frames resized to ``width x height`` (same aspect only).

        Raises
        ------
        PwbError
            Another aspect ratio: no exact scaling exists.
        """
        if (width, height) == (self.width, self.height):
            return self
        s = width / self.width
        if abs(height / self.height - s) > 1e-9:
            raise PwbError(f"the lens was calibrated at {self.width}x{self.height}, frames are "
                           f"{width}x{height} (another aspect ratio); run `pwb calibrate-lens` "
                           "at this resolution")
        K = self.K.copy()
        K[0, 0] *= s
        K[1, 1] *= s
        K[0, 2] = (K[0, 2] + 0.5) * s - 0.5
        K[1, 2] = (K[1, 2] + 0.5) * s - 0.5
        return LensCalibration(K, self.dist.copy(), width, height, self.rms_px * s, self.model,
                               self.principal_point_free, dict(self.std), self.views,
                               self.inner, self.square,
                               [*self.notes, f"scaled from {self.width}x{self.height}"])


def detect_views(images, inner: tuple[int, int], labels: list[str] | None = None
                 ) -> list[LensView]:
    """Search each image for the board and measure its sharpness.

    Parameters
    ----------
    images : iterable of (H, W) or (H, W, 3) arrays
    inner : (cols, rows)
        Inner corners, as OpenCV counts them.
    labels : list of str, optional
        A name per image (default its index).
    """
    out = []
    for k, img in enumerate(images):
        label = labels[k] if labels is not None else str(k)
        c = find_chessboard(img, inner)
        if c is None:
            out.append(LensView(label, None, reason="board not found"))
            continue
        out.append(LensView(label, c, sharpness_px(img, inner, c)))
    return out


def perspective(corners_img: np.ndarray, inner: tuple[int, int]) -> float:
    """How far a view is from square-on: the larger relative difference between the
    lengths of the board's opposite outer edges (0 for a board square to the camera)."""
    cols, rows = inner
    g = np.asarray(corners_img, float).reshape(rows, cols, 2)
    top, bottom = np.linalg.norm(g[0, -1] - g[0, 0]), np.linalg.norm(g[-1, -1] - g[-1, 0])
    left, right = np.linalg.norm(g[-1, 0] - g[0, 0]), np.linalg.norm(g[-1, -1] - g[0, -1])
    return float(max(abs(top - bottom) / max(top, bottom), abs(left - right) / max(left, right)))


def fit_lens(views: list[LensView], inner: tuple[int, int], square: float,
             size: tuple[int, int], *, min_views: int = MIN_VIEWS,
             reject_outliers: bool = True) -> LensCalibration:
    """Fit the lens to the found views (rejecting blurred and outlying ones).

    Parameters
    ----------
    views : list of LensView
        From :func:`detect_views` (modified: ``used``, ``reason``, ``rms_px`` are set).
    inner : (cols, rows)
    square : float
        Square side (m); it scales only the board poses, not the intrinsics.
    size : (width, height)
        Image size (px).
    reject_outliers : bool
        False: keep every sharp view however large its error (step 3 skipped), to compare
        the solver with another one on the same corners.

    Raises
    ------
    PwbError
        Too few usable views, or views that cannot fix the focal length.
    """
    obj = board_object_points(inner, square)
    notes: list[str] = []
    found = [v for v in views if v.corners_img is not None]
    sharp = np.array([v.sharpness_px for v in found])
    if len(found) and np.isfinite(sharp).any():
        limit = max(BLUR_FACTOR * float(np.nanmedian(sharp)), BLUR_MIN_PX)
        for v in found:
            if np.isfinite(v.sharpness_px) and v.sharpness_px > limit:
                v.reason = f"blurred (edges {v.sharpness_px:.1f} px wide, limit {limit:.1f})"
    pool = [v for v in found if not v.reason]
    if len(pool) < min_views:
        raise PwbError(f"the board was usable in {len(pool)} of {len(views)} views, need "
                       f"{min_views}: show the whole board ({inner[0]}x{inner[1]} inner corners)"
                       " sharp, tilted, at several places across the image")
    tilt = max(perspective(v.corners_img, inner) for v in pool)
    if tilt < MIN_PERSPECTIVE:
        raise PwbError(f"every view shows the board nearly square-on (opposite edges differ by "
                       f"at most {tilt * 100:.1f} %), which cannot fix the focal length: tilt "
                       "the board 20-45 degrees towards the camera in several views")
    extra, decided = 0, False
    while True:
        pts = [v.corners_img for v in pool]
        fit = choose_model(obj, pts, size, extra, notes)
        if not decided:
            decided = True
            extra = hold_what_views_do_not_fix(obj, pts, size, fit, notes)
            if extra:
                continue
        med = float(np.median(fit.per_view))
        worst = int(np.argmax(fit.per_view))
        bad = fit.per_view[worst] > max(OUTLIER_FACTOR * med, OUTLIER_MIN_PX)
        if bad and reject_outliers and len(pool) > min_views:
            pool[worst].reason = (f"outlier (rms {fit.per_view[worst]:.2f} px, median "
                                  f"{med:.2f})")
            pool = pool[:worst] + pool[worst + 1:]
            continue
        break
    rel = max(fit.std[0] / fit.K[0, 0], fit.std[1] / fit.K[1, 1])
    if not np.isfinite(rel) or rel > FOCAL_MAX_REL_SD:
        raise PwbError(f"these views fix the focal length only to +-{rel * 100:.1f} %: tilt the "
                       "board 20-45 degrees towards the camera in several views")
    for v, e in zip(pool, fit.per_view, strict=True):
        v.used, v.rms_px = True, float(e)
    std = {n: float(s) for n, s in zip(PARAMETERS, fit.std[:9], strict=True)}
    if extra & cv2.CALIB_FIX_ASPECT_RATIO:  # OpenCV reports the one focal length's sd as fy's
        std["fx"] = std["fy"] * float(fit.K[0, 0] / fit.K[1, 1])
    log.info("lens: model %s, rms %.3f px, %d of %d views", fit.model, fit.rms, len(pool),
             len(views))
    return LensCalibration(fit.K.astype(np.float64), fit.dist, int(size[0]), int(size[1]),
                           fit.rms, fit.model, not extra & cv2.CALIB_FIX_PRINCIPAL_POINT, std,
                           list(views), tuple(inner),
                           float(square), notes)


def calibrate_lens(images, inner: tuple[int, int], square: float, *,
                   labels: list[str] | None = None) -> LensCalibration:
    """Calibrate a lens from images of a chessboard (see the module header).

    Parameters
    ----------
    images : list of (H, W) or (H, W, 3) arrays
        The camera's frames; images of another size than most are refused (reported).
    inner : (cols, rows)
        Inner corners, as OpenCV counts them (a 10 x 7-square board is ``(9, 6)``).
    square : float
        Square side (m).
    labels : list of str, optional
        A name per image for the per-view report (unique).

    Raises
    ------
    PwbError
        No images, or a fit refused (see :func:`fit_lens`).
    """
    images = list(images)
    if not images:
        raise PwbError("no images to calibrate the lens from")
    labels = labels if labels is not None else [str(k) for k in range(len(images))]
    shapes = [im.shape[:2] for im in images]
    h, w = max(set(shapes), key=shapes.count)  # the series' size; others are refused
    keep = [k for k, s in enumerate(shapes) if s == (h, w)]
    views = detect_views([images[k] for k in keep], inner, [labels[k] for k in keep])
    by_label = {v.label: v for v in views}
    all_views = [by_label.get(labels[k]) or LensView(
        labels[k], None, reason=f"size {shapes[k][1]}x{shapes[k][0]}, the series is {w}x{h}")
        for k in range(len(images))]
    lens = fit_lens(all_views, inner, square, (w, h))
    return lens


# --- the calibration folder ---------------------------------------------------------------

def lens_section_name(camera: str) -> str:
    """The calibration folder's section holding camera ``camera``'s lens."""
    return f"lens_{camera}"


def save_lens(folder, camera: str, lens: LensCalibration, *, rig: str = "",
              source: str = ""):
    """Write (replace) the ``lens_<camera>`` section of a calibration folder, atomically.

    Returns
    -------
    Path of the folder's ``calibration.json``.
    """
    from pwb.calibration.store import Section, update_section

    data = lens.to_dict()
    data["camera"], data["source"] = camera, source
    return update_section(folder, lens_section_name(camera), Section(data), rig=rig)


def load_lens(folder, camera: str, width: int | None = None,
              height: int | None = None) -> LensCalibration | None:
    """Camera ``camera``'s lens from a calibration folder, or None where it has none.

    With ``width, height`` the lens is scaled to that frame size where exact
    (:meth:`LensCalibration.scaled_to`; another aspect ratio raises PwbError).
    """
    from pathlib import Path

    from pwb.calibration.store import load_calibration

    if folder is None or not (Path(folder) / "calibration.json").is_file():
        return None
    sec = load_calibration(folder).sections.get(lens_section_name(camera))
    if sec is None:
        return None
    lens = LensCalibration.from_dict(sec.data)
    if width is not None and height is not None:
        lens = lens.scaled_to(int(width), int(height))
    return lens
