"""Calibration of the side camera from chessboards: intrinsics, then its pose on the desk.

Stage: calibration (pointing owns the ``side`` section of the calibration folder).

Procedure (``pwb calibrate-side``; ``scenes/scenarios/calibrate_side.toml`` plays it on the
twin):

1. **Intrinsics.** A chessboard is held tilted and lifted in front of the side camera in a
   dozen poses, lit by a ceiling light (the side spotlight lights only above ~6-8 cm, a
   ceiling light everything). ``cv2.calibrateCamera`` gives the focal length and ``k1, k2``;
   the principal point is held at the image centre, square pixels, tangential terms and
   ``k3`` at 0: a dozen views do not pin those down, and a principal point that drifts a
   few pixels tilts the pose of step 2 by a degree, centimetres at the arm.
2. **Extrinsics in the desk frame.** The board is laid flat on the glass in a few places
   the side camera sees well (near it). In each place the under-desk camera sees it in a
   reflection frame (``LightState(under=True)``), which with the under-desk camera's model
   gives the board's pose on the desk (``solvePnP``); the side camera sees it under a
   ceiling light. All boards' desk-frame corners and their side-camera pixels go into one
   ``solvePnP`` with the intrinsics of step 1: ``T_world_cam`` of the side camera.

The chessboard's corner grid is symmetric, so a board seen from below (mirrored) and from
the side may list its corners in different orders. Each board is solved for the four
orderings that keep the grid (identity, 180-degree turn, two flips); flips put the camera
below the glass and are dropped; of the two turns, the one whose camera lies nearer the
rig file's nominal side camera position is kept (the nominal is used for this choice
only, a coarse prior: which side of the desk the camera is on).

The seam with the under-desk calibration (issue 3): the under model is read from the
calibration folder's ``under`` section (``data["model"]``) when present, else the backend's
nominal under model is used (:func:`under_model_for`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from pwb.calibration.store import Section, load_calibration
from pwb.errors import ConfigError
from pwb.types import CameraModel

#: Fewer intrinsic views than this cannot fix K and the radial terms.
MIN_INTRINSIC_VIEWS = 6
#: A board whose corners reproject worse than this (px) is dropped from the pose fit.
MAX_BOARD_RMS_PX = 1.0


@dataclass(frozen=True)
class SideCalibration:
    """Result of :func:`calibrate_side`.

    Attributes
    ----------
    ok : bool
    reason : str
        Why not, with what to do ("" when ok).
    model : CameraModel or None
        The side camera: K, dist and T_world_cam in the desk frame.
    intrinsic_rms_px, extrinsic_rms_px : float
        Reprojection errors of the two steps.
    views : dict
        How many views each step used.
    lens : pwb.calibration.lens.LensCalibration or None
        The intrinsics used (given, or fitted in step 1): kept even where step 2 failed.
    """

    ok: bool
    reason: str = ""
    model: CameraModel | None = None
    intrinsic_rms_px: float = float("nan")
    extrinsic_rms_px: float = float("nan")
    views: dict = field(default_factory=dict)
    lens: object = None

    def section(self, under_source: str) -> Section:
        """The calibration-folder ``side`` section of this result."""
        return Section({"model": self.model.to_dict(), "intrinsic_rms_px": self.intrinsic_rms_px,
                        "extrinsic_rms_px": self.extrinsic_rms_px, "views": self.views,
                        "under_model_source": under_source})


def chessboard_corners(squares: tuple[int, int], square: float) -> np.ndarray:
    """(N, 3) inner corners of a printed chessboard in its own frame (metres), row by row.

    ``squares = (cols, rows)`` squares of side ``square``; origin at the board centre:
    corners at ``((i - cols/2) s, (j - rows/2) s, 0)``, ``i = 1..cols-1``, ``j = 1..rows-1``.
    """
    cols, rows = squares
    i, j = np.meshgrid(np.arange(1, cols), np.arange(1, rows))
    x = (i.ravel() - cols / 2) * square
    y = (j.ravel() - rows / 2) * square
    return np.stack([x, y, np.zeros_like(x)], axis=1)


def detect_corners(image: np.ndarray, inner: tuple[int, int]) -> np.ndarray | None:
    """Inner chessboard corners in a frame, sub-pixel (the one finder of every calibration,
    :func:`pwb.calibration.corners.find_chessboard`; the frame is not enlarged).

    Parameters
    ----------
    image : (H, W) float
        0..1 frame.
    inner : (cols, rows)
        Inner corners per row and column, as OpenCV counts them (squares - 1 each).

    Returns
    -------
    corners_img : (N, 2) float64 or None
        ``(u, v)`` pixels, row by row in the detector's order; None when not found.
    """
    from pwb.calibration.corners import find_chessboard

    return find_chessboard(image, inner)


def _grid_orders(inner: tuple[int, int]) -> list[np.ndarray]:
    """Index permutations of a cols x rows corner grid that keep its shape."""
    nc, nr = inner
    idx = np.arange(nc * nr).reshape(nr, nc)
    return [idx.ravel(), idx[::-1, ::-1].ravel(), idx[::-1, :].ravel(), idx[:, ::-1].ravel()]


def _pnp(obj: np.ndarray, img: np.ndarray, model_K: np.ndarray, dist: np.ndarray):
    ok, rvec, tvec = cv2.solvePnP(obj.astype(np.float64), img.astype(np.float64), model_K, dist,
                                  flags=cv2.SOLVEPNP_ITERATIVE)
    if not ok:
        return None
    proj, _ = cv2.projectPoints(obj, rvec, tvec, model_K, dist)
    rms = float(np.sqrt(np.mean(np.sum((proj.reshape(-1, 2) - img) ** 2, axis=1))))
    R, _ = cv2.Rodrigues(rvec)
    T_cam_obj = np.eye(4)
    T_cam_obj[:3, :3], T_cam_obj[:3, 3] = R, tvec.ravel()
    return T_cam_obj, rms


def board_corners_desk(image: np.ndarray, corners_target: np.ndarray, inner: tuple[int, int],
                       under_model: CameraModel) -> np.ndarray | None:
    """Desk-frame corners of a board on the glass, from an under-desk reflection frame.

    Parameters
    ----------
    corners_target : (N, 3) float
        The board's inner corners in its own frame (metres).

    Returns
    -------
    corners_world : (N, 3) float64 or None
        In the under detection's order; None when the board is not found.
    """
    found = detect_corners(image, inner)
    if found is None:
        return None
    res = _pnp(corners_target, found, under_model.K, under_model.dist)
    if res is None or res[1] > MAX_BOARD_RMS_PX:
        return None
    T_world_obj = under_model.T_world_cam @ res[0]
    return corners_target @ T_world_obj[:3, :3].T + T_world_obj[:3, 3]


def fit_intrinsics(intrinsic_images: list[np.ndarray], inner: tuple[int, int],
                   corners_target: np.ndarray, size: tuple[int, int]):
    """Step 1: the lens from the tilted views (:func:`pwb.calibration.lens.fit_lens`: the
    lens model and a free principal point where the views determine them).

    Returns
    -------
    LensCalibration, or str
        The reason (with what to do) where the views do not suffice.
    """
    from pwb.calibration.lens import detect_views, fit_lens
    from pwb.errors import PwbError

    views = detect_views(intrinsic_images, inner)
    found = sum(v.corners_img is not None for v in views)
    if found < MIN_INTRINSIC_VIEWS:
        return (f"the board was found in {found} of {len(intrinsic_images)} intrinsic views, "
                f"need {MIN_INTRINSIC_VIEWS}: tilt it less, bring it nearer, light it")
    square = float(np.linalg.norm(corners_target[1] - corners_target[0]))
    try:
        return fit_lens(views, inner, square, size, min_views=MIN_INTRINSIC_VIEWS)
    except PwbError as e:
        return str(e)


def calibrate_side(intrinsic_images: list[np.ndarray], extrinsic_pairs: list[tuple],
                   corners_target: np.ndarray, inner: tuple[int, int],
                   under_model: CameraModel, nominal_side: CameraModel, *,
                   lens=None) -> SideCalibration:
    """Calibrate the side camera (see the module header for the procedure).

    Parameters
    ----------
    intrinsic_images : list of (H, W) float
        Side frames of the board tilted in front of the side camera.
    extrinsic_pairs : list of ((H, W), (H', W'))
        ``(under_reflection_frame, side_frame)`` of the board lying on the glass.
    corners_target : (N, 3) float
        Inner corners in the board frame (``TargetSpec.corners_target()``).
    inner : (cols - 1, rows - 1)
    under_model : CameraModel
        The under-desk camera (:func:`under_model_for`).
    nominal_side : CameraModel
        The rig's nominal side camera: its size, and its position as the prior that picks
        between the two 180-degree-symmetric poses.
    lens : pwb.calibration.lens.LensCalibration, optional
        The side camera's lens (``pwb calibrate-lens --camera side``): step 1 is skipped and
        only the pose is fitted.

    Returns
    -------
    SideCalibration
    """
    w, h = nominal_side.width, nominal_side.height
    for im in (*intrinsic_images, *(p[1] for p in extrinsic_pairs)):
        if im.shape[:2] != (h, w):
            return SideCalibration(False, f"the side frames are {im.shape[1]}x{im.shape[0]}, "
                                   f"the side camera's model {w}x{h}: open the source with a "
                                   "model of its size (the rig's resolution)")
    if lens is not None:
        lens = lens.scaled_to(w, h)
        K, dist = lens.K.copy(), np.asarray(lens.dist, float)[:5].copy()
        rms_i, n_views = float(lens.rms_px), lens.views_used
    else:
        lens = fit_intrinsics(intrinsic_images, inner, corners_target, (w, h))
        if isinstance(lens, str):
            return SideCalibration(False, lens)
        K, dist, rms_i, n_views = lens.K, lens.dist, lens.rms_px, lens.views_used
    views = [None] * n_views
    objs, imgs = [], []
    prior = nominal_side.center_world
    for under_img, side_img in extrinsic_pairs:
        world = board_corners_desk(under_img, corners_target, inner, under_model)
        side = detect_corners(side_img, inner)
        if world is None or side is None:
            continue
        best = None
        for order in _grid_orders(inner):
            res = _pnp(world[order], side, K, dist)
            if res is None or res[1] > MAX_BOARD_RMS_PX:
                continue
            T_world_cam = np.linalg.inv(res[0])
            c = T_world_cam[:3, 3]
            if c[2] <= np.max(world[:, 2]):
                continue  # a flipped order puts the camera under the glass
            score = np.linalg.norm(c - prior)
            if best is None or score < best[0]:
                best = (score, order)
        if best is not None:
            objs.append(world[best[1]])
            imgs.append(side)
    if not objs:
        return SideCalibration(False, "no board on the glass was found by both cameras: lay it "
                               "flat nearer the side camera, under lights on for the under view",
                               intrinsic_rms_px=float(rms_i), views={"intrinsic": len(views)},
                               lens=lens)
    res = _pnp(np.vstack(objs), np.vstack(imgs), K, dist)
    if res is None:
        return SideCalibration(False, "solvePnP failed on the boards on the glass: add boards",
                               intrinsic_rms_px=float(rms_i), lens=lens)
    T_world_cam = np.linalg.inv(res[0])
    model = CameraModel(K, dist, T_world_cam, w, h, "side")
    return SideCalibration(True, "", model, float(rms_i), res[1],
                           {"intrinsic": len(views), "extrinsic": len(objs),
                            "intrinsic_offered": len(intrinsic_images),
                            "extrinsic_offered": len(extrinsic_pairs)}, lens=lens)


def under_model_for(folder: str | Path | None, nominal_under: CameraModel
                    ) -> tuple[CameraModel, str]:
    """The under-desk camera model: the calibration folder's ``under`` section, else nominal.

    Returns
    -------
    (model, source) : (CameraModel, str)
        ``source`` is ``"calibration"`` or ``"nominal"``.
    """
    if folder is not None and (Path(folder) / "calibration.json").is_file():
        cal = load_calibration(folder)
        sec = cal.sections.get("under")
        if sec is not None and "model" in sec.data:
            return sec.camera_model("model"), "calibration"
    return nominal_under, "nominal"


def side_model_from(folder: str | Path) -> CameraModel:
    """The calibrated side camera from a calibration folder's ``side`` section.

    Raises
    ------
    ConfigError
        No side section: run ``pwb calibrate-side`` first.
    """
    path = Path(folder) / "calibration.json"
    if not path.is_file():
        raise ConfigError(path, "<file>", "no calibration here",
                          f"run `pwb calibrate-side --out {folder}` first")
    cal = load_calibration(folder)
    if "side" not in cal.sections:
        raise ConfigError(path, "sections.side", "is missing",
                          f"run `pwb calibrate-side --out {folder}` first")
    return cal.sections["side"].camera_model("model")
