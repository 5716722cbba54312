"""Where a lens calibration's corners fell: the coverage picture and fraction.

Stage: calibration, intrinsics (reporting). Distortion is only known where corners were
seen: :func:`coverage_image` draws the used and rejected views' corners over a grid and
shades the cells no corner fell in; :func:`coverage_fraction` is the covered share.
"""

from __future__ import annotations

import cv2
import numpy as np

from pwb.calibration.lens import COVERAGE_CELLS, LensCalibration, LensView


def coverage_image(lens: LensCalibration, views: list[LensView] | None = None) -> np.ndarray:
    """A picture of where in the image the corners fell.

    Used views' corners in green, rejected ones in red, over a grid of
    :data:`COVERAGE_CELLS`; cells no corner fell in are shaded grey: the distortion there
    is extrapolated. The covered fraction is written in the corner.

    Returns
    -------
    (H, W, 3) uint8 BGR
    """
    views = lens.views if views is None else views
    w, h = lens.width, lens.height
    img = np.full((h, w, 3), 24, np.uint8)
    nx, ny = COVERAGE_CELLS
    hit = np.zeros((ny, nx), bool)
    for v in views:
        if v.corners_img is None:
            continue
        colour = (60, 200, 60) if v.used else (60, 60, 220)
        for u, vv in v.corners_img:
            cv2.circle(img, (int(round(u)), int(round(vv))), 2, colour, -1, cv2.LINE_AA)
            if v.used:
                hit[min(int(vv * ny / h), ny - 1), min(int(u * nx / w), nx - 1)] = True
    for j in range(ny):
        for i in range(nx):
            x0, y0 = i * w // nx, j * h // ny
            x1, y1 = (i + 1) * w // nx - 1, (j + 1) * h // ny - 1
            if not hit[j, i]:
                roi = img[y0:y1, x0:x1]
                roi[:] = np.maximum(roi, 70)
            cv2.rectangle(img, (x0, y0), (x1, y1), (110, 110, 110), 1)
    cv2.putText(img, f"coverage {hit.mean() * 100:.0f}%  views {lens.views_used}/"
                f"{lens.views_offered}  rms {lens.rms_px:.2f}px", (6, h - 8),
                cv2.FONT_HERSHEY_SIMPLEX, max(0.35, w / 1600), (230, 230, 230), 1, cv2.LINE_AA)
    return img


def coverage_fraction(lens: LensCalibration) -> float:
    """Fraction of the :data:`COVERAGE_CELLS` grid with a used corner in it."""
    nx, ny = COVERAGE_CELLS
    hit = np.zeros((ny, nx), bool)
    for v in lens.views:
        if v.used and v.corners_img is not None:
            u, vv = v.corners_img[:, 0], v.corners_img[:, 1]
            hit[np.clip((vv * ny / lens.height).astype(int), 0, ny - 1),
                np.clip((u * nx / lens.width).astype(int), 0, nx - 1)] = True
    return float(hit.mean())
