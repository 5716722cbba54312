"""Dynamic-range normalisation of under-lit frames, and the checks that flag bad frames.

Stage: segmentation, first step. The paper's dynamic range adjustment: with a background
image ``B`` (the empty desk) and a white image ``W`` (the brightest any object can be at
each pixel), ``N = (I - B) / (W - B)`` reads 0 on the empty glass and 1 for the white
card everywhere on the desk, despite two uneven illuminators and vignetting, so one global
threshold serves the whole desk. Pixels outside the desk's active area read 0.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pwb.config import FRAME_CHECKS, OBJECTS
from pwb.errors import FrameError


class Normaliser:
    """``N = (I - B) / (W - B)`` with the inverse range precomputed.

    Parameters
    ----------
    background, white : (H, W) float
        Calibration images (not modified).
    """

    def __init__(self, background: np.ndarray, white: np.ndarray):
        bg = np.asarray(background, np.float32)
        rng = np.asarray(white, np.float32) - bg
        self.active = rng > OBJECTS.active_range_fraction * float(np.percentile(rng, 99))
        self.background = bg.copy()
        self.inv_range = np.where(self.active, 1.0 / np.maximum(rng, 1e-6), 0.0).astype(
            np.float32)
        self.shape = bg.shape

    def __call__(self, image: np.ndarray) -> np.ndarray:
        """(H, W) float32 normalised image (a new array; ``image`` is not modified)."""
        out = np.subtract(image, self.background, dtype=np.float32)
        out *= self.inv_range
        return out


def normalise(image: np.ndarray, background: np.ndarray, white: np.ndarray) -> np.ndarray:
    """One-off ``(I - B) / (W - B)``, 0 outside the active area; see :class:`Normaliser`."""
    return Normaliser(background, white)(image)


@dataclass(frozen=True)
class FrameStatus:
    """Whether a frame can be segmented, and if not, why."""

    ok: bool
    reason: str = ""


def check_frame(image, shape: tuple[int, int]) -> FrameStatus:
    """Flag frames the segmentation must not read (the tracker then keeps its tracks).

    Parameters
    ----------
    image : array-like
        The frame's image; expected ``(H, W)`` float in [0, 1].
    shape : (H, W)
        What the calibration expects.

    Returns
    -------
    FrameStatus
        Not ok for a wrong shape or dtype, non-finite values, an all-dark frame (a light
        out, the lens capped: ``FRAME_CHECKS.dark_p99``) or a saturated one
        (``FRAME_CHECKS.saturated_fraction``).
    """
    if not isinstance(image, np.ndarray):
        return FrameStatus(False, f"image is a {type(image).__name__}, not a numpy array")
    if image.ndim != 2:
        return FrameStatus(False, f"image has shape {image.shape}, expected {shape} "
                           "(one channel)")
    if image.shape != tuple(shape):
        return FrameStatus(False, f"image is {image.shape[1]}x{image.shape[0]}, the "
                           f"calibration is {shape[1]}x{shape[0]}; re-run `pwb calibrate` "
                           "at this resolution")
    if image.dtype.kind != "f":
        return FrameStatus(False, f"image dtype is {image.dtype}, expected float32 in [0, 1] "
                           "(drivers convert their integer formats)")
    if not np.isfinite(image).all():  # every pixel: one NaN would reach a contour
        return FrameStatus(False, "image holds NaN or infinite values")
    sub = image[::4, ::4].flatten()  # a copy, partitioned in place below
    if _percentile_inplace(sub, 99.0) < FRAME_CHECKS.dark_p99:
        return FrameStatus(False, "frame is dark (are the under-desk lights on?)")
    if float(np.mean(sub >= 0.999)) > FRAME_CHECKS.saturated_fraction:
        return FrameStatus(False, "frame is saturated (exposure far too long)")
    return FrameStatus(True)


def _percentile_inplace(x: np.ndarray, q: float) -> float:
    """``np.percentile(x, q)`` (linear interpolation) of a 1-D array, partitioning ``x``
    in place: a fraction of the cost on the per-frame path."""
    pos = q / 100.0 * (len(x) - 1)
    lo = int(pos)
    hi = min(lo + 1, len(x) - 1)
    x.partition((lo, hi))
    return float(x[lo] + (x[hi] - x[lo]) * (pos - lo))


def require_frame(image, shape: tuple[int, int]) -> np.ndarray:
    """:func:`check_frame` that raises :class:`FrameError` with the reason instead."""
    st = check_frame(image, shape)
    if not st.ok:
        raise FrameError(st.reason)
    return image
