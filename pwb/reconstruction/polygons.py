"""Shadow polygons: normalised shadow images -> sub-pixel contours -> polygons on the desk.

Stage: reconstruction, after capture. A shadow frame is divided by the lit level of its
light (a background image captured on the empty desk, or a smooth model fitted robustly to
the frame's lit pixels), so that one level (half the lit level) marks every shadow border
on the desk. Borders are traced with sub-pixel precision (marching squares, ``contourpy``),
told apart into outer borders and hole borders by reading the pixels just outside them (as
the paper does: lit outside -> outer border of a shadow, dark outside -> border of a hole),
mapped through the under-desk camera model onto the glass plane and simplified with a
tolerance in metres on the desk.

Conventions (``pwb.types``): images ``[row, col]``, pixels ``(u, v)`` with pixel centres at
integers; desk points ``(x, y)`` in world metres on the plane ``z = desk_z``.
"""

from __future__ import annotations

import functools
import logging
from dataclasses import dataclass, field

import numpy as np
import shapely
from shapely.geometry import MultiPolygon, Polygon

from pwb.config import RECONSTRUCTION, Reconstruction
from pwb.types import CameraModel, distort_normalized

log = logging.getLogger(__name__)


# --- normalisation -------------------------------------------------------------------------

@functools.lru_cache(maxsize=8)
def _lit_design(H: int, W: int, b: int, degree: int) -> np.ndarray:
    """Design matrix of the lit-level fit at the block centres, (blocks, terms)."""
    hb, wb = H // b, W // b
    vc, uc = np.mgrid[0:hb, 0:wb]
    uu = ((uc.ravel() + 0.5) * b - 0.5) / (W - 1) * 2 - 1
    vv = ((vc.ravel() + 0.5) * b - 0.5) / (H - 1) * 2 - 1
    return _poly_terms(uu, vv, degree)


@functools.lru_cache(maxsize=8)
def _lit_gram(H: int, W: int, b: int, degree: int) -> np.ndarray:
    """``A^T A`` (+ the fit's tiny ridge) over every block: the normal matrix before
    rejection, from which the rejected blocks' share is subtracted."""
    A = _lit_design(H, W, b, degree)
    G = A.T @ A + 1e-9 * np.eye(A.shape[1])
    G.flags.writeable = False
    return G


def _percentile_linear(x: np.ndarray, q: float) -> float:
    """``np.percentile(x, q)`` (linear interpolation) of a 1-D array by partial sort."""
    pos = q / 100.0 * (len(x) - 1)
    lo = int(np.floor(pos))
    hi = min(lo + 1, len(x) - 1)
    part = np.partition(x, [lo, hi])
    return float(part[lo] + (part[hi] - part[lo]) * (pos - lo))


@functools.lru_cache(maxsize=8)
def _lit_basis(H: int, W: int, degree: int) -> tuple[np.ndarray, np.ndarray]:
    """Per-row and per-column powers ``(V (H, d+1), U^T (d+1, W))``, float32, of the fit."""
    U = (np.linspace(-1, 1, W)[:, None] ** np.arange(degree + 1)[None]).astype(np.float32)
    V = (np.linspace(-1, 1, H)[:, None] ** np.arange(degree + 1)[None]).astype(np.float32)
    Ut = np.ascontiguousarray(U.T)
    for a in (Ut, V):
        a.flags.writeable = False
    return V, Ut


def _poly_terms(u: np.ndarray, v: np.ndarray, degree: int) -> np.ndarray:
    """(N, T) monomials u^i v^j, i + j <= degree, of coordinates scaled to [-1, 1]."""
    return np.stack([u ** i * v ** j for i in range(degree + 1) for j in range(degree + 1 - i)],
                    axis=1)


