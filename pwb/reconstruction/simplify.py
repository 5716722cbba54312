"""Area-keeping simplification of shadow regions on the desk.

Stage: reconstruction, the last step of a shadow polygon. Each ring is simplified with
Douglas-Peucker at a tolerance in metres on the desk (GEOS's topology-preserving variant
where plain Douglas-Peucker would break the polygon), pieces and holes under ``min_area_m2``
(the tracer's noise rule, in metres) are dropped, and every ring is then offset by the
uniform distance that gives back its area (:func:`_keep_area`): Douglas-Peucker alone shrinks
convex borders. An optional margin moves every border out by a further distance (outer
borders out, holes in): a containment margin for the hull.
"""

from __future__ import annotations

import numpy as np
from shapely.geometry import MultiPolygon, Polygon

from pwb.reconstruction.regions import as_multipolygon


def _fitted_ring(orig: np.ndarray, simple: np.ndarray, tol_m: float):
    """Douglas-Peucker's vertices moved to the corners of least-squares lines.

    orig: (N, 2) unclosed ring; simple: (M, 2) unclosed subset of orig (same order).
    Each span between consecutive kept vertices gets its total-least-squares line through
    all of the span's points (ends included); each vertex moves to where its two lines meet,
    unless that is farther than tol_m from it (nearly parallel lines): then it stays.
    """
    n, m = len(orig), len(simple)
    if m < 3:
        return None
    index = {tuple(p): i for i, p in enumerate(orig)}
    try:
        idx = np.array([index[tuple(p)] for p in simple])
    except KeyError:
        return None
    # unroll the ring from the first kept vertex, closed
    r = np.roll(orig, -idx[0], axis=0)
    idx = (idx - idx[0]) % n
    if np.any(np.diff(idx) <= 0):
        return None
    r = np.vstack([r, r[:1]])
    c = r.mean(axis=0)
    p = r - c
    cs = np.vstack([np.zeros((1, 5)), np.cumsum(np.column_stack(
        [p[:, 0], p[:, 1], p[:, 0] ** 2, p[:, 0] * p[:, 1], p[:, 1] ** 2]), axis=0)])
    lo = idx
    hi = np.append(idx[1:], n)  # inclusive end of span k
    s = cs[hi + 1] - cs[lo]
    k = (hi - lo + 1).astype(float)
    mx, my = s[:, 0] / k, s[:, 1] / k
    sxx = s[:, 2] / k - mx * mx
    sxy = s[:, 3] / k - mx * my
    syy = s[:, 4] / k - my * my
    # principal direction of each span (its line), angle from the 2x2 covariance
    th = 0.5 * np.arctan2(2 * sxy, sxx - syy)
    d = np.column_stack([np.cos(th), np.sin(th)])
    # spans of two points: their chord (covariance is exact then too)
    q = np.column_stack([mx, my])  # a point on each line
    # vertex k is the meeting of line k-1 and line k
    d0, q0 = np.roll(d, 1, axis=0), np.roll(q, 1, axis=0)
    cross = d0[:, 0] * d[:, 1] - d0[:, 1] * d[:, 0]
    w = q - q0
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (w[:, 0] * d[:, 1] - w[:, 1] * d[:, 0]) / cross
    v = q0 + t[:, None] * d0
    old = p[idx]
    bad = ~np.isfinite(v).all(axis=1) | (np.hypot(*(v - old).T) > tol_m)
    v[bad] = old[bad]
    return v + c


def _refit_polygon(simple: Polygon, original: Polygon, tol_m: float) -> Polygon:
    """:func:`_fitted_ring` on every ring of a Douglas-Peucker result; the result as it
    was where a ring cannot be refitted or the refitted polygon is not valid."""
    def ring(s, o):
        v = _fitted_ring(np.asarray(o.coords)[:-1], np.asarray(s.coords)[:-1], tol_m)
        return np.asarray(s.coords)[:-1] if v is None else v

    if simple.is_empty or len(simple.interiors) != len(original.interiors):
        return simple
    out = Polygon(ring(simple.exterior, original.exterior),
                  [ring(h_s, h_o) for h_s, h_o in zip(simple.interiors, original.interiors,
                                                      strict=True)])
    return out if out.is_valid and len(out.interiors) == len(simple.interiors) else simple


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


