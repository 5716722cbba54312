"""Sensor realism: what a real IR camera does to the irradiance Mitsuba renders.

Applied in this order to a linear pinhole render (H, W) float32:

1. **lens distortion**: the pinhole image is resampled so that a world point lands where
   the OpenCV model ``(K, dist)`` of the camera puts it (the truth camera model then
   carries ``dist``);
2. **exposure** gain; 3. **vignetting** ``1 - v * (r / r_corner)^2``;
4. **shot noise** ``N(0, shot * sqrt(x))`` and **read noise** ``N(0, read)``;
5. clipping to [0, 1] and quantisation to ``bit_depth`` bits.

Uneven under-lighting is not a post effect: it comes from the two illuminators' real
positions in the render. Every random draw is seeded by ``(seed, camera, frame index)``, so
the same seed gives the same frames bit for bit. With realism off the render passes through
untouched (exactness tests).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from pwb.rig import SensorRealism
from pwb.types import CameraModel, undistort_normalized

_CAMERA_IDS = {"under": 1, "side": 2}


@dataclass(frozen=True)
class SensorOptions:
    """Which effects are on. ``SensorOptions.off()`` for exactness, ``.on()`` for realism."""

    distortion: bool = True
    exposure: bool = True
    vignetting: bool = True
    noise: bool = True
    quantise: bool = True

    @classmethod
    def on(cls) -> SensorOptions:
        return cls()

    @classmethod
    def off(cls) -> SensorOptions:
        return cls(False, False, False, False, False)

    @property
    def any(self) -> bool:
        return any((self.distortion, self.exposure, self.vignetting, self.noise, self.quantise))


def distortion_maps(model: CameraModel) -> tuple[np.ndarray, np.ndarray]:
    """For each distorted output pixel, where it lies in the pinhole render.

    Returns
    -------
    map_x, map_y : (H, W) float32
        Pinhole pixel coordinates for ``cv2.remap``.
    """
    K = model.K
    v, u = np.mgrid[0 : model.height, 0 : model.width].astype(np.float64)
    yd = (v - K[1, 2]) / K[1, 1]
    xd = (u - K[0, 2]) / K[0, 0]
    x, y = undistort_normalized(xd.ravel(), yd.ravel(), model.dist)
    map_x = (K[0, 0] * x + K[0, 2]).reshape(u.shape).astype(np.float32)
    map_y = (K[1, 1] * y + K[1, 2]).reshape(u.shape).astype(np.float32)
    return map_x, map_y


class SensorModel:
    """Applies realism to one camera's renders.

    Parameters
    ----------
    settings : SensorRealism
        Levels from the rig file.
    model : CameraModel
        The camera as it images (its ``dist`` is applied when distortion is on).
    options : SensorOptions
    seed : int
    """

    def __init__(self, settings: SensorRealism, model: CameraModel, options: SensorOptions,
                 seed: int = 0):
        self.settings, self.model, self.options, self.seed = settings, model, options, seed
        self._maps = (distortion_maps(model)
                      if options.distortion and np.any(model.dist) else None)
        v, u = np.mgrid[0 : model.height, 0 : model.width].astype(np.float32)
        r2 = (u - model.K[0, 2]) ** 2 + (v - model.K[1, 2]) ** 2
        self._vignette = (1.0 - settings.vignetting * r2 / r2.max()).astype(np.float32)

    def needs_warp(self) -> bool:
        return self._maps is not None

    def warp(self, pinhole: np.ndarray) -> np.ndarray:
        """Resample a pinhole render (H, W) into the distorted image."""
        if self._maps is None:
            return pinhole
        return cv2.remap(pinhole, self._maps[0], self._maps[1], cv2.INTER_LINEAR,
                         borderMode=cv2.BORDER_REPLICATE)

    def apply(self, image: np.ndarray, frame_index: int, *, warped: bool = False) -> np.ndarray:
        """Return the sensor image (H, W) float32 in [0, 1]; the input is not modified.

        ``warped=True`` says distortion has already been applied (reflection frames
        resample straight into the distorted image).
        """
        o, s = self.options, self.settings
        img = np.asarray(image, np.float32)
        if not o.any:
            return img.copy()
        if o.distortion and not warped:
            img = self.warp(img)
        if o.exposure:
            img = img * np.float32(s.exposure)
        if o.vignetting:
            img = img * self._vignette
        if o.noise:
            rng = np.random.default_rng(
                [int(self.seed) & 0xFFFFFFFF, _CAMERA_IDS.get(self.model.name, 9), frame_index])
            sigma = np.sqrt(np.float32(s.shot_noise) ** 2 * np.clip(img, 0, None)
                            + np.float32(s.read_noise) ** 2)
            img = img + sigma * rng.standard_normal(img.shape, dtype=np.float32)
        img = np.clip(img, 0.0, 1.0)
        if o.quantise:
            levels = np.float32(2 ** s.bit_depth - 1)
            img = np.round(img * levels) / levels
        return img.astype(np.float32, copy=False)
