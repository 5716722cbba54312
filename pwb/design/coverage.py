"""Desk coverage of a light layout: where an object of a given height can be reconstructed.

Stage: design, geometry only. At each point of a grid over the desk stands a model object
(a vertical post of ``height_m`` and ``radius_m``); a light *covers* it when the post's
whole shadow (base and tip, widened by the radius) stays inside the part of the desk the
under-desk camera sees (:func:`pwb.design.truth.view_region`) - the pipeline drops a shadow
that leaves it. Where fewer than ``Reconstruction.min_views`` lights cover a point, an
object of that height cannot be reconstructed there at all.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import shapely

from pwb.config import RECONSTRUCTION, Reconstruction
from pwb.design.truth import view_region

#: Grid step (m) of the coverage maps: 2 cm, 80 x 60 points on the reference desk.
DEFAULT_STEP_M = 0.02
#: The model object: as tall as the library's tallest (cone, pyramid), 2 cm thick.
DEFAULT_HEIGHT_M = 0.30
DEFAULT_RADIUS_M = 0.02


@dataclass(frozen=True)
class CoverageMap:
    """Lights covering each grid point.

    Attributes
    ----------
    xs, ys : (nx,), (ny,) float
        Grid coordinates (m), cell centres.
    counts : (ny, nx) int
        Lights whose shadow of the model object stays in view.
    min_views : int
    height_m, radius_m : float
    """

    xs: np.ndarray
    ys: np.ndarray
    counts: np.ndarray
    min_views: int
    height_m: float
    radius_m: float

    @property
    def reconstructable(self) -> np.ndarray:
        """(ny, nx) bool: enough lights cover the point."""
        return self.counts >= self.min_views

    @property
    def coverage_pct(self) -> float:
        """Share of the desk (% of grid points) where the object can be reconstructed."""
        return 100.0 * float(self.reconstructable.mean())

    def to_dict(self) -> dict:
        return {"coverage_pct": self.coverage_pct, "height_m": self.height_m,
                "radius_m": self.radius_m, "min_views": self.min_views,
                "mean_lights": float(self.counts.mean()),
                "min_lights": int(self.counts.min()),
                "xs": self.xs.tolist(), "ys": self.ys.tolist(),
                "counts": self.counts.tolist()}


def coverage_map(rig, height_m: float = DEFAULT_HEIGHT_M, radius_m: float = DEFAULT_RADIUS_M,
                 step_m: float = DEFAULT_STEP_M, cfg: Reconstruction = RECONSTRUCTION
                 ) -> CoverageMap:
    """Count, at each desk point, the lights whose shadow of a post stays in view.

    Parameters
    ----------
    rig : pwb.rig.Rig
    height_m, radius_m : float
        The model object (m).
    step_m : float
        Grid step (m).
    """
    hx, hy = rig.desk.half_extent
    xs = np.arange(-hx + step_m / 2, hx, step_m)
    ys = np.arange(-hy + step_m / 2, hy, step_m)
    gx, gy = np.meshgrid(xs, ys)
    view = view_region(rig, cfg)
    inner = view.buffer(-radius_m) if radius_m > 0 else view
    z0 = rig.desk.z
    base_in = shapely.contains_xy(inner, gx, gy)
    counts = np.zeros(gx.shape, int)
    for L in np.asarray(rig.ceiling.positions, float):
        if L[2] <= z0 + height_m:
            continue  # the light hangs below the object's top: no bounded shadow
        s = (L[2] - z0) / (L[2] - z0 - height_m)
        tx, ty = L[0] + (gx - L[0]) * s, L[1] + (gy - L[1]) * s
        # the tip's disc is widened by the same factor as the post's distance from the light
        tip_in = shapely.contains_xy(view.buffer(-radius_m * s) if radius_m > 0 else view,
                                     tx, ty)
        counts += base_in & tip_in
    return CoverageMap(xs, ys, counts, cfg.min_views, float(height_m), float(radius_m))
