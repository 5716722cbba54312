"""Shadow polygons: normalised shadow images -> sub-pixel contours -> polygons on the desk.

Stage: reconstruction, after capture. A shadow frame is divided by the lit level of its
light (a background image captured on the empty desk, or a smooth model fitted robustly to
the frame's lit pixels), so that one level (half the lit level) marks every shadow border
on the desk. Borders are traced with sub-pixel precision without blurring the image (cubic
interpolation, marching squares (compiled, ``contourpy``'s lines), smoothed along their
length), told apart into outer borders and hole borders by reading the pixels just
outside them (as the paper does: lit outside -> outer border of a shadow, dark outside ->
border of a hole),
mapped through the under-desk camera model onto the glass plane and simplified with a
tolerance set in pixels (``cfg.simplify_tol_px``, about twice the border's noise: the
vertices are refitted to least-squares lines, ``cfg.simplify_refit``) and carried to metres
by the pixel's footprint on the desk (:func:`pixel_footprint_m`).

This module holds the result (:class:`ShadowPolygon`) and the one call that makes it
(:func:`shadow_polygon`); the steps live in their own modules and their public names are
re-exported here:

- :mod:`pwb.reconstruction.shadow_ratio`: :func:`lit_level`, :func:`normalise_shadow`,
  :func:`normalise_boxed`;
- :mod:`pwb.reconstruction.shadow_trace`: :class:`ShadowContours`, :func:`shadow_contours`,
  :class:`ShadowBox`, :func:`shadow_box`, :func:`outside_is_lit`;
- :mod:`pwb.reconstruction.desk_map`: :func:`pixels_to_desk`;
- :mod:`pwb.reconstruction.regions`: :func:`rings_to_region`, :func:`as_multipolygon`,
  :func:`region_rings`;
- :mod:`pwb.reconstruction.simplify`: :func:`simplify_region` (area-keeping).

Conventions (``pwb.types``): images ``[row, col]``, pixels ``(u, v)`` with pixel centres at
integers; desk points ``(x, y)`` in world metres on the plane ``z = desk_z``.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field, replace

import numpy as np
from shapely.geometry import MultiPolygon

from pwb.config import RECONSTRUCTION, Reconstruction
from pwb.reconstruction.desk_map import _img_to_desk, pixels_to_desk
from pwb.reconstruction.regions import as_multipolygon, region_rings, rings_to_region
from pwb.reconstruction.shadow_ratio import lit_level, normalise_boxed, normalise_shadow
from pwb.reconstruction.shadow_trace import (
    ShadowBox,
    ShadowContours,
    _signed_area,
    outside_is_lit,
    shadow_box,
    shadow_contours,
)
from pwb.reconstruction.simplify import simplify_region
from pwb.types import CameraModel

__all__ = [
    "ShadowBox",
    "ShadowContours",
    "ShadowPolygon",
    "as_multipolygon",
    "lit_level",
    "normalise_boxed",
    "normalise_shadow",
    "outside_is_lit",
    "blurred_trace_cfg",
    "has_thin_features",
    "pixel_footprint_m",
    "pixels_to_desk",
    "region_rings",
    "rings_to_region",
    "shadow_box",
    "shadow_contours",
    "shadow_polygon",
    "simplify_region",
]


@dataclass(frozen=True)
class ShadowPolygon:
    """The shadow of one light on the desk, as (possibly several) polygons with holes.

    Attributes
    ----------
    region_desk : shapely MultiPolygon
        In world metres on the glass plane (x, y).
    light : int
        Ceiling light index.
    flags : tuple of str
        Problems found (``"cut_by_desk_edge"``, ``"empty"``, ``"degenerate"``, ``"dark"``,
        ``"arm_in_view"``); a view with flags is not used for the hull.
    trace : str
        How the border was traced: ``"fine"`` (the pixels, sub-pixel cubic) or
        ``"blurred"`` (the 1 px blurred trace, where ``cfg.thin_feature_px`` found nothing
        thin in this view; :func:`pwb.reconstruction.reconstruct.retrace_thin` traces it
        again fine when another view of the same capture has thin features).
    """

    region_desk: MultiPolygon
    light: int
    flags: tuple[str, ...] = field(default_factory=tuple)
    trace: str = "fine"

    @property
    def usable(self) -> bool:
        return not self.flags

    @property
    def n_vertices(self) -> int:
        return sum(len(p.exterior.coords) - 1 + sum(len(h.coords) - 1 for h in p.interiors)
                   for p in self.region_desk.geoms)


_FOOTPRINTS: dict = {}


def pixel_footprint_m(model: CameraModel, desk_z: float = 0.0) -> float:
    """Side (m) of the square on the desk that one pixel at the image centre covers: the
    scale of the pixel-derived tolerances (simplification, noise specks, margin); cached
    per camera model and plane (8 kept)."""
    key = (model.K.tobytes(), np.asarray(model.dist, float).tobytes(),
           model.T_world_cam.tobytes(), model.width, model.height, float(desk_z))
    got = _FOOTPRINTS.get(key)
    if got is not None:
        return got
    cx, cy = (model.width - 1) / 2.0, (model.height - 1) / 2.0
    p = pixels_to_desk(np.array([[cx, cy], [cx + 1, cy], [cx, cy + 1]]), model, desk_z)
    a, b = p[1] - p[0], p[2] - p[0]
    got = float(np.sqrt(abs(a[0] * b[1] - a[1] * b[0])))
    if len(_FOOTPRINTS) >= 8:
        _FOOTPRINTS.pop(next(iter(_FOOTPRINTS)))
    _FOOTPRINTS[key] = got
    return got


@functools.lru_cache(maxsize=8)
def blurred_trace_cfg(cfg: Reconstruction = RECONSTRUCTION) -> Reconstruction:
    """The settings of the blurred trace (round one's: ``cfg.smooth_*``) that
    :func:`shadow_polygon` uses for views without thin features (cached per ``cfg``)."""
    return replace(cfg, contour_smooth_px=cfg.smooth_contour_px, trace_upsample=1,
                   ring_smooth_px=0.0, min_ring_area_px=cfg.smooth_min_ring_area_px,
                   hole_mass_max_px=0.0, simplify_refit=cfg.smooth_simplify_refit)


@functools.lru_cache(maxsize=8)
def _detector_cfg(cfg: Reconstruction) -> Reconstruction:
    """The thin check's detector trace: the blurred trace's settings without the blur
    (on the pixels), with the fine trace's noise rule."""
    return replace(blurred_trace_cfg(cfg), contour_smooth_px=0.0,
                   min_ring_area_px=cfg.min_ring_area_px)


def _ring_successors(rings: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """Rings one after the other, ``(M, 2)``, and each vertex's successor along its closed
    ring, ``(M,)`` int64."""
    pts = np.concatenate(rings)
    nxt = np.arange(1, len(pts) + 1, dtype=np.int64)
    ends = np.cumsum([len(r) for r in rings])
    nxt[ends - 1] = np.concatenate([[0], ends[:-1]])
    return pts, nxt


def _border_distance_exceeds(a, b, thin_px: float) -> bool:
    """Is some vertex of one trace's borders farther than ``thin_px`` from the other's?

    The borders' symmetric discrete Hausdorff distance test (each vertex against the other
    trace's rings' segments, exact), compiled
    (:func:`pwb.reconstruction.kernels.any_point_farther`: a few segments a vertex where
    the borders run close); :func:`_border_distance_exceeds_ref` is the reference.
    """
    from pwb.reconstruction.kernels import any_point_farther

    pa, na = _ring_successors(a.outer_img + a.holes_img)
    pb, nb = _ring_successors(b.outer_img + b.holes_img)
    t = float(thin_px)
    return bool(any_point_farther(pa, pb, nb, t) or any_point_farther(pb, pa, na, t))


def _border_distance_exceeds_ref(a, b, thin_px: float) -> bool:
    """Reference of :func:`_border_distance_exceeds` (k-d tree and GEOS).

    Vertex to nearest vertex first (a k-d tree: an upper bound of the distance to the other
    border), then the exact distance to the other border's segments for the few vertices
    that bound leaves above ``thin_px``.
    """
    import shapely
    from scipy.spatial import cKDTree

    pa = np.concatenate(a.outer_img + a.holes_img)
    pb = np.concatenate(b.outer_img + b.holes_img)
    for p, q, other in ((pa, pb, b), (pb, pa, a)):
        d, _ = cKDTree(q).query(p)
        far = p[d > thin_px]
        if len(far):
            border = rings_to_region(other.outer_img, other.holes_img).boundary
            if np.any(shapely.distance(shapely.points(far), border) > thin_px):
                return True
    return False


def has_thin_features(fine, smooth, thin_px: float) -> bool:
    """Does the fine trace of a shadow carry something the blurred trace lost?

    Parameters
    ----------
    fine, smooth : ShadowContours
        The same frame traced without blur and with the 1 px blur (:func:`shadow_polygon`
        passes both traced on the pixels, :func:`blurred_trace_cfg`).
    thin_px : float
        Distance (px) between the two borders above which the blur has closed a gap or
        erased a thin part (``cfg.thin_feature_px``).

    Returns
    -------
    bool
        True where the traces differ in their count of outer borders or holes, where
        their borders' symmetric (discrete) Hausdorff distance exceeds ``thin_px``, or
        where their holes' areas (sorted) differ by more than ``2 thin_px^2`` (a hole
        that the blur shrank in place).
    """
    if (len(fine.outer_img), len(fine.holes_img)) != (len(smooth.outer_img),
                                                       len(smooth.holes_img)):
        return True
    if not fine.outer_img:
        return False
    if _border_distance_exceeds(fine, smooth, thin_px):
        return True
    # a hole the blur shrank without moving any border point far (a slot a pixel or two
    # wide): the holes' areas, sorted, differ by more than 2 thin_px^2
    if fine.holes_img:
        area = [sorted(abs(_signed_area(h)) for h in c.holes_img) for c in (fine, smooth)]
        if np.max(np.abs(np.subtract(*area))) > 2.0 * thin_px * thin_px:
            return True
    return False


def shadow_polygon(ratio: np.ndarray, model: CameraModel, light: int, *, desk_z: float = 0.0,
                   tol_m: float | None = None, cfg: Reconstruction = RECONSTRUCTION,
                   box: ShadowBox | None = None) -> ShadowPolygon:
    """One normalised shadow frame -> its :class:`ShadowPolygon` on the desk.

    Parameters
    ----------
    ratio : (H, W) float
        Normalised shadow image (:func:`normalise_shadow`).
    model : CameraModel
        The under-desk camera (calibrated, or the rig's nominal with its distortion: the
        seam where ``pwb.calibration`` plugs in).
    light : int
    tol_m : float, optional
        Simplification tolerance on the desk; default ``cfg.simplify_tol_m``, or where that
        is None ``cfg.simplify_tol_px`` times :func:`pixel_footprint_m`.
    box : ShadowBox, optional
        :func:`~pwb.reconstruction.shadow_trace.shadow_box` of ``ratio`` at
        ``cfg.shadow_level`` where the caller has it (:func:`normalise_boxed` gives it);
        computed here otherwise.
    """
    px_m = pixel_footprint_m(model, desk_z)
    if tol_m is not None:
        tol = tol_m
    elif cfg.simplify_tol_m is not None:
        tol = cfg.simplify_tol_m
    else:
        tol = (cfg.contain_tol_px if cfg.simplify_contain else cfg.simplify_tol_px) * px_m
    trace = "fine"
    if box is None:
        box = shadow_box(ratio, cfg.shadow_level)  # every trace below shares it
    if cfg.thin_feature_px is not None:
        smooth_cfg = blurred_trace_cfg(cfg)
        c_smooth = shadow_contours(ratio, cfg=smooth_cfg, box=box)
        # detector: the unblurred trace on the pixels (cheap); the fine trace only where
        # the blur lost something
        c_raw = shadow_contours(ratio, cfg=_detector_cfg(cfg), box=box)
        if has_thin_features(c_raw, c_smooth, cfg.thin_feature_px):
            c = shadow_contours(ratio, cfg=cfg, box=box)
        else:
            c, cfg, trace = c_smooth, smooth_cfg, "blurred"
            if tol_m is None:
                tol = cfg.smooth_simplify_tol_m
    else:
        c = shadow_contours(ratio, cfg=cfg, box=box)
    flags = []
    if c.touches_border:
        flags.append("cut_by_desk_edge")
    rings = _img_to_desk(c.outer_img + c.holes_img, model, desk_z)
    outer, holes = rings[:len(c.outer_img)], rings[len(c.outer_img):]
    region = simplify_region(rings_to_region(outer, holes), tol,
                             cfg.min_ring_area_px * px_m * px_m,
                             margin_m=cfg.containment_margin_px * px_m,
                             fill_depth_m=cfg.pocket_fill_px * px_m,
                             refit=cfg.simplify_refit,
                             contain=cfg.simplify_contain and trace == "fine",
                             contain_k=cfg.contain_noise_k,
                             corr_m=cfg.contain_corr_px * px_m)
    if region.is_empty:
        flags.append("empty")
    elif region.area < 4 * cfg.min_region_area_m2:
        flags.append("degenerate")
    return ShadowPolygon(region, light, tuple(flags), trace)
