"""Reflection frames: objects lit from below, seen through frosted glass.

The physical model
------------------
Mitsuba renders, from an orthographic view below the glass (glass removed), the radiance
``L(x, y)`` that each object surface sends downward under the two under-desk illuminators,
and the height ``h(x, y)`` of that surface above the glass (an AOV). The frosted glass is a
thin Lambertian diffuser: a surface patch of radiance ``L`` and area ``dA`` at height ``h``
facing the glass gives the glass an irradiance

    ``dE(r) = L dA h^2 / (r^2 + h^2)^2``                         (cos * cos / d^2)

at horizontal distance ``r``; its total is ``pi L dA``. So the glass sees ``L`` convolved
with the normalised kernel ``K_h(r) = h^2 / (pi (r^2 + h^2)^2)``, a delta at ``h = 0``
(an object resting on the glass is sharp) widening linearly with height (a lifted object
is blurred over a disc of radius ~h, and its peak dims as ``1/h^2`` once wider than the
object). The diffuser passes ``transmittance`` each way. The convolution is done per
height band (geometric bands from half a pixel to ``MAX_HEIGHT_M``; each pixel shared
between its two nearest bands in log-height) by FFT. Light the glass itself scatters back
from the illuminators (``desk.backscatter``) is added as an uneven glow.

This replaces a path-traced diffuser (camera -> glass -> object -> glass -> light), which
needs thousands of samples per pixel to converge, with the same optics evaluated exactly
for surfaces facing the glass; it neglects the tilt of slanted surfaces in the kernel.
"""

from __future__ import annotations

import cv2
import numpy as np
import scipy.fft as sfft

from pwb.rig import Rig
from pwb.types import CameraModel

#: Surfaces higher than this above the glass are ignored (their blur covers the whole desk
#: and their contribution is a faint uniform glow).
MAX_HEIGHT_M = 0.45


def _kernel(h: float, pitch: float, shape: tuple[int, int]) -> np.ndarray:
    """Pixel-integrated diffuser kernel on a wrapped (FFT) grid, sum <= 1.

    Parameters
    ----------
    h : float
        Height above the glass (m).
    pitch : float
        Pixel size on the glass (m).
    shape : (rows, cols)
        FFT grid size.
    """
    rows, cols = shape
    dy = np.fft.fftfreq(rows, 1.0 / rows)[:, None] * pitch
    dx = np.fft.fftfreq(cols, 1.0 / cols)[None, :] * pitch
    k = np.zeros(shape)
    offs = (np.arange(3) - 1) * pitch / 3  # 3x3 sub-pixel integration
    for oy in offs:
        for ox in offs:
            r2 = (dx + ox) ** 2 + (dy + oy) ** 2
            k += h * h / (np.pi * (r2 + h * h) ** 2)
    k *= (pitch * pitch) / 9.0
    # Renormalise so the grid holds exactly the flux inside its half-size disc.
    r_max = 0.5 * min(rows, cols) * pitch
    inside = 1.0 - h * h / (r_max * r_max + h * h)
    return k * (inside / k.sum())


