"""Self-maintenance during a run (the paper's section 11): dead lamps, a bumped camera, light.

Stage: wiring, beside the live loop. :class:`Maintenance` watches what the loop already
does and reports what an operator must fix, while the run goes on:

- **a lamp that burns out** shows as a dark view in a shadow capture
  (:func:`pwb.reconstruction.capture.is_dark`); it is reported once, and the
  reconstruction goes on with the other lamps' views (the capture drops flagged views);
- **a bumped camera**: the under-desk camera's view of the desk, averaged over a few
  under-lit frames, is registered against the calibration's background
  (:func:`image_shift_px`: a global shift and gain, fitted by Gauss-Newton on the log
  images, so a change of light level is not a shift). A shift of over
  :data:`MAX_DRIFT_PX` seen :data:`DRIFT_CONFIRM` times in a row means the camera moved
  since calibration: the run asks for ``pwb calibrate``;
- **the light level** is re-measured at each start (:func:`pwb.tracking.session.
  start_tracker`); the gain found is kept in the report.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field

import numpy as np

log = logging.getLogger(__name__)

#: A camera shift (pixels of the calibration's image) above this asks for recalibration.
MAX_DRIFT_PX = 1.0
#: Consecutive drift checks over the limit before the run asks (objects on the desk, a hand).
DRIFT_CONFIRM = 2
#: Under-lit frames averaged for one drift check.
DRIFT_FRAMES = 8
#: Seconds (backend time) between drift checks.
DRIFT_EVERY_S = 5.0


def image_shift_px(reference: np.ndarray, image: np.ndarray, *, iters: int = 6,
                   outlier: float = 0.15) -> tuple[float, float, float]:
    """Global shift and gain of ``image`` against ``reference``: (dx, dy, gain).

    ``image(u, v) ~ gain * reference(u - dx, v - dy)`` on the pixels where both are lit,
    fitted on the log images (Gauss-Newton on a smoothed copy; pixels off the fit by more
    than ``outlier`` in log, such as an object lying on the desk, are left out).

    Parameters
    ----------
    reference, image : (H, W) float
        Same size, linear sensor values.

    Returns
    -------
    dx, dy : float
        Pixels, image axes (u right, v down).
    gain : float
    """
    import cv2

    ref = np.asarray(reference, np.float32)
    img = np.asarray(image, np.float32)
    if ref.shape != img.shape:
        raise ValueError(f"image {img.shape} and reference {ref.shape} differ in size")
    k = max(3, (min(ref.shape) // 40) | 1)
    eps = 1e-3
    lr = np.log(cv2.GaussianBlur(ref, (k, k), 0) + eps)
    li = np.log(cv2.GaussianBlur(img, (k, k), 0) + eps)
    gy, gx = np.gradient(lr)
    h, w = ref.shape
    border = np.zeros_like(ref, bool)
    m = k + 2
    border[m:h - m, m:w - m] = True
    lit = border & (ref > 4 * eps) & (img > 4 * eps)
    dx = dy = 0.0
    logg = float(np.median(li[lit] - lr[lit])) if lit.any() else 0.0
    keep = lit.copy()
    for _ in range(iters):
        M = np.float32([[1, 0, dx], [0, 1, dy]])
        warped = cv2.warpAffine(lr, M, (w, h), flags=cv2.INTER_LINEAR,
                                borderMode=cv2.BORDER_REPLICATE)
        wgx = cv2.warpAffine(gx, M, (w, h), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
        wgy = cv2.warpAffine(gy, M, (w, h), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
        r = li - (warped + logg)
        keep = lit & (np.abs(r) < outlier)
        if keep.sum() < 50:
            break
        # image(u) = ref(u - d): d(residual)/d(dx) = +gx(u - d)
        A = np.stack([wgx[keep], wgy[keep], np.ones(int(keep.sum()), np.float32)], axis=1)
        sol, *_ = np.linalg.lstsq(A.astype(np.float64), r[keep].astype(np.float64), rcond=None)
        dx, dy, logg = dx - float(sol[0]), dy - float(sol[1]), logg + float(sol[2])
        if abs(sol[0]) < 1e-3 and abs(sol[1]) < 1e-3:
            break
    return dx, dy, float(np.exp(logg))


@dataclass
class Maintenance:
    """What the live loop notices about the rig while it runs; see the module docstring.

    Parameters
    ----------
    reference : (H, W) float or None
        The calibration's under-desk background (empty desk, under lights); None: no drift
        checks.
    notify : callable(str), optional
        Where a finding goes the moment it is made (default: a logging warning).
    """

    reference: np.ndarray | None = None
    notify: object = None
    light_gain: float | None = None
    burnt_out: dict[int, float] = field(default_factory=dict)
    drift: list[dict] = field(default_factory=list)
    recalibrate: str | None = None
    _acc: list = field(default_factory=list)
    _next_t: float = -np.inf
    _over: int = 0

    def _say(self, msg: str) -> None:
        log.warning("%s", msg)
        if callable(self.notify):
            self.notify(msg)

    # -- lamps ---------------------------------------------------------------------------
    def after_capture(self, capture, t: float) -> list[int]:
        """Note the dark views of a shadow capture; the lamps newly found dead."""
        new = [k for k in capture.dark_lights if k not in self.burnt_out]
        for k in new:
            self.burnt_out[k] = float(t)
            self._say(f"ceiling light {k} gave a dark frame in the capture at t={t:.1f} s: "
                      "burnt out or unplugged. Reconstruction goes on with the other lights; "
                      f"replace lamp {k} (then `pwb doctor --backend URL` checks it)")
        for k in [k for k in self.burnt_out if k in capture.frames
                  and k not in capture.dark_lights]:
            del self.burnt_out[k]
            log.info("ceiling light %d gives light again", k)
        return new

    # -- the camera ----------------------------------------------------------------------
    def under_frame(self, image: np.ndarray, t: float) -> None:
        """An under-lit frame of the run (object mode): a drift check every few seconds."""
        if self.reference is None or t < self._next_t:
            return
        self._acc.append(np.asarray(image, np.float32))
        if len(self._acc) >= DRIFT_FRAMES:
            self.check_drift(self._acc, t)
            self._acc = []
            self._next_t = t + DRIFT_EVERY_S

    def check_drift(self, images: list[np.ndarray], t: float, *,
                    confirm: int = DRIFT_CONFIRM) -> tuple[float, float] | None:
        """Register the mean of ``images`` against the calibration; ask for recalibration
        when the camera moved (``confirm`` checks in a row over :data:`MAX_DRIFT_PX`).
        Returns the shift (px) or None when it could not be measured."""
        if self.reference is None or not images:
            return None
        mean = np.mean(images, axis=0)
        if mean.shape != self.reference.shape:
            return None
        dx, dy, gain = image_shift_px(self.reference, mean)
        shift = float(np.hypot(dx, dy))
        self.drift.append({"t": float(t), "dx_px": dx, "dy_px": dy, "gain": gain})
        self._over = self._over + 1 if shift > MAX_DRIFT_PX else 0
        if self._over >= confirm and self.recalibrate is None:
            self.recalibrate = (f"the under-desk camera's view has shifted by {shift:.1f} px "
                                f"(dx {dx:+.1f}, dy {dy:+.1f}) since calibration: the camera "
                                "was bumped. Run `pwb calibrate` (and `pwb calibrate-side` if "
                                "the side camera moved too)")
            self._say(self.recalibrate)
        return dx, dy

    def report(self) -> dict:
        """JSON-ready: for the session report's ``maintenance`` entry."""
        return {"light_gain": self.light_gain,
                "burnt_out": [{"light": k, "t": t} for k, t in sorted(self.burnt_out.items())],
                "camera_drift": self.drift[-5:],
                "recalibrate": self.recalibrate}