def lit_level(image: np.ndarray, *, cfg: Reconstruction = RECONSTRUCTION) -> np.ndarray:
    """Estimate the lit level of a shadow frame robustly, without a background image.

    The unshadowed desk under one point light is smooth (inverse-square fall-off, cosine,
    vignetting), so a low-order polynomial in ``(u, v)`` fitted to block means, with blocks
    darker than ``cfg.lit_fit_reject`` times the fit (and their neighbours, which may be
    partly shadowed) excluded and the fit repeated, follows it while ignoring shadows. The
    fit is evaluated on the block grid and upsampled bilinearly (it is smooth at that scale).

    Parameters
    ----------
    image : (H, W) float
        Shadow frame, 0..1.

    Returns
    -------
    lit : (H, W) float32
        The modelled lit level at every pixel (> 0).
    """
    import cv2

    img = np.asarray(image, np.float32)
    H, W = img.shape
    b = int(cfg.lit_fit_block_px)
    hb, wb = H // b, W // b
    blocks = cv2.resize(img[: hb * b, : wb * b], (wb, hb), interpolation=cv2.INTER_AREA)
    flat = blocks.ravel().astype(np.float64)
    A = _lit_design(H, W, b, cfg.lit_fit_degree)
    G_all = _lit_gram(H, W, b, cfg.lit_fit_degree)
    rhs_all = A.T @ flat
    keep = flat > 0.5 * _percentile_linear(flat, 90)
    coef = None
    kernel = np.ones((3, 3), np.uint8)
    for _ in range(4):
        n_keep = int(np.count_nonzero(keep))
        if n_keep < A.shape[1] * 2:
            break
        # normal equations of a 15-term fit: microseconds, where LAPACK's lstsq can stall
        # for milliseconds on thread start-up beside the renderer's worker threads. Shadows
        # cover a minority of the blocks: subtracting theirs from the full sums is cheaper
        # than summing the kept ones.
        if 2 * n_keep >= len(keep):
            rej = ~keep
            Ar = A[rej]
            G = G_all - Ar.T @ Ar
            rhs = rhs_all - Ar.T @ flat[rej]
        else:
            Ak = A[keep]
            G = Ak.T @ Ak + 1e-9 * np.eye(A.shape[1])
            rhs = Ak.T @ flat[keep]
        coef = np.linalg.solve(G, rhs)
        fit = A @ coef
        dark = (flat <= cfg.lit_fit_reject * fit).reshape(hb, wb).astype(np.uint8)
        new_keep = ~cv2.dilate(dark, kernel).astype(bool).ravel()
        if np.array_equal(new_keep, keep):
            break
        keep = new_keep
    if coef is None:
        return np.full((H, W), max(float(np.percentile(img, 95)), 1e-6), np.float32)
    # separable evaluation at every pixel: sum_ij c_ij u^i v^j = V C U^T
    d = cfg.lit_fit_degree
    C = np.zeros((d + 1, d + 1))
    t = 0
    for i in range(d + 1):
        for j in range(d + 1 - i):
            C[j, i] = coef[t]
            t += 1
    V, Ut = _lit_basis(H, W, d)
    lit = (V @ C.astype(np.float32)) @ Ut  # float32 throughout: a third of the time
    return np.maximum(lit, 1e-6, out=lit)


def normalise_shadow(image: np.ndarray, background: np.ndarray | None = None, *,
                     cfg: Reconstruction = RECONSTRUCTION) -> np.ndarray:
    """Shadow frame divided by the lit level: 1 on the lit desk, 0 in full shadow.

    Parameters
    ----------
    image : (H, W) float
    background : (H, W) float, optional
        The empty desk under the same light (calibration). Without it the lit level comes
        from :func:`lit_level`.

    Returns
    -------
    ratio : (H, W) float32, clipped to [0, 1.5]
    """
    img = np.asarray(image, np.float32)
    if background is None:
        den = lit_level(img, cfg=cfg)  # ours: reused in place
        np.maximum(den, cfg.min_lit_level, out=den)
    else:
        den = np.maximum(np.asarray(background, np.float32), cfg.min_lit_level)
    np.divide(img, den, out=den)
    return np.clip(den, 0.0, 1.5, out=den)


# --- contours ------------------------------------------------------------------------------