class DiffuserModel:
    """Precomputed height bands and kernels of one rig's glass.

    Parameters
    ----------
    rig : Rig
    raster_shape : (rows, cols)
        The orthographic desk raster (pixel pitch = desk width / cols).
    """

    def __init__(self, rig: Rig, raster_shape: tuple[int, int]):
        self.rig = rig
        self.rows, self.cols = raster_shape
        self.pitch = rig.desk.width / self.cols
        n = rig.render.reflection_bands
        self.heights = np.concatenate(
            [[0.0], np.geomspace(self.pitch / 2, MAX_HEIGHT_M, n - 1)])
        self.fft_shape = (2 * self.rows, 2 * self.cols)
        self.kernel_fft = [None] + [
            sfft.rfft2(_kernel(h, self.pitch, self.fft_shape)).astype(np.complex64)
            for h in self.heights[1:]]
        self.t2 = rig.desk.transmittance ** 2

    def band_weights(self, height: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Split each pixel between two bands.

        Returns
        -------
        lo : (rows, cols) int
            Lower band index.
        w_hi : (rows, cols) float
            Weight of band ``lo + 1`` (1 - w_hi goes to ``lo``).
        valid : (rows, cols) bool
            Pixel below ``MAX_HEIGHT_M``.
        """
        hs = self.heights
        h = np.clip(height, 0.0, None)
        valid = h <= hs[-1]
        h1 = hs[1]
        lo = np.searchsorted(hs, h, side="right") - 1
        lo = np.clip(lo, 0, len(hs) - 2)
        # log interpolation above the first band, linear between 0 and h1
        with np.errstate(divide="ignore", invalid="ignore"):
            w_log = (np.log(np.maximum(h, h1)) - np.log(np.maximum(hs[lo], h1))) / (
                np.log(hs[lo + 1]) - np.log(np.maximum(hs[lo], h1)))
        w_hi = np.where(lo == 0, h / h1, w_log)
        return lo, np.clip(np.nan_to_num(w_hi), 0.0, 1.0), valid

    def glass_irradiance(self, radiance: np.ndarray, height: np.ndarray) -> np.ndarray:
        """Radiance leaving the glass downward, on the desk raster.

        Parameters
        ----------
        radiance : (rows, cols) float
            Downward radiance of the surface seen from below.
        height : (rows, cols) float
            Its height above the glass (m); ignored where ``radiance == 0``.

        Returns
        -------
        (rows, cols) float32
        """
        lo, w_hi, valid = self.band_weights(height)
        L = np.where(valid, radiance, 0.0).astype(np.float32)
        out = np.zeros((self.rows, self.cols), np.float32)
        spec = None
        r, c = self.fft_shape
        for b in range(len(self.heights)):
            w = np.where(lo == b, 1.0 - w_hi, 0.0) + np.where(lo + 1 == b, w_hi, 0.0)
            layer = L * w.astype(np.float32)
            if not layer.any():
                continue
            if b == 0:
                out += layer
                continue
            f = sfft.rfft2(layer, s=(r, c), workers=1) * self.kernel_fft[b]
            spec = f if spec is None else spec + f
        if spec is not None:
            out += sfft.irfft2(spec, s=(r, c), workers=1)[: self.rows, : self.cols]
        return np.maximum(out, 0.0) * np.float32(self.t2)


class GlassToCamera:
    """Resamples the desk raster into an under-desk camera's image (with its distortion).

    Parameters
    ----------
    rig : Rig
    model : CameraModel
        The camera as it images (distortion included when realism is on).
    raster_shape : (rows, cols)
    """

    def __init__(self, rig: Rig, model: CameraModel, raster_shape: tuple[int, int]):
        rows, cols = raster_shape
        pitch = rig.desk.width / cols
        v, u = np.mgrid[0 : model.height, 0 : model.width].astype(np.float64)
        pts = np.stack([u.ravel(), v.ravel()], axis=1)
        xyz = model.unproject_to_plane(pts, rig.desk.z)
        hx, hy = rig.desk.width / 2, rig.desk.depth / 2
        self.map_x = ((xyz[:, 0] + hx) / pitch - 0.5).reshape(u.shape).astype(np.float32)
        self.map_y = ((xyz[:, 1] + hy) / pitch - 0.5).reshape(u.shape).astype(np.float32)
        # Under-light glow scattered back by the glass at each camera pixel.
        glow = np.zeros(len(xyz))
        for p in rig.under_light_positions:
            d = xyz - p
            dist2 = np.einsum("ij,ij->i", d, d)
            cos = np.abs(d[:, 2]) / np.sqrt(dist2)
            glow += rig.under_light_intensity * cos / dist2
        on_glass = (np.abs(xyz[:, 0]) <= hx) & (np.abs(xyz[:, 1]) <= hy)
        self.glow = (rig.desk.backscatter / np.pi * glow * on_glass).reshape(u.shape).astype(
            np.float32)

    def __call__(self, raster: np.ndarray) -> np.ndarray:
        """(rows, cols) desk raster -> (H, W) float32 camera image (glow included)."""
        img = cv2.remap(raster.astype(np.float32), self.map_x, self.map_y, cv2.INTER_LINEAR,
                        borderMode=cv2.BORDER_CONSTANT, borderValue=0.0)
        return img + self.glow
