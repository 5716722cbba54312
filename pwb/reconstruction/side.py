"""The side camera's silhouette as one more view cone (the paper's future work).

Stage: reconstruction, beside the shadow polygons. Ceiling lights cast shadows on the desk
but see a flat top only edge-on, so the hull keeps a pyramidal cap above every flat
horizontal surface. The side camera sees the object against a dark background (the desk
is a pure diffuse transmitter, dark from above in IR), so its silhouette bounds the object
from the side and cuts the cap.

Capture choice: the side spotlight lights only what stands higher than about 6-8 cm (its
lowest ray rises), so a single side frame would miss low parts. The side camera instead
takes one frame with each ceiling light on, during the shadow capture, with the side
spotlight on too (it never reaches the glass, so it does not change the shadow frames); the
silhouette is the per-pixel **maximum** over those frames, in which every surface the camera
sees is lit by some light.
"""

from __future__ import annotations

import numpy as np
import shapely
from shapely.geometry import Polygon

from pwb.config import RECONSTRUCTION, Reconstruction
from pwb.reconstruction.cones import camera_cone
from pwb.types import CameraModel, undistort_normalized


def silhouette_image(frames: list[np.ndarray]) -> np.ndarray:
    """Per-pixel maximum of side frames, (H, W) float32."""
    return np.max(np.stack([np.asarray(f, np.float32) for f in frames]), axis=0)


def silhouette_rings(image: np.ndarray, *, cfg: Reconstruction = RECONSTRUCTION,
                     min_area_px: float = 20.0) -> list[np.ndarray]:
    """Sub-pixel silhouette borders of a side image, in pixels ``(u, v)``.

    Returns
    -------
    rings_img : list of (N, 2) float64
        Closed borders (outer and holes alike; the cone uses even-odd filling), simplified
        by ``cfg.side_simplify_px``. Regions touching the image border are kept whole (the
        padding closes them).
    """
    import contourpy

    img = np.pad(np.asarray(image, np.float64), 1, constant_values=0.0)
    lines = contourpy.contour_generator(z=img, line_type=contourpy.LineType.Separate).lines(
        cfg.side_threshold)
    out = []
    for line in lines:
        ring = np.asarray(line, float) - 1.0
        if len(ring) < 4:
            continue
        p = Polygon(ring)
        if not p.is_valid:
            p = p.buffer(0)
        if p.area < min_area_px:
            continue
        p = p.simplify(cfg.side_simplify_px, preserve_topology=True)
        for g in getattr(p, "geoms", [p]):
            if isinstance(g, Polygon) and not g.is_empty:
                out.append(np.asarray(g.exterior.coords)[:-1])
                out.extend(np.asarray(h.coords)[:-1] for h in g.interiors)
    return out


def to_normalised(rings_img: list[np.ndarray], model: CameraModel) -> list[np.ndarray]:
    """Pixel rings -> undistorted normalised image coordinates ``(X/Z, Y/Z)``."""
    K = model.K
    out = []
    for r in rings_img:
        y = (r[:, 1] - K[1, 2]) / K[1, 1]
        x = (r[:, 0] - K[0, 2] - K[0, 1] * y) / K[0, 0]
        if np.any(model.dist):
            x, y = undistort_normalized(x, y, model.dist)
        out.append(np.stack([x, y], axis=1))
    return out


def side_cone(frames: list[np.ndarray], model: CameraModel, *,
              cfg: Reconstruction = RECONSTRUCTION):
    """Silhouette cone of the side camera from its frames (see the module header).

    Parameters
    ----------
    frames : list of (H, W) float
        Side frames taken with the ceiling lights on in turn (and the side spotlight on).
    model : CameraModel
        The side camera (calibrated; nominal for now).

    Returns
    -------
    cone : manifold3d.Manifold or None
        None when nothing bright enough is in view.
    """
    rings = silhouette_rings(silhouette_image(frames), cfg=cfg)
    if not rings:
        return None
    # the rings are one image's borders (nested or apart, never crossing): even-odd fill
    # gives the silhouette with its holes; only an area of nothing is refused here
    if shapely.union_all([Polygon(r).buffer(0) for r in rings]).is_empty:
        return None
    return camera_cone(to_normalised(rings, model), model.T_world_cam, near_m=cfg.side_near_m,
                       far_m=cfg.side_far_m)
