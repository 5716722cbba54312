"""Calibration of the under-desk view: light images, lens and the camera-to-desk mapping.

Stage: calibration (issue 3, the ``under`` section of the calibration folder).

What is measured, and how
-------------------------
- **Background** ``(H, W)``: the mean of frames of the empty desk under the under-desk lights.
- **White image** ``(H, W)``: the paper's "maximum expected intensity at every pixel": the
  per-pixel maximum over frames of a bright white card passed over the whole desk. The
  segmentation normalises ``(I - background) / (white - background)`` so one threshold
  serves the whole, unevenly lit desk. Pixels where white barely exceeds background lie
  outside the desk's active area (the glass edge, the frame beyond it).
- **Lens distortion and the desk plane** from chessboards lying on the glass, found with
  ``cv2.findChessboardCorners`` and fitted by ``cv2.calibrateCamera``. Every board lies in
  the one desk plane and the camera looks straight up at it, so the focal length and the
  principal point are not observable (a fronto-parallel plane trades focal length against
  distance); they stay at the rig's nominal values and ``k1, k2`` plus each board's pose
  are solved. The image-to-desk mapping this gives is exact whatever the focal length.
- **The desk frame** is fixed by *the calibration origin*: the first chessboard of the
  calibration sequence lies centred on the desk centre with its 8 inner-corner columns
  along the desk's x axis (to the user's right). Its printed face is
  ``OBJECTS.board_face_height_m`` above the glass. The nominal camera model only tells
  which way round the board's corners run (OpenCV's corner order is ambiguous by 180
  degrees); it never sets a coordinate.

The result, :class:`UnderCalibration`, maps sub-pixel image points to desk metres through
a dense lookup table (undistort + homography precomputed at every pixel centre; bilinear in
between, exact to micrometres since the mapping is smooth).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from pwb.calibration.store import Section, check_resolution, load_calibration, update_section
from pwb.config import OBJECTS
from pwb.errors import ConfigError
from pwb.types import CameraModel

log = logging.getLogger(__name__)

SECTION = "under"
#: Inner corners (columns, rows) of the calibration chessboard (9 x 6 squares).
BOARD_CORNERS = (8, 5)
BOARD_SQUARE_M = 0.05


@dataclass
class UnderCalibration:
    """Everything the object pipeline needs to read the under-desk camera.

    Attributes
    ----------
    model : CameraModel
        Intrinsics, distortion and pose in the desk frame (z = 0 is the glass).
    H_desk_img : (3, 3) float64
        Homography from *undistorted* pixels ``(u, v, 1)`` to desk ``(x, y, 1)`` metres.
    background, white : (H, W) float32
        The empty desk, and the brightest any object can be, under the under-desk lights.
    source : str
        ``"chessboard"`` (calibrated) or ``"nominal"`` (the rig's model, no lens fit).
    rms_px : float
        Reprojection rms of the chessboard fit (0 for nominal).
    """

    model: CameraModel
    H_desk_img: np.ndarray
    background: np.ndarray
    white: np.ndarray
    source: str = "nominal"
    rms_px: float = 0.0
    _map: np.ndarray | None = field(default=None, repr=False)

    @property
    def shape(self) -> tuple[int, int]:
        return (self.model.height, self.model.width)

    # -- geometry ------------------------------------------------------------------------
    def desk_map(self) -> np.ndarray:
        """(H, W, 2) float32 desk ``(x, y)`` metres of every pixel centre (cached)."""
        if self._map is None:
            import cv2

            h, w = self.shape
            vv, uu = np.mgrid[0:h, 0:w].astype(np.float64)
            pts = np.stack([uu.ravel(), vv.ravel()], axis=1)
            und = cv2.undistortPoints(
                pts.reshape(-1, 1, 2), self.model.K, self.model.dist, P=self.model.K,
                criteria=(cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 40, 1e-10)
            ).reshape(-1, 2)
            desk = apply_homography(self.H_desk_img, und)
            self._map = desk.reshape(h, w, 2).astype(np.float32)
        return self._map

    def img_to_desk(self, pts_img: np.ndarray) -> np.ndarray:
        """Sub-pixel image points to desk metres.

        Parameters
        ----------
        pts_img : (N, 2) float
            ``(u, v)`` pixels.

        Returns
        -------
        pts_desk : (N, 2) float64
            Desk ``(x, y)`` in metres on the glass plane.
        """
        import cv2

        pts = np.asarray(pts_img, np.float32).reshape(1, -1, 2)
        out = cv2.remap(self.desk_map(), pts, None, cv2.INTER_LINEAR,
                        borderMode=cv2.BORDER_REPLICATE)
        return out.reshape(-1, 2).astype(np.float64)

    def desk_to_img(self, pts_desk: np.ndarray) -> np.ndarray:
        """(N, 2) desk metres on the glass to (N, 2) ``(u, v)`` pixels (with distortion)."""
        p = np.asarray(pts_desk, float).reshape(-1, 2)
        return self.model.project(np.c_[p, np.zeros(len(p))])

    def metres_per_px(self) -> float:
        """Median pixel pitch on the glass (m)."""
        m = self.desk_map()
        return float(np.median(np.abs(np.diff(m[..., 0], axis=1))))

    # -- light images -----------------------------------------------------------------------
    def active_mask(self) -> np.ndarray:
        """(H, W) bool: the desk's active area (white clearly above background)."""
        rng = self.white.astype(np.float32) - self.background
        return rng > OBJECTS.active_range_fraction * float(np.percentile(rng, 99))

    # -- storage ---------------------------------------------------------------------------
    def to_section(self) -> Section:
        data = {"model": self.model.to_dict(), "homography": self.H_desk_img.tolist(),
                "source": self.source, "rms_px": float(self.rms_px),
                "desk_frame": "origin = first chessboard of the calibration sequence, centred "
                              "on the desk centre, columns along +x"}
        arrays = {"background": self.background.astype(np.float32),
                  "white": self.white.astype(np.float32)}
        return Section(data, arrays)

    @classmethod
    def from_section(cls, sec: Section, *, path="<calibration>") -> UnderCalibration:
        for k in ("model", "homography"):
            if k not in sec.data:
                raise ConfigError(path, f"sections.under.{k}", "is missing",
                                  "re-run `pwb calibrate`")
        for k in ("background", "white"):
            if k not in sec.arrays:
                raise ConfigError(path, f"sections.under.{k}", "array is missing",
                                  "re-run `pwb calibrate`")
        model = sec.camera_model("model")
        bg, white = sec.arrays["background"], sec.arrays["white"]
        if bg.shape != (model.height, model.width) or white.shape != bg.shape:
            raise ConfigError(path, "sections.under.background/white",
                              f"arrays are {bg.shape}/{white.shape}, the model is "
                              f"{model.width}x{model.height}", "re-run `pwb calibrate`")
        return cls(model, np.asarray(sec.data["homography"], float),
                   bg.astype(np.float32), white.astype(np.float32),
                   sec.data.get("source", "chessboard"), float(sec.data.get("rms_px", 0.0)))

    @classmethod
    def from_model(cls, model: CameraModel, background: np.ndarray, white: np.ndarray, *,
                   source: str = "nominal", rms_px: float = 0.0) -> UnderCalibration:
        """Build from a camera model in the desk frame (the homography follows from it)."""
        return cls(model, homography_from_model(model), np.asarray(background, np.float32),
                   np.asarray(white, np.float32), source, rms_px)


def apply_homography(H: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """(N, 2) points through a (3, 3) homography."""
    p = np.asarray(pts, float).reshape(-1, 2)
    q = p @ H[:, :2].T + H[:, 2]
    return q[:, :2] / q[:, 2:3]


def homography_from_model(model: CameraModel, z: float = 0.0) -> np.ndarray:
    """(3, 3) undistorted pixels -> desk ``(x, y)`` on the plane ``Z = z``.

    ``(u, v, 1) ~ K [r1 r2 (r3 z + t)] (x, y, 1)`` with ``[R | t] = T_cam_world``.
    """
    T = model.T_cam_world
    M = np.column_stack([T[:3, 0], T[:3, 1], T[:3, 2] * z + T[:3, 3]])
    H = np.linalg.inv(model.K @ M)
    return H / H[2, 2]


# -- light images ------------------------------------------------------------------------------

def background_image(frames: list[np.ndarray]) -> np.ndarray:
    """(H, W) float32 mean of frames of the empty desk."""
    return np.mean(np.stack([np.asarray(f, np.float32) for f in frames]), axis=0)


def white_image(frames: list[np.ndarray]) -> np.ndarray:
    """(H, W) float32 per-pixel maximum over frames of the swept white card.

    Each frame is 3x3 median-filtered first so that the maximum does not pick up noise
    peaks (the card's sweep overlaps, so its edges are covered by other frames' interiors).
    """
    import cv2

    out = None
    for f in frames:
        m = cv2.medianBlur(np.asarray(f, np.float32), 3)
        out = m if out is None else np.maximum(out, m)
    if out is None:
        raise ValueError("white_image needs at least one frame of the white card")
    return out


@dataclass(frozen=True)
class LightCheck:
    """Result of :func:`remeasure_light`: the gain of the lights against calibration."""

    gain: float
    changed: bool
    calibration: UnderCalibration


def remeasure_light(cal: UnderCalibration, frames: list[np.ndarray]) -> LightCheck:
    """Re-measure the light level at start (the paper's self-adjustment).

    A fresh background is averaged from ``frames`` (the desk as it is now, under the
    under-desk lights); its gain against the stored background is the median ratio over
    the active area. The white image is rescaled by that gain, and the fresh background
    replaces the stored one wherever it agrees with the rescaled stored one (pixels covered
    by an object lying there now keep the rescaled stored value).

    Returns
    -------
    LightCheck
        ``changed`` when the gain is off 1 by more than ``OBJECTS.light_gain_tol``.
    """
    fresh = background_image(frames)
    if fresh.shape != cal.background.shape:
        raise ConfigError("<calibration>", "under.background",
                          f"frames are {fresh.shape[1]}x{fresh.shape[0]}, calibration is "
                          f"{cal.shape[1]}x{cal.shape[0]}", "re-run `pwb calibrate`")
    act = cal.active_mask()
    ref = cal.background[act]
    ok = ref > 1e-3
    gain = float(np.median(fresh[act][ok] / ref[ok])) if ok.any() else 1.0
    scaled = cal.background * np.float32(gain)
    tol = 0.05 * float(np.percentile(cal.white - cal.background, 99))
    bg = np.where(np.abs(fresh - scaled) < tol, fresh, scaled).astype(np.float32)
    white = (bg + np.float32(gain) * (cal.white - cal.background)).astype(np.float32)
    changed = abs(gain - 1.0) > OBJECTS.light_gain_tol
    if changed:
        log.warning("under-desk light level is %.2f x the calibrated one; rescaled the white "
                    "image (re-run `pwb calibrate` if a lamp was replaced)", gain)
    new = UnderCalibration(cal.model, cal.H_desk_img, bg, white, cal.source, cal.rms_px,
                           cal._map)
    return LightCheck(gain, changed, new)


# -- storage ------------------------------------------------------------------------------------

def save_under(folder: str | Path, cal: UnderCalibration, rig: str = "") -> Path:
    """Write the ``under`` section into a calibration folder, keeping other sections."""
    return update_section(folder, SECTION, cal.to_section(), rig)


def load_under(folder: str | Path, width: int, height: int) -> UnderCalibration:
    """Load the ``under`` section, refusing one made at another resolution.

    Raises
    ------
    ConfigError
        No calibration, no ``under`` section, another resolution; the message says to run
        ``pwb calibrate``.
    """
    folder = Path(folder)
    cal = load_calibration(folder)
    sec = cal.section(SECTION, path=folder)
    check_resolution(sec, width, height, path=folder)
    return UnderCalibration.from_section(sec, path=folder)


# -- the calibration procedure -----------------------------------------------------------------

@dataclass(frozen=True)
class UnderFit:
    """Result of :func:`calibrate_from_frames`.

    Attributes
    ----------
    ok : bool
    reason : str
        Why not ok.
    calibration : UnderCalibration or None
    counts : dict
        Frames used: ``empty``, ``white``, ``boards``.
    """

    ok: bool
    reason: str = ""
    calibration: UnderCalibration | None = None
    counts: dict = field(default_factory=dict)


def calibrate_from_frames(images: list[np.ndarray], nominal: CameraModel, *,
                          corners: tuple[int, int] = BOARD_CORNERS,
                          square: float = BOARD_SQUARE_M, lens=None) -> UnderFit:
    """The whole under-view calibration from one sequence of under-lit frames.

    The sequence (``scenes/scenarios/calibrate.toml`` on the twin) starts with the empty
    desk; then the white card is passed over the desk and chessboards are laid on the
    glass, the first board being the calibration origin. Frames are sorted by content,
    never by script: nearly equal to the first frame is empty desk; a frame with a
    chessboard is a board view (consecutive equal views count once); anything else is the
    white card.

    ``lens`` (a :class:`~pwb.calibration.lens.LensCalibration` from ``pwb calibrate-lens``)
    holds the camera's intrinsics; the boards then fit only the desk pose.

    Returns
    -------
    UnderFit
        Not ok (with the reason) without empty frames, white frames or boards.
    """
    from pwb.calibration.chessboard import find_corners, fit_desk_camera

    if not images:
        return UnderFit(False, "no frames")
    first = np.asarray(images[0], np.float32)
    empty, white, boards = [], [], []
    last = None
    for img in images:
        img = np.asarray(img, np.float32)
        changed = np.count_nonzero(np.abs(img - first) > 0.1) / img.size
        if changed < 1e-3:
            empty.append(img)
            continue
        c = find_corners(img, corners)
        if c is not None:
            if last is None or np.abs(c - last).mean() > 0.5:
                boards.append(img)
            last = c
            continue
        white.append(img)
    counts = {"empty": len(empty), "white": len(white), "boards": len(boards)}
    if not empty:
        return UnderFit(False, "no empty-desk frames (the sequence must start with the desk "
                        "empty)", counts=counts)
    if not white:
        return UnderFit(False, "no white-card frames: pass the white card over the desk",
                        counts=counts)
    fit = fit_desk_camera(boards, nominal, corners=corners, square=square,
                          face_height=OBJECTS.board_face_height_m, lens=lens)
    if not fit.ok:
        return UnderFit(False, fit.reason, counts=counts)
    cal = UnderCalibration.from_model(fit.model, background_image(empty), white_image(white),
                                      source="chessboard", rms_px=fit.rms_px)
    log.info("under calibration: %s frames, rms %.3f px, dist %s", counts, fit.rms_px,
             np.round(fit.model.dist, 4))
    return UnderFit(True, "", cal, counts)
