"""Synthetic under-lit frames for the tracking tests: polygons drawn through a camera model.

Not a test module (no ``test_`` prefix); imported by the tests beside it. Shapes are drawn
8x supersampled and area-averaged, so their edges are anti-aliased as a sensor's are.
"""

from __future__ import annotations

import cv2
import numpy as np

from pwb.calibration.under import UnderCalibration
from pwb.rig import load_rig

BG, WHITE, OBJ = 0.03, 0.85, 0.6
SS = 8


def calibration(width: int = 320, height: int = 240) -> UnderCalibration:
    rig = load_rig("scenes/rigs/reference.toml").with_resolution(width, height)
    model = rig.under_camera.model(dist=np.array([-0.05, 0.01, 0, 0, 0]))
    bg = np.full((height, width), BG, np.float32)
    white = np.full((height, width), WHITE, np.float32)
    return UnderCalibration.from_model(model, bg, white, source="synthetic")


def rect(w: float, h: float) -> np.ndarray:
    return np.array([[-w / 2, -h / 2], [w / 2, -h / 2], [w / 2, h / 2], [-w / 2, h / 2]])


def f_shape() -> np.ndarray:
    """An F, 0.08 x 0.12 m (chiral: its mirror is a different object)."""
    return np.array([[0, 0], [0.02, 0], [0.02, 0.05], [0.06, 0.05], [0.06, 0.07], [0.02, 0.07],
                     [0.02, 0.10], [0.08, 0.10], [0.08, 0.12], [0, 0.12]]) - [0.04, 0.06]


def disc(r: float, n: int = 90) -> np.ndarray:
    a = np.linspace(0, 2 * np.pi, n, endpoint=False)
    return np.stack([r * np.cos(a), r * np.sin(a)], axis=1)


def place(poly: np.ndarray, x: float, y: float, yaw: float) -> np.ndarray:
    c, s = np.cos(yaw), np.sin(yaw)
    return poly @ np.array([[c, s], [-s, c]]) + [x, y]


def densify(poly: np.ndarray, step: float = 0.002) -> np.ndarray:
    out = []
    for a, b in zip(poly, np.roll(poly, -1, axis=0), strict=True):
        n = max(1, int(np.ceil(np.hypot(*(b - a)) / step)))
        out.append(a + (b - a) * np.arange(n)[:, None] / n)
    return np.vstack(out)


def frame(cal: UnderCalibration, polys_desk: list[np.ndarray], *, level: float = OBJ,
          rng: np.random.Generator | None = None, noise: float = 0.003,
          extra: np.ndarray | None = None) -> np.ndarray:
    """(H, W) float32 frame: background plus each polygon (desk m) at ``level``."""
    h, w = cal.shape
    big = np.zeros((h * SS, w * SS), np.float32)
    for p in polys_desk:
        px = cal.desk_to_img(densify(p))
        pts = np.round((px + 0.5) * SS * 16 - 0.5 * 16).astype(np.int32)
        cv2.fillPoly(big, [pts], 1.0, lineType=cv2.LINE_8, shift=4)
    cover = cv2.resize(big, (w, h), interpolation=cv2.INTER_AREA)
    img = BG + cover * (level - BG)
    if extra is not None:
        img = img + extra
    if rng is not None:
        img = img + rng.normal(0, noise, img.shape)
    return np.clip(img, 0, 1).astype(np.float32)