@dataclass(frozen=True)
class ShadowContours:
    """Closed sub-pixel borders of the shadow in one normalised frame.

    Attributes
    ----------
    outer_img : list of (N, 2) float64
        Outer borders in pixels ``(u, v)``, each closed (last point not repeated).
    holes_img : list of (N, 2) float64
        Hole borders in pixels.
    touches_border : bool
        Some shadow reaches the image border: cut by the desk's edge.
    top_row_px : int
        Pixels of the image's top row (the desk's front edge) in shadow.
    """

    outer_img: list[np.ndarray]
    holes_img: list[np.ndarray]
    touches_border: bool
    top_row_px: int


def _signed_area(ring: np.ndarray) -> float:
    # shoelace over consecutive vertices plus the closing edge (no np.roll copies)
    x, y = ring[:, 0], ring[:, 1]
    return 0.5 * float(np.dot(x[:-1], y[1:]) - np.dot(x[1:], y[:-1])
                       + x[-1] * y[0] - x[0] * y[-1])


def _bilinear(img: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """Sample ``img`` at ``(u, v)`` points (clamped to the image)."""
    H, W = img.shape
    u = np.clip(pts[:, 0], 0, W - 1.001)
    v = np.clip(pts[:, 1], 0, H - 1.001)
    u0, v0 = np.floor(u).astype(int), np.floor(v).astype(int)
    fu, fv = u - u0, v - v0
    return ((1 - fu) * (1 - fv) * img[v0, u0] + fu * (1 - fv) * img[v0, u0 + 1]
            + (1 - fu) * fv * img[v0 + 1, u0] + fu * fv * img[v0 + 1, u0 + 1])


def outside_is_lit(ratio: np.ndarray, ring_img: np.ndarray, *, level: float = 0.5,
                   probe_px: float = 1.5) -> bool:
    """Read the pixels just outside a closed border: True if they are lit (outer border).

    Parameters
    ----------
    ratio : (H, W) float
        Normalised shadow image.
    ring_img : (N, 2) float
        Closed border in pixels, either orientation.
    """
    ring = np.asarray(ring_img, float)
    return _outside_is_lit(ratio, ring, _signed_area(ring), level, probe_px)


def _outside_is_lit(ratio: np.ndarray, ring: np.ndarray, area: float, level: float,
                    probe_px: float) -> bool:
    """:func:`outside_is_lit` given the ring's signed area (computed once by the caller)."""
    # counter-clockwise in (u, v) maths orientation puts the exterior on the right; a
    # clockwise ring has it on the left, so flip the normal instead of the ring
    sign = 1.0 if area >= 0 else -1.0
    # the median of up to _PROBES points spread evenly along the ring decides (a long
    # border reads the same from a sample; its cost then stays flat)
    idx = np.unique(np.linspace(0, len(ring) - 1, min(len(ring), _PROBES)).astype(np.intp))
    tangent = ring[(idx + 1) % len(ring)] - ring[idx - 1]
    n = np.empty((len(idx), 2))
    n[:, 0], n[:, 1] = tangent[:, 1], -tangent[:, 0]  # right of travel = outside (CCW)
    n *= sign * probe_px / np.maximum(np.hypot(n[:, 0], n[:, 1]), 1e-12)[:, None]
    vals = _bilinear(ratio, ring[idx] + n)
    return bool(np.median(vals) > level)


_PROBES = 64


def _contour_lines(z: np.ndarray, level: float) -> list[np.ndarray]:
    """Marching-squares lines of ``z`` (float64) at ``level``, as ``(u, v)`` points.

    ``contourpy``'s serial generator, constructed directly: the same algorithm and options
    as ``contourpy.contour_generator(z=z, line_type=LineType.Separate)`` (corner mask on,
    linear interpolation, one chunk), without its argument checking (~0.1 ms a call).
    """
    import contourpy
    from contourpy import _contourpy

    if not np.isfinite(z).all():  # NaNs are masked: leave that to the checked path
        gen = contourpy.contour_generator(z=z, line_type=contourpy.LineType.Separate)
        return gen.lines(level)
    ny, nx = z.shape
    x, y = np.meshgrid(np.arange(nx, dtype=np.float64), np.arange(ny, dtype=np.float64))
    gen = _contourpy.SerialContourGenerator(
        x, y, z, None, corner_mask=True, line_type=contourpy.LineType.Separate,
        fill_type=contourpy.FillType.OuterOffset, quad_as_tri=False,
        z_interp=contourpy.ZInterp.Linear, x_chunk_size=0, y_chunk_size=0)
    return gen.lines(level)


def shadow_contours(ratio: np.ndarray, *, cfg: Reconstruction = RECONSTRUCTION,
                    min_area_px: float = 2.0) -> ShadowContours:
    """Trace the shadow borders of a normalised frame at ``cfg.shadow_level``.

    The image is padded by one lit pixel so that a shadow reaching the border still gives
    a closed contour (and is flagged ``touches_border``).

    Parameters
    ----------
    ratio : (H, W) float
        :func:`normalise_shadow` output.
    min_area_px : float
        Rings enclosing less than this (pixels^2) are noise and dropped.
    """
    ratio = np.asarray(ratio)
    if ratio.dtype not in (np.float32, np.float64):
        ratio = ratio.astype(np.float64)
    H, W = ratio.shape
    level = np.float64(cfg.shadow_level)  # compared in float64, whatever the dtype
    dark = ratio < level
    rows = np.flatnonzero(dark.any(axis=1))
    cols = np.flatnonzero(dark.any(axis=0))
    outer, holes = [], []
    touches = False
    if len(rows) == 0:
        return ShadowContours(outer, holes, False, 0)
    # trace only the box around the shadow (2 px margin), padded with lit pixels so that a
    # shadow reaching the image border still closes (and is flagged)
    r0, r1 = max(rows[0] - 2, 0), min(rows[-1] + 3, H)
    c0, c1 = max(cols[0] - 2, 0), min(cols[-1] + 3, W)
    crop = ratio[r0:r1, c0:c1].astype(np.float64)  # only the crop is traced
    if cfg.contour_smooth_px > 0:
        import cv2

        crop = cv2.GaussianBlur(crop, (0, 0), cfg.contour_smooth_px,
                                borderType=cv2.BORDER_REPLICATE)
    padded = np.ones((crop.shape[0] + 2, crop.shape[1] + 2))
    padded[1:-1, 1:-1] = crop
    lines = _contour_lines(padded, cfg.shadow_level)
    m = cfg.border_margin_px
    shift = np.array([c0 - 1.0, r0 - 1.0])
    for line in lines:
        ring_pad = np.asarray(line, float)
        if len(ring_pad) > 1 and abs(ring_pad[0] - ring_pad[-1]).max() < 1e-9:
            ring_pad = ring_pad[:-1]
        if len(ring_pad) < 3:
            continue
        area = _signed_area(ring_pad)
        if abs(area) < min_area_px:
            continue
        ring = ring_pad + shift  # (u, v) of the frame
        is_outer = _outside_is_lit(padded, ring_pad, area, cfg.shadow_level,
                                   cfg.outside_probe_px)
        if is_outer:
            outer.append(ring)
            if (ring[:, 0].min() < m or ring[:, 1].min() < m or ring[:, 0].max() > W - 1 - m
                    or ring[:, 1].max() > H - 1 - m):
                touches = True
        else:
            holes.append(ring)
    top = int(np.count_nonzero(ratio[0] < level))
    return ShadowContours(outer, holes, touches, top)


# --- polygons on the desk ------------------------------------------------------------------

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
    """

    region_desk: MultiPolygon
    light: int
    flags: tuple[str, ...] = field(default_factory=tuple)

    @property
    def usable(self) -> bool:
        return not self.flags

    @property
    def n_vertices(self) -> int:
        return sum(len(p.exterior.coords) - 1 + sum(len(h.coords) - 1 for h in p.interiors)
                   for p in self.region_desk.geoms)


def _undistort(xd: np.ndarray, yd: np.ndarray, dist: np.ndarray, *, iters: int = 20,
               tol: float = 1e-14) -> tuple[np.ndarray, np.ndarray]:
    """:func:`pwb.types.undistort_normalized`'s fixed-point iteration, stopped once converged.

    The step shrinks geometrically (by ~3 k1 r^2 per iteration, a few per cent for a real
    lens), so it stops after a handful of the 20 iterations with the same result to
    ``tol`` (normalised units: ~1e-12 px).
    """
    x, y = xd.copy(), yd.copy()
    for _ in range(iters):
        xx, yy = distort_normalized(x, y, dist)
        ex, ey = xx - xd, yy - yd
        x -= ex
        y -= ey
        if max(np.abs(ex).max(), np.abs(ey).max()) < tol:
            break
    return x, y


def _pixels_to_desk_exact(pts_img: np.ndarray, model: CameraModel, desk_z: float
                          ) -> np.ndarray:
    """(N, 2) pixels -> (N, 2) desk ``(x, y)``: :meth:`CameraModel.unproject_to_plane`,
    batched, with the early-stopping undistortion."""
    K = model.K
    y = (pts_img[:, 1] - K[1, 2]) / K[1, 1]
    x = (pts_img[:, 0] - K[0, 2] - K[0, 1] * y) / K[0, 0]
    if np.any(model.dist):
        x, y = _undistort(x, y, model.dist)
    R = model.T_world_cam[:3, :3]
    c = model.T_world_cam[:3, 3]
    d = np.outer(x, R[:, 0]) + np.outer(y, R[:, 1]) + R[:, 2]  # rays (unnormalised)
    s = (desk_z - c[2]) / d[:, 2]
    return c[:2] + d[:, :2] * s[:, None]


_DESK_MAP_PAD_PX = 2
_DESK_MAPS: dict = {}


def _desk_map(model: CameraModel, desk_z: float) -> np.ndarray:
    """The desk point of every pixel (and of a 2-pixel rim around the image), cached.

    Built on the first call for a camera model and plane (about 30 ms at 320x240: the
    exact unprojection of every pixel); later calls return it (8 are kept).

    Returns
    -------
    map_desk : (H + 4, W + 4, 2) float64
        ``map_desk[v + 2, u + 2]`` is the desk ``(x, y)`` (m) of pixel ``(u, v)``.

    The map is smooth (a homography bent by the lens's few per cent of distortion), so
    bilinear interpolation between pixel centres reproduces the exact unprojection to
    0.7 um on the desk for the reference lens (k1 = -0.05), 5 um for a strong one
    (k1 = -0.2): a thousandth of a pixel's footprint (~3 mm), far below the polygon
    simplification tolerance. The tests hold it to that.
    """
    key = (model.K.tobytes(), np.asarray(model.dist, float).tobytes(),
           model.T_world_cam.tobytes(), model.width, model.height, float(desk_z))
    m = _DESK_MAPS.get(key)
    if m is None:
        p = _DESK_MAP_PAD_PX
        vv, uu = np.mgrid[-p:model.height + p, -p:model.width + p].astype(np.float64)
        pts = np.stack([uu.ravel(), vv.ravel()], axis=1)
        m = _pixels_to_desk_exact(pts, model, desk_z).reshape(*uu.shape, 2)
        m.flags.writeable = False
        if len(_DESK_MAPS) >= 8:
            _DESK_MAPS.pop(next(iter(_DESK_MAPS)))
        _DESK_MAPS[key] = m
    return m


def pixels_to_desk(pts_img: np.ndarray, model: CameraModel, desk_z: float = 0.0
                   ) -> np.ndarray:
    """Pixels of the under-desk camera -> points on the desk plane ``z = desk_z``.

    Bilinear look-up in :func:`_desk_map` (built once per camera model and plane); points
    beyond the map's rim take the exact path.

    Parameters
    ----------
    pts_img : (N, 2) float
        ``(u, v)`` pixels.

    Returns
    -------
    pts_desk : (N, 2) float64
        World ``(x, y)`` in metres.
    """
    pts = np.asarray(pts_img, np.float64).reshape(-1, 2)
    m = _desk_map(model, desk_z)
    p = _DESK_MAP_PAD_PX
    g = pts + p  # map indices (col, row)
    Hm, Wm = m.shape[:2]
    inside = ((g[:, 0] >= 0) & (g[:, 0] <= Wm - 1) & (g[:, 1] >= 0) & (g[:, 1] <= Hm - 1))
    if not inside.all():
        out = np.empty_like(pts)
        out[inside] = pixels_to_desk(pts[inside], model, desk_z)
        out[~inside] = _pixels_to_desk_exact(pts[~inside], model, desk_z)
        return out
    c0 = np.minimum(g[:, 0].astype(np.intp), Wm - 2)
    r0 = np.minimum(g[:, 1].astype(np.intp), Hm - 2)
    fu = (g[:, 0] - c0)[:, None]
    fv = (g[:, 1] - r0)[:, None]
    top = m[r0, c0] + fu * (m[r0, c0 + 1] - m[r0, c0])
    bot = m[r0 + 1, c0] + fu * (m[r0 + 1, c0 + 1] - m[r0 + 1, c0])
    return top + fv * (bot - top)


def _img_to_desk(rings_img: list[np.ndarray], model: CameraModel, desk_z: float
                 ) -> list[np.ndarray]:
    """Pixel rings -> desk rings ``(x, y)`` through :func:`pixels_to_desk`, in one batch."""
    if not rings_img:
        return []
    pts = np.concatenate([np.asarray(r, np.float64).reshape(-1, 2) for r in rings_img])
    desk = pixels_to_desk(pts, model, desk_z)
    return np.split(desk, np.cumsum([len(r) for r in rings_img])[:-1])


def rings_to_region(outer: list[np.ndarray], holes: list[np.ndarray]) -> MultiPolygon:
    """Assemble outer and hole rings (desk metres) into polygons with holes.

    Each hole goes to the smallest outer ring containing it; an outer ring inside a hole
    (an island of shadow in a lit hole) becomes its own polygon.
    """
    outers = [Polygon(r) for r in outer]
    outers = [p if p.is_valid else p.buffer(0) for p in outers]
    if len(outers) == 1 and not holes:  # the common case: one shadow, no hole
        return as_multipolygon(outers[0])
    hole_polys = [Polygon(h) for h in holes]
    hole_polys = [h if h.is_valid else h.buffer(0) for h in hole_polys]
    parts = []
    order = sorted(range(len(outers)), key=lambda i: outers[i].area)
    assigned = [False] * len(hole_polys)
    for i in order:
        p = outers[i]
        mine = []
        for j, h in enumerate(hole_polys):
            if not assigned[j] and h.area < p.area and p.contains(h.representative_point()):
                mine.append(h)
                assigned[j] = True
        parts.append(p.difference(shapely.union_all(mine)) if mine else p)
    region = shapely.union_all(parts) if parts else Polygon()
    return as_multipolygon(region)


def as_multipolygon(geom) -> MultiPolygon:
    """Any shapely areal geometry -> MultiPolygon (empty parts and lines dropped)."""
    if geom.is_empty:
        return MultiPolygon()
    if isinstance(geom, Polygon):
        return MultiPolygon([geom])
    if isinstance(geom, MultiPolygon):
        return geom
    polys = [g for g in getattr(geom, "geoms", []) if isinstance(g, Polygon) and not g.is_empty]
    return MultiPolygon(polys)


def _offset_ring(ring_simple, area_m2: float, tol_m: float):
    """One simplified ring as a polygon, moved out or in by the uniform distance that gives
    back ``area_m2``; None where that is degenerate (the ring is then left as it is)."""
    poly = Polygon(ring_simple)
    perim = poly.exterior.length
    if perim <= 0 or not poly.is_valid:
        return None
    delta = (area_m2 - poly.area) / perim
    if abs(delta) < 1e-9 or abs(delta) > tol_m:
        return None
    out = poly.buffer(delta, join_style="mitre", mitre_limit=5.0)
    return out if isinstance(out, Polygon) and out.is_valid and not out.is_empty else None


def _keep_area(simple: Polygon, original: Polygon, tol_m: float):
    """Offset each ring of a simplified polygon by the distance that gives back its area.

    Douglas-Peucker keeps a subset of the border's points, so on a convex stretch every
    chord lies inside the border: a round shadow loses ~0.3 % of its area at 1.5 mm (the
    cone's), a small ring's border ~1 %, and the hull its share of the object. Moving the
    outer border out by ``(area - area_simplified) / perimeter`` and each hole's border
    likewise (by the hole's own loss: one uniform offset would move the outer border's
    loss into the hole), mitred so that the vertex count stays, makes the simplification
    unbiased in area, ring by ring. A ring whose offset is degenerate, larger than
    ``tol_m``, or that would break the polygon (a hole closing, rings crossing), keeps its
    simplified shape.
    """
    if simple.is_empty or len(simple.interiors) != len(original.interiors):
        return simple
    ext = _offset_ring(simple.exterior, Polygon(original.exterior).area, tol_m)
    ext_ring = simple.exterior if ext is None else ext.exterior
    holes = []
    for h_s, h_o in zip(simple.interiors, original.interiors, strict=True):
        grown = _offset_ring(h_s, Polygon(h_o).area, tol_m)
        holes.append(h_s if grown is None else grown.exterior)
    out = Polygon(ext_ring, holes)
    if out.is_valid and len(out.interiors) == len(simple.interiors):
        return out
    out = Polygon(ext_ring, list(simple.interiors))  # the outer border alone
    return out if out.is_valid else simple


def simplify_region(region: MultiPolygon, tol_m: float, min_area_m2: float) -> MultiPolygon:
    """Area-keeping Douglas-Peucker simplification on the desk (m), dropping specks and tiny
    holes.

    Every ring keeps its topology: plain Douglas-Peucker where the result is a valid
    polygon with the same holes, GEOS's topology-preserving simplifier where it is not.
    The result is then offset to the area it had before (:func:`_keep_area`).
    """
    out = []
    for p in region.geoms:
        if p.area < min_area_m2:
            continue
        holes = [h for h in p.interiors if Polygon(h).area >= min_area_m2]
        q = Polygon(p.exterior, holes)
        if tol_m > 0:
            # plain Douglas-Peucker (~10 us a ring) unless it breaks the polygon (rings
            # crossing, a ring collapsed); then GEOS's topology-preserving version (~150 us)
            simple = q.simplify(tol_m, preserve_topology=False)
            if (simple.is_empty or not simple.is_valid or not isinstance(simple, Polygon)
                    or len(simple.interiors) != len(q.interiors)):
                simple = q.simplify(tol_m, preserve_topology=True)
            q = _keep_area(simple, q, tol_m)
        out.extend(as_multipolygon(q).geoms)
    return MultiPolygon(out)


def shadow_polygon(ratio: np.ndarray, model: CameraModel, light: int, *, desk_z: float = 0.0,
                   tol_m: float | None = None, cfg: Reconstruction = RECONSTRUCTION
                   ) -> ShadowPolygon:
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
        Simplification tolerance on the desk; default ``cfg.simplify_tol_m``.
    """
    tol = cfg.simplify_tol_m if tol_m is None else tol_m
    c = shadow_contours(ratio, cfg=cfg)
    flags = []
    if c.touches_border:
        flags.append("cut_by_desk_edge")
    rings = _img_to_desk(c.outer_img + c.holes_img, model, desk_z)
    outer, holes = rings[:len(c.outer_img)], rings[len(c.outer_img):]
    region = simplify_region(rings_to_region(outer, holes), tol, cfg.min_region_area_m2)
    if region.is_empty:
        flags.append("empty")
    elif region.area < 4 * cfg.min_region_area_m2:
        flags.append("degenerate")
    return ShadowPolygon(region, light, tuple(flags))


def region_rings(region: MultiPolygon) -> list[tuple[np.ndarray, list[np.ndarray]]]:
    """MultiPolygon -> [(exterior (N, 2) CCW, [hole (M, 2) CW, ...]), ...], unclosed rings."""
    out = []
    for p in shapely.orient_polygons(as_multipolygon(region), exterior_cw=False).geoms:
        ext = np.asarray(p.exterior.coords)[:-1]
        out.append((ext, [np.asarray(h.coords)[:-1] for h in p.interiors]))
    return out