def _keep_area(simple: Polygon, original: Polygon, tol_m: float, margin_m: float = 0.0):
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
    lim = tol_m + margin_m
    ext = _offset_ring(simple.exterior, Polygon(original.exterior).area
                       + margin_m * original.exterior.length, lim)
    ext_ring = simple.exterior if ext is None else ext.exterior
    holes = []
    for h_s, h_o in zip(simple.interiors, original.interiors, strict=True):
        grown = _offset_ring(h_s, max(Polygon(h_o).area - margin_m * h_o.length, 0.0), lim)
        holes.append(h_s if grown is None else grown.exterior)
    out = Polygon(ext_ring, holes)
    if out.is_valid and len(out.interiors) == len(simple.interiors):
        return out
    out = Polygon(ext_ring, list(simple.interiors))  # the outer border alone
    return out if out.is_valid else simple


def fill_shallow_pockets(poly: Polygon, depth_m: float, *, keep_area: bool = True) -> Polygon:
    """Fill the dents of a polygon's outer border shallower than ``depth_m``.

    A dent of the border against its convex hull no deeper than the border's noise is not
    evidence of a concavity (a round shadow traced without blur carries such dents along
    its whole length); filled, the shadow stays convex where it is, so the hull keeps its
    convex fast path. With ``keep_area`` the filled border is then moved in by the uniform
    distance that gives back the polygon's area (the dents are noise on both sides of the
    true border: filling them alone would bias it out by about the noise). Each dent is a
    piece of ``convex hull - polygon``; its depth is the farthest its vertices lie from the
    hull's border. Deeper dents (gaps between legs, the space between fingers) are kept.
    """
    import shapely

    if depth_m <= 0 or poly.is_empty:
        return poly
    hull = poly.convex_hull
    dents = hull.difference(Polygon(poly.exterior))
    if dents.is_empty:
        return poly
    rim = hull.exterior
    shallow = []
    for d in getattr(dents, "geoms", [dents]):
        if d.geom_type != "Polygon" or d.is_empty:
            continue
        pts = shapely.points(np.asarray(d.exterior.coords))
        if float(shapely.distance(pts, rim).max()) < depth_m:
            shallow.append(d)
    if not shallow:
        return poly
    outer = Polygon(poly.exterior)
    filled = shapely.union_all([outer, *shallow])
    if filled.geom_type != "Polygon" or not filled.is_valid:
        return poly
    if keep_area:
        # the dents were noise about the border, not beside it: give the area back
        delta = (filled.area - outer.area) / max(filled.exterior.length, 1e-12)
        shrunk = filled.buffer(-delta, join_style="mitre", mitre_limit=5.0)
        if shrunk.geom_type == "Polygon" and shrunk.is_valid and not shrunk.is_empty:
            filled = shrunk
    holes = [h for h in poly.interiors if filled.contains(Polygon(h))]
    out = Polygon(filled.exterior, holes)
    out = out.simplify(0.0) if out.is_valid else poly
    return out if out.is_valid and out.geom_type == "Polygon" else poly


def simplify_region(region: MultiPolygon, tol_m: float, min_area_m2: float, *,
                    margin_m: float = 0.0, fill_depth_m: float = 0.0,
                    refit: bool = False) -> MultiPolygon:
    """Area-keeping Douglas-Peucker simplification on the desk (m), dropping pieces and holes
    under ``min_area_m2``; ``margin_m`` moves every border out by that much more (holes
    shrink by it).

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
            if refit:
                simple = _refit_polygon(simple, q, tol_m)
            q = _keep_area(simple, q, tol_m, margin_m)
            if fill_depth_m > 0 and isinstance(q, Polygon):
                q = fill_shallow_pockets(q, fill_depth_m)
        out.extend(as_multipolygon(q).geoms)
    return MultiPolygon(out)
